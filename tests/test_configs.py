"""Every config in configs/ runs to its end through the CLI, as a user would run it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

CONFIGS = sorted((Path(__file__).resolve().parent.parent / "configs").glob("*.toml"))


@pytest.mark.parametrize("config", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_config_runs_to_the_end(config, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(config), "--out", str(out),
                           "--wait"], capture_output=True, text=True)   # --wait: recording.rrd is written after
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["simulated_time"] == pytest.approx(summary["stop_time"] - summary["start_time"])
    assert (out / "traces.parquet").exists() and (out / "recording.rrd").exists()


def test_hand_admittance_follower_follows_the_leader(tmp_path):
    """The admittance follower ends near the leader's last position and stops when released."""
    config = next(c for c in CONFIGS if c.stem == "hand_admittance")
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(config), "--out", str(out)],
                   check=True, capture_output=True)
    t = pq.read_table(out / "traces.parquet")
    leader = np.column_stack([t.column(f"human.hand_pose[{i}]").to_numpy() for i in (1, 2)])
    follower = np.column_stack([0.4 + t.column("adm.displacement[1]").to_numpy(),
                                -0.25 + t.column("adm.displacement[2]").to_numpy()])
    time = t.column("time").to_numpy()
    gap = np.linalg.norm(leader - follower, axis=1)
    # while moving at 0.05-0.1 m/s the follower lags by about v B / K (1-3 cm); standing still, it catches up
    assert np.max(gap) < 0.04
    assert gap[np.searchsorted(time, 17.49)] < 2e-3 and gap[-1] < 2e-4
    assert abs(t.column("adm.velocity[1]").to_numpy()[-1]) < 1e-3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["events"]["leader lets go"] == [pytest.approx(17.5)]


def test_cosot_demo_simulates_every_fmu_with_fmpy(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "demo", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from cosot.fmus import entities

    for name in entities.ENTITIES:
        for version in (2, 3):
            assert (tmp_path / f"{name}_fmi{version}.csv").stat().st_size > 0
