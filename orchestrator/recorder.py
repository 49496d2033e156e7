"""Recording to a run folder: traces (Parquet or CSV), a rerun recording, summary.json.

Rows are collected in a preallocated block and written out block by block, so
a run that fails keeps everything up to its last recorded step, and the step
loop pays one ``numpy.take`` per recorded row.

In the rerun recording each port is one entity on the ``time`` timeline: a
scalar port ``comp.port`` is ``signals/comp/port`` with one series, the
recorded elements ``comp.port[i]`` of a vector port are ``signals/comp/port``
with one series per element, named ``port[i]`` (1-based, as in the traces),
so a block costs one ``send_columns`` per port, not one per element.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

BLOCK = 2048
_ELEMENT = re.compile(r"(.+)\[\d+\]")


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
            self._entities = _rerun_entities(names)
            for path, _, labels in self._entities:
                if labels is not None:
                    self._rerun.log(path, rr.SeriesLines(names=labels), static=True)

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
        for path, columns, _ in self._entities:
            rr.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=data[:, columns]),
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


def _rerun_entities(names: list[str]) -> list[tuple[str, int | list[int], list[str] | None]]:
    """(entity path, data column(s), series names) per recorded port; a scalar port has one column, no names."""
    ports: dict[str, tuple[list[int], list[str]]] = {}
    for i, name in enumerate(names):
        comp, _, signal = name.partition(".")
        element = _ELEMENT.fullmatch(signal)
        port = element.group(1) if element else signal
        columns, labels = ports.setdefault(f"signals/{comp}/{port.replace('[', '/').replace(']', '')}", ([], []))
        columns.append(i + 1)
        if element:
            labels.append(signal)
    return [(path, columns if labels else columns[0], labels or None) for path, (columns, labels) in ports.items()]


def write_summary(folder: Path, summary: dict) -> Path:
    path = folder / "summary.json"
    path.write_text(json.dumps(summary, indent=2, sort_keys=False, default=str) + "\n")
    return path
