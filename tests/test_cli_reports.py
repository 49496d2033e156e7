"""`cosot run` returns once the traces and summary.json are written; recording.rrd and scene.rrd follow
from a detached process (reports/background.py), and the run itself imports neither rerun nor pinocchio."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from cosot.orchestrator.api import load_system
from cosot.reports.background import LOG, MARKER, start, wait_for_reports

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True)


def test_the_reports_follow_in_the_background(tmp_path):
    out = tmp_path / "run"
    proc = _cli("run", CONFIGS / "pg_walk.toml", "--out", out, "--stop-time", "2")
    assert proc.returncode == 0, proc.stderr
    assert "written in the background" in proc.stdout and "scene.rrd" in proc.stdout
    assert (out / "summary.json").exists() and (out / "traces.parquet").exists()
    report = wait_for_reports(out, timeout=120)
    assert report is not None and report["status"] == "ok", report
    assert Path(report["recording"]) == out / "recording.rrd" and Path(report["scene"]) == out / "scene.rrd"
    assert (out / "scene.rrd").stat().st_size > 10_000 and not (out / LOG).exists()


def test_the_recording_written_after_the_run_is_the_step_loops(tmp_path):
    """recording.rrd from the background process holds what the step loop's recorder writes in the API."""
    from test_recorder_rerun import _read

    config = CONFIGS / "hand_admittance.toml"
    load_system(config).run(out=tmp_path / "api", stop_time=12.0)        # 2 400 rows: two recorder blocks
    proc = _cli("run", config, "--out", tmp_path / "cli", "--stop-time", "12", "--wait")
    assert proc.returncode == 0, proc.stderr
    a, names_a = _read(tmp_path / "api" / "recording.rrd")
    b, names_b = _read(tmp_path / "cli" / "recording.rrd")
    assert names_a == names_b and a.keys() == b.keys() and len(a) >= 5
    for entity in a:
        assert np.array_equal(a[entity][0], b[entity][0]) and np.array_equal(a[entity][1], b[entity][1]), entity


def test_cosot_run_imports_no_rerun_and_no_pinocchio(tmp_path):
    """With its FMUs up to date, `cosot run` imports neither rerun nor pinocchio (nor pandas). The build comes
    first: a source changed since the last build makes the run rebuild, and a build imports models/."""
    subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "build", "pg", "stabilizer", "sot", "robot"],
                   check=True, capture_output=True)
    out = tmp_path / "run"
    code = ("import sys; from cosot.orchestrator.cli import main; "
            f"status = main(['run', {str(CONFIGS / 'stand.toml')!r}, '--out', {str(out)!r}, '--stop-time', '0.3']); "
            "print(sorted(m for m in ('rerun', 'pinocchio', 'pandas') if m in sys.modules), status)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[] 0", proc.stdout
    assert wait_for_reports(out, timeout=120)["status"] == "ok"
    assert (out / "recording.rrd").exists() and (out / "scene.rrd").exists()


def test_a_failing_report_says_so(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "traces.parquet").write_bytes(b"not parquet")
    (folder / "summary.json").write_text(json.dumps({"system": "broken"}))
    start(folder, "broken").wait(timeout=120)
    report = json.loads((folder / MARKER).read_text())
    assert report["status"] == "error" and report["recording"] is None and report["error"]
    assert "Traceback" in (folder / LOG).read_text()
