"""A run folder's rerun recording (``recording.rrd``) written from its traces, after the run.

The layout is the step loop's recorder's (orchestrator/recorder.py): each port one entity
``signals/<component>/<port>`` on the ``time`` timeline, a vector port's recorded elements one series
each, named ``port[i]`` (1-based, as in the traces), under the run's own recording id (summary.json's ``recording_id``). `cosot
run` writes it this way, in its background process (reports/background.py), so that the run itself
neither imports rerun nor pays for its writes.

Every recording carries a blueprint (:func:`blueprint`, the same in ``scene.rrd``): the 3D scene beside
the ZMP measured against its reference, the CoM, the task errors and the forces, each view made of the
entities the run recorded.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

_ELEMENT = re.compile(r"(.+)\[\d+\]")


def read_traces(folder: Path, table=None) -> tuple[list[str], np.ndarray]:
    """(column names, data [rows, columns]) of the run folder's traces (or of ``table``, already read from
    them: :func:`.traces.read_table`); column 0 is time."""
    from .traces import read_table

    table = read_table(folder) if table is None else table
    if table is None:
        raise FileNotFoundError(f"{folder} holds no traces (traces.parquet, traces.parts/ or traces.csv)")
    names = table.column_names
    data = np.column_stack([table.column(n).to_numpy() for n in names]) if table.num_rows else \
        np.empty((0, len(names)))
    return names, data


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


VIEWS = (
    ("ZMP: measured and reference", ("zmp", "zmp_ref", "zmp_ideal")),
    ("CoM", ("com", "com_cmd")),
    ("task errors", ("task_errors",)),
    ("forces", ("wrench", "left_hand_wrench", "right_hand_wrench", "left_wrist_wrench", "right_wrist_wrench",
                "left_foot_wrench", "right_foot_wrench")),
    ("admittance", ("displacement",)),
)
"""the time-series views of the blueprint: a view per entry, of the ports with those names"""


def blueprint(paths: list[str], scene: bool = True):
    """The viewer's layout for a run's entities (``signals/<comp>/<port>``): the 3D scene (when ``scene``)
    on the left, one time-series view per :data:`VIEWS` entry the run has on the right, then the rest."""
    import rerun.blueprint as rrb

    series = []
    used: set[str] = set()
    for title, ports in VIEWS:
        chosen = [p for p in paths if p.count("/") == 2 and p.rsplit("/", 1)[1] in ports]
        if chosen:
            series.append(rrb.TimeSeriesView(name=title, origin="/signals", contents=[f"/{p}" for p in chosen]))
            used |= set(chosen)
    rest = [p for p in paths if p not in used]
    if rest and len(series) < 6:
        series.append(rrb.TimeSeriesView(name="other signals", origin="/signals",
                                         contents=[f"/{p}" for p in rest]))
    right = rrb.Vertical(*series) if series else None
    if scene:
        left = rrb.Spatial3DView(name="3D scene", origin="/scene")
        layout = rrb.Horizontal(left, right, column_shares=[3, 2]) if right is not None else left
    else:
        layout = right if right is not None else rrb.TimeSeriesView(name="signals", origin="/signals")
    return rrb.Blueprint(layout, collapse_panels=True)


def write_recording(folder: str | Path, recording_id: str, traces: tuple[list[str], np.ndarray] | None = None,
                    scene: bool = True) -> Path:
    """Write ``recording.rrd`` into a run folder from its traces (or from ``traces``, already read);
    ``scene``: its blueprint shows the 3D scene of ``scene.rrd`` too."""
    import rerun as rr

    folder = Path(folder)
    names, data = traces if traces is not None else read_traces(folder)
    out = folder / "recording.rrd"
    rec = rr.RecordingStream("cosot", recording_id=recording_id)
    layout = entities(list(names[1:]))
    rec.save(str(out), default_blueprint=blueprint([p for p, _, _ in layout], scene=scene))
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
