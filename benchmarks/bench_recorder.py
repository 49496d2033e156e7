"""The recorder's cost per recorded step, crash-safe (orchestrator/recorder.py) against the recorder before it.

The same rows (walk_forward's 150 recorded signals, 20 blocks of 2,048 rows) go through:

* ``before``: the recorder as it was until issue 15 -- one ParquetWriter, a row group per block, the
  footer only at close (a run that dies leaves an unreadable file);
* ``crash-safe``: today's -- each block a closed Parquet part, fsynced and renamed into place, the folder
  fsynced, then at close the whole run as traces.parquet (fsynced, renamed) and the parts removed;
* ``crash-safe, no fsync`` (COSOT_RECORD_FSYNC=0): the same files, durable against a crash of the
  process but not against power loss.

Printed: microseconds per recorded row (per macro step when every step is recorded) and the ratio to
``before``. Then the same for the whole of configs/walk_forward.toml run into a run folder (18 s
simulated, 3,600 rows of 150 signals, the master's step loop in a worker thread with its watchdog
reads): the run's wall time with each recorder, and in memory (no folder) for scale.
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


def walk(tmp: Path) -> None:
    from cosot.fmus.entities import COMMAND_PARSERS
    from cosot.orchestrator import master as master_module
    from cosot.orchestrator.api import load_system

    config = Path(__file__).resolve().parent.parent / "configs" / "walk_forward.toml"
    system = load_system(config, COMMAND_PARSERS)
    system.run(stop_time=1.0)  # warm-up: extraction, stepper, initialization cache
    walls: dict[str, list[float]] = {"in memory": [], "before": [], "crash-safe": []}
    for k in range(3):
        walls["in memory"].append(system.run().summary["wall_time"])
        for label, cls in (("before", Before), ("crash-safe", Recorder)):
            master_module.Recorder = cls
            try:
                r = system.run(out=tmp / f"walk-{label}-{k}", reports="none")
            finally:
                master_module.Recorder = Recorder
            assert r.status == "ok", r.error
            walls[label].append(r.summary["wall_time"])
    best = {label: min(w) for label, w in walls.items()}
    rows = 3601
    for label, w in best.items():
        extra = "" if label == "in memory" else \
            f", recording {1e6 * (w - best['in memory']) / rows:6.1f} us per macro step"
        print(f"walk_forward {label:12s} {w:6.3f} s{extra}")
    cost = {label: best[label] - best["in memory"] for label in ("before", "crash-safe")}
    print(f"walk_forward: the crash-safe recorder costs x{cost['crash-safe'] / cost['before']:.2f} the one before "
          f"it per step; the whole run x{best['crash-safe'] / best['before']:.3f}")


def main() -> int:
    print(describe())
    with tempfile.TemporaryDirectory(dir=os.environ.get("COSOT_BENCH_DIR")) as tmp:
        results = {}
        cases = [("before", Before, False), ("crash-safe", Recorder, True), ("crash-safe, no fsync", Recorder, False)]
        for _ in range(5):  # interleaved, the best of five each: the machine is shared
            for label, cls, durable in cases:
                per = measure(cls, Path(tmp) / "run", durable)
                results[label] = min(results.get(label, per), per)
        for label, per in results.items():
            print(f"{label:22s} {1e6 * per:7.2f} us per recorded row ({SIGNALS} signals, blocks of {BLOCK} rows)"
                  f"  x{per / results['before']:.2f}")
        if "--no-walk" not in sys.argv:
            walk(Path(tmp))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
