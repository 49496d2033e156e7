"""A run folder's rerun recording (``recording.rrd``) written from its traces, after the run.

The layout is the step loop's recorder's (orchestrator/recorder.py): each port one entity
``signals/<component>/<port>`` on the ``time`` timeline, a vector port's recorded elements one series
each, named ``port[i]`` (1-based, as in the traces), under the system's name as recording id. `cosot
run` writes it this way, in its background process (reports/background.py), so that the run itself
neither imports rerun nor pays for its writes.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

_ELEMENT = re.compile(r"(.+)\[\d+\]")


def read_traces(folder: Path, table=None) -> tuple[list[str], np.ndarray]:
    """(column names, data [rows, columns]) of ``traces.parquet`` (or of ``table``, already read from
    it) or ``traces.csv``; column 0 is time."""
    parquet, csv = folder / "traces.parquet", folder / "traces.csv"
    if table is not None or parquet.exists():
        import pyarrow.parquet as pq

        table = pq.read_table(parquet) if table is None else table
        names = table.column_names
        data = np.column_stack([table.column(n).to_numpy() for n in names]) if table.num_rows else \
            np.empty((0, len(names)))
        return names, data
    with open(csv) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    return names, data.reshape(-1, len(names))


def entities(names: list[str]) -> list[tuple[str, list[int], list[str] | None]]:
    """(entity path, data columns, series names or None for a scalar port) per recorded port; ``names``
    are the signal columns, the data's column 0 being time."""
    ports: dict[str, tuple[list[int], list[str]]] = {}
    for i, name in enumerate(names):
        comp, _, signal = name.partition(".")
        element = _ELEMENT.fullmatch(signal)
        port = element.group(1) if element else signal
        columns, labels = ports.setdefault(f"signals/{comp}/{port.replace('[', '/').replace(']', '')}", ([], []))
        columns.append(i + 1)
        if element:
            labels.append(signal)
    return [(path, columns, labels or None) for path, (columns, labels) in ports.items()]


def write_recording(folder: str | Path, recording_id: str, traces: tuple[list[str], np.ndarray] | None = None) -> Path:
    """Write ``recording.rrd`` into a run folder from its traces (or from ``traces``, already read)."""
    import rerun as rr

    folder = Path(folder)
    names, data = traces if traces is not None else read_traces(folder)
    out = folder / "recording.rrd"
    rec = rr.RecordingStream("cosot", recording_id=recording_id)
    rec.save(str(out))
    layout = entities(list(names[1:]))
    for path, _, labels in layout:
        if labels is not None:
            rec.log(path, rr.SeriesLines(names=labels), static=True)
    if len(data):
        times = rr.TimeColumn("time", duration=data[:, 0])
        for path, columns, labels in layout:
            values = data[:, columns] if labels is not None else data[:, columns[0]]
            rr.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=values), recording=rec)
    rec.flush()
    rec.disconnect()
    return out
