"""A run folder's traces as one pyarrow Table, however the run ended.

``traces.parquet`` after a run whose process survived its end; ``traces.parts/`` (one closed Parquet file per
flushed block) after a crash or a kill; ``traces.csv`` for CSV runs (its header written by Python's csv
module, so names with commas or newlines round-trip; a torn last line, left by a kill, is dropped). This is
the reading side of orchestrator/recorder.py, which reports/ may not import.
"""

from __future__ import annotations

import csv
from pathlib import Path


def read_table(folder: str | Path):
    """The traces of ``folder`` as a pyarrow Table (column ``time`` first), or None when it has none."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(folder)
    if (folder / "traces.parquet").is_file():
        return pq.read_table(folder / "traces.parquet")
    parts = folder / "traces.parts"
    if parts.is_dir() and any(p.suffix == ".parquet" and not p.name.startswith(".") for p in parts.iterdir()):
        return pq.read_table(parts)  # files in name order; a part being written has a dot name and is skipped
    path = folder / "traces.csv"
    if path.is_file():
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows:
            return None
        names, body = rows[0], rows[1:]
        if body and len(body[-1]) != len(names):
            body = body[:-1]
        values = []
        for row in body:
            try:
                values.append([float(v) for v in row])
            except ValueError:  # a torn line
                break
        columns = list(zip(*values)) if values else [()] * len(names)
        return pa.table({n: pa.array(c, type=pa.float64()) for n, c in zip(names, columns)})
    return None
