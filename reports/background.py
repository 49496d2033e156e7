"""What `cosot run` leaves to a process of its own: the rerun recording and the 3D scene of a run.

`cosot run` returns as soon as the traces and ``summary.json`` are written; :func:`start` then runs
``python -m cosot.reports.background RUN_DIR`` detached (a session of its own: a Ctrl-C at the prompt
does not reach it, and the command's terminal or pipes are not held), which writes

* ``recording.rrd``, the traces as rerun time series (reports/recording.py), and
* ``scene.rrd``, the robot and the walking pattern in 3D (reports/scene.py), when the traces hold one,
* ``report.html`` and ``figures/*.png``, the run's validation report (reports/report.py),

its errors to ``RUN_DIR/reports.log`` (removed when empty), and last ``RUN_DIR/reports.json``:
``{"status": "ok" or "error", "recording": path or null, "scene": path or null, "seconds": ...,
"report": path or null, "error": message or null}``. :func:`wait_for_reports` waits for that file (``cosot run --wait`` waits
for the process).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

MARKER = "reports.json"
LOG = "reports.log"


def start(folder: str | Path, recording_id: str, *, recording: bool = True, scene: bool = True,
          report: bool = True) -> subprocess.Popen:
    """Start the detached process writing the reports of a run folder."""
    folder = Path(folder)
    (folder / MARKER).unlink(missing_ok=True)  # a previous run's, in a reused folder
    command = [sys.executable, "-m", "cosot.reports.background", str(folder), "--id", recording_id]
    command += (["--recording"] if recording else []) + (["--scene"] if scene else []) + \
        (["--report"] if report else [])
    with open(folder / LOG, "wb") as log:
        return subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log,
                                start_new_session=True, close_fds=True)


def wait_for_reports(folder: str | Path, timeout: float | None = None) -> dict | None:
    """The reports' summary once the background process is done with a run folder; None on timeout."""
    marker = Path(folder) / MARKER
    deadline = None if timeout is None else time.monotonic() + timeout
    while not marker.exists():
        if deadline is not None and time.monotonic() >= deadline:
            return None
        time.sleep(0.05)
    return json.loads(marker.read_text())


def write_reports(folder: str | Path, recording_id: str, *, recording: bool = True, scene: bool = True,
                  report: bool = False) -> dict:
    """Write the reports in this process; the summary that goes into ``reports.json``."""
    folder = Path(folder)
    out = {"status": "ok", "recording": None, "scene": None, "report": None, "error": None}
    from .traces import read_table

    table = read_table(folder)
    if recording:
        from .recording import read_traces, write_recording

        out["recording"] = str(write_recording(folder, recording_id, read_traces(folder, table), scene=scene))
    if scene and table is not None:
        from .scene import write_scene

        path = write_scene(folder, recording_id=recording_id, table=table)
        out["scene"] = str(path) if path is not None else None
    if report:
        from .report import write_report

        out["report"] = str(write_report(folder, table=table))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m cosot.reports.background",
                                description="write a run folder's recording.rrd and scene.rrd")
    p.add_argument("folder", type=Path)
    p.add_argument("--id", default="cosot", help="the rerun recording id (the system's name)")
    p.add_argument("--recording", action="store_true", help="write recording.rrd from the traces")
    p.add_argument("--scene", action="store_true", help="write scene.rrd (robot, walking pattern)")
    p.add_argument("--report", action="store_true", help="write report.html and figures/*.png")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    try:
        out = write_reports(args.folder, args.id, recording=args.recording, scene=args.scene, report=args.report)
    except BaseException as exc:  # reported in reports.json (and the traceback in reports.log)
        import traceback

        traceback.print_exc()
        out = {"status": "error", "recording": None, "scene": None, "report": None,
               "error": f"{type(exc).__name__}: {exc}"}
    out["seconds"] = time.perf_counter() - t0
    sys.stderr.flush()
    log = args.folder / LOG
    if log.exists() and log.stat().st_size == 0:
        log.unlink()
    tmp = args.folder / f".{MARKER}.tmp"
    tmp.write_text(json.dumps(out, indent=2) + "\n")
    os.replace(tmp, args.folder / MARKER)  # whole or absent: a reader never sees half of it
    return 0 if out["status"] == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
