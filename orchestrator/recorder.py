"""Recording to a run folder: traces (Parquet or CSV), a rerun recording, summary.json.

Rows are collected in a preallocated block and written out block by block, so
a run that fails keeps everything up to its last recorded step, and the step
loop pays one ``numpy.take`` per recorded row.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

BLOCK = 2048


class Recorder:
    def __init__(self, folder: Path, names: list[str], indices: np.ndarray, fmt: str = "parquet",
                 rerun: bool = True, recording_name: str = "cosot"):
        self.folder = folder
        self.names = names
        self.indices = indices
        self.fmt = fmt
        self.block = np.empty((BLOCK, 1 + len(names)))
        self.rows = 0
        self.total_rows = 0
        self.blocks: list[np.ndarray] = []  # kept in memory for the Python API's result
        self._parquet = None
        self._csv = None
        self._rerun = None
        folder.mkdir(parents=True, exist_ok=True)
        if fmt == "parquet":  # imported here, not at the first flush inside the step loop
            import pyarrow.parquet  # noqa: F401
        self.traces_path = folder / ("traces.parquet" if fmt == "parquet" else "traces.csv")
        self.rrd_path = folder / "recording.rrd" if rerun else None
        if rerun:
            import rerun as rr

            self._rr = rr
            self._rerun = rr.RecordingStream("cosot", recording_id=recording_name)
            self._rerun.save(str(self.rrd_path))

    def record(self, t: float, V: np.ndarray) -> None:
        r = self.rows
        self.block[r, 0] = t
        V.take(self.indices, out=self.block[r, 1:])
        self.rows = r + 1
        if self.rows == BLOCK:
            self.flush()

    def flush(self) -> None:
        if self.rows == 0:
            return
        data = self.block[: self.rows].copy()
        self.blocks.append(data)
        self.total_rows += self.rows
        self.rows = 0
        if self.fmt == "parquet":
            self._write_parquet(data)
        else:
            self._write_csv(data)
        if self._rerun is not None:
            self._write_rerun(data)

    def _write_parquet(self, data: np.ndarray) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({name: data[:, i] for i, name in enumerate(["time", *self.names])})
        if self._parquet is None:
            self._parquet = pq.ParquetWriter(str(self.traces_path), table.schema)
        self._parquet.write_table(table)

    def _write_csv(self, data: np.ndarray) -> None:
        if self._csv is None:
            self._csv = open(self.traces_path, "w")
            self._csv.write(",".join(["time", *self.names]) + "\n")
        np.savetxt(self._csv, data, delimiter=",", fmt="%.17g")

    def _write_rerun(self, data: np.ndarray) -> None:
        rr = self._rr
        times = rr.TimeColumn("time", duration=data[:, 0])
        for i, name in enumerate(self.names):
            comp, _, signal = name.partition(".")
            path = f"signals/{comp}/{signal.replace('[', '/').replace(']', '')}"
            rr.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=data[:, i + 1]),
                            recording=self._rerun)

    def close(self) -> None:
        self.flush()
        if self._parquet is not None:
            self._parquet.close()
            self._parquet = None
        elif self.fmt == "parquet" and not self.traces_path.exists():
            self._write_parquet(np.empty((0, 1 + len(self.names))))
            self._parquet.close()
            self._parquet = None
        if self._csv is not None:
            self._csv.close()
            self._csv = None
        if self._rerun is not None:
            self._rerun.flush()
            self._rerun.disconnect()
            self._rerun = None

    def traces(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        data = np.concatenate(self.blocks + [self.block[: self.rows]]) if (self.blocks or self.rows) else \
            np.empty((0, 1 + len(self.names)))
        return data[:, 0], {name: data[:, i + 1] for i, name in enumerate(self.names)}


def write_summary(folder: Path, summary: dict) -> Path:
    path = folder / "summary.json"
    path.write_text(json.dumps(summary, indent=2, sort_keys=False, default=str) + "\n")
    return path
