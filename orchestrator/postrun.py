"""What follows a run into its run folder, the same for `cosot run` and ``load_system(...).run(out=...)``.

Once the master has written the traces and ``summary.json``:

1. the walking figures (reports/walking.py) and the interaction figures (reports/interaction.py) from the
   traces still in memory go into ``summary.json`` (``walking``, ``interaction``), with the run's rerun
   recording id (``recording_id``: the system's name and a random suffix, so two runs never merge in the
   viewer);
2. ``graph.dot``, the system as Graphviz sees it (orchestrator/graph.py), for the report;
3. a detached process (reports/background.py) writes ``recording.rrd`` (when the config records to
   rerun), ``scene.rrd`` (when the traces hold a robot or a walking pattern), ``report.html`` and
   ``figures/*.png``, then ``reports.json``.

``mode``: ``"background"`` returns at once (what `cosot run` does), ``"wait"`` waits for the process
(the API's default, and `cosot run --wait`), ``"none"`` skips step 3.
"""

from __future__ import annotations

import json
import subprocess
import uuid
from pathlib import Path

from .recorder import write_summary


def recording_id(system_name: str) -> str:
    """A rerun recording id of its own for one run."""
    return f"{system_name}-{uuid.uuid4().hex[:12]}"


def finish_run_folder(folder: Path, result, plan=None, *, rerun: bool = True,
                      mode: str = "wait") -> tuple[subprocess.Popen | None, list[Path]]:
    """The post-run steps; (the background process or None, the files it writes)."""
    from ..reports.background import start
    from ..reports.interaction import interaction_figures
    from ..reports.led_walk import led_walk_figures
    from ..reports.scene import scene_components
    from ..reports.walking import walking_figures

    if mode not in ("background", "wait", "none"):
        raise ValueError(f"reports mode must be background, wait or none, not {mode!r}")
    folder = Path(folder)
    summary = result.summary
    walking = walking_figures(result.time, result.traces) if len(result.time) else None
    if walking is not None:
        summary["walking"] = walking
    interaction = interaction_figures(result.time, result.traces) if len(result.time) else None
    if interaction is not None:
        summary["interaction"] = interaction
    led = led_walk_figures(result.time, result.traces) if len(result.time) else None
    if led is not None:  # a walk led by the hand (paper 001 VI-B): reports/led_walk.py
        summary["led_walk"] = led
    rid = summary.setdefault("recording_id", recording_id(summary.get("system", "cosot")))
    try:
        write_summary(folder, summary)
    except OSError:  # the folder turned unwritable since the run ended: its summary.json is the run's own
        return None, []
    if plan is not None:
        from .graph import to_dot

        try:
            (folder / "graph.dot").write_text(to_dot(plan))
        except Exception:  # a graph is a nicety of the report, never a reason to lose a run
            pass
    traces = any((folder / f"traces.{ext}").exists() for ext in ("parquet", "csv"))
    if mode == "none" or not traces:
        return None, []
    scene = (folder / "traces.parquet").exists() and len(result.time) >= 2 and \
        any(scene_components(["time", *result.traces]))
    process = start(folder, rid, recording=rerun, scene=scene, report=True)
    paths = ([folder / "recording.rrd"] if rerun else []) + ([folder / "scene.rrd"] if scene else []) + \
        [folder / "report.html"]
    if mode == "wait":
        process.wait()
        paths = [p for p in paths if p.exists()]
    return process, paths


def summary_of(folder: Path) -> dict:
    return json.loads((Path(folder) / "summary.json").read_text())
