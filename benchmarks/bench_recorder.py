"""The recorder's cost per recorded step, crash-safe (orchestrator/recorder.py) against the recorder before it.

The same rows (walk_forward's 150 recorded signals, 20 blocks of 2,048 rows) go through:

* ``before``: the recorder as it was until issue 15 -- one ParquetWriter, a row group per block, the
  footer only at close (a run that dies leaves an unreadable file);
* ``crash-safe``: today's -- each block a closed Parquet part, fsynced and renamed into place, the folder
  fsynced, then at close the whole run as traces.parquet (fsynced, renamed) and the parts removed;
* ``crash-safe, no fsync`` (COSOT_RECORD_FSYNC=0): the same files, durable against a crash of the
  process but not against power loss.

Printed: microseconds per recorded row (per macro step when every step is recorded) and the ratio to
``before``; and, for scale, what walk_forward's step loop costs per macro step (bench_walk.py).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe  # noqa: E402

from cosot.orchestrator.recorder import BLOCK, Recorder, read_traces  # noqa: E402

SIGNALS = 150
ROWS = 20 * BLOCK


class Before(Recorder):
    """The recorder's Parquet path before issue 15 (one ParquetWriter, footer at close)."""

    _writer = None

    def flush(self) -> None:
        if self.rows == 0:
            return
        data = self.block[: self.rows].copy()
        self.blocks.append(data)
        self.total_rows += self.rows
        self.rows = 0
        import pyarrow.parquet as pq

        table = self._table(data)
        if self._writer is None:
            self._writer = pq.ParquetWriter(str(self.traces_path), table.schema)
        self._writer.write_table(table)

    def close(self) -> None:
        self.flush()
        self._writer.close()


def measure(cls, folder: Path, durable: bool = True) -> float:
    names = [f"comp.s[{i}]" for i in range(1, SIGNALS + 1)]
    V = np.random.default_rng(0).standard_normal(SIGNALS + 10)
    indices = np.arange(SIGNALS)
    shutil.rmtree(folder, ignore_errors=True)
    rec = cls(folder, names, indices, "parquet", rerun=False, durable=durable)
    t0 = time.perf_counter()
    for r in range(ROWS):
        V[0] = r
        rec.record(r * 0.005, V)
    rec.close()
    seconds = time.perf_counter() - t0
    assert read_traces(folder).num_rows == ROWS
    return seconds / ROWS


def main() -> int:
    print(describe())
    with tempfile.TemporaryDirectory(dir=os.environ.get("COSOT_BENCH_DIR")) as tmp:
        results = {}
        for label, cls, durable in [("before", Before, False), ("crash-safe", Recorder, True),
                                    ("crash-safe, no fsync", Recorder, False)]:
            results[label] = min(measure(cls, Path(tmp) / "run", durable) for _ in range(3))
        for label, per in results.items():
            print(f"{label:22s} {1e6 * per:7.2f} us per recorded row ({SIGNALS} signals, blocks of {BLOCK} rows)"
                  f"  x{per / results['before']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
