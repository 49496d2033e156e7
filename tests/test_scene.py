"""The 3D scene of a run (reports/scene.py): written for runs with a robot or a walking pattern."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cosot.reports.scene import write_scene

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def test_cli_writes_the_scene_for_a_walking_pattern(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(CONFIGS / "pg_walk.toml"),
                           "--out", str(out), "--stop-time", "3", "--wait"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "scene.rrd" in proc.stdout and "open with: rerun" in proc.stdout
    assert (out / "scene.rrd").stat().st_size > 10_000


def test_robot_meshes_are_in_the_scene(tmp_path):
    config = tmp_path / "stand.toml"
    config.write_text('[system]\nstop_time = 0.2\nstep = 0.005\n[[components]]\nname = "robot"\nfmu = "robot"\n')
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(config), "--out", str(out),
                           "--wait"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    # the visual meshes (3.3 MB of STL) are embedded
    assert (out / "scene.rrd").stat().st_size > 2_000_000


def test_no_scene_without_robot_or_walking(tmp_path):
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(CONFIGS / "hand_admittance.toml"),
                    "--out", str(out), "--stop-time", "1", "--wait"], check=True, capture_output=True)
    assert write_scene(out) is None and not (out / "scene.rrd").exists()
