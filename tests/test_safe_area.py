"""The SafeArea study (issue 17; paper 001 V-B, Fig. 4): the study command on a handful of samples, the
committed study's size and what its polygon claims, the decider's default, and the SafeArea run again (its
corners, a walk of 20 random steps inside).

The committed study is configs/safe_area/study.json and samples.csv, its polygon configs/params/safe_area.toml
(made by the command the parameter file names); these tests read them, they do not run the study again.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from cosot.models.walking.safe_area import DEFAULT_POLYGON_RIGHT, DEFAULT_THETA_RIGHT, check_polygon
from cosot.orchestrator import safe_area as sa
from cosot.reports import safe_area as analysis

COSOT = [sys.executable, "-m", "cosot.orchestrator.cli"]


def _claim_holds(steps: list[dict], polygon: np.ndarray, theta, margin: float, theta_margin: float) -> int:
    """Every step from a start in the prism to a target in it is feasible, and every failed step from a start
    in it lands at least ``margin`` outside the polygon (its yaw within the limits widened); the count of
    steps from and to it."""
    X = np.array([[s["x"], s["y"], s["theta"]] for s in steps])
    S = np.array([[s["start_x"], s["start_y"], s["start_theta"]] for s in steps])
    ok = np.array([s["feasible"] for s in steps])
    rechecked = np.array([s["variant"] < 0 for s in steps])      # a corner that failed: its vertex pulled in
    lo, hi = theta
    start_in = (analysis.signed_distance(S[:, :2], polygon) >= -1e-6) & (S[:, 2] >= lo - 1e-6) & \
        (S[:, 2] <= hi + 1e-6)
    band = (X[:, 2] >= lo - theta_margin) & (X[:, 2] <= hi + theta_margin)
    failed = ~ok & start_in & band
    distance = analysis.signed_distance(X[:, :2], polygon)
    assert np.all(distance[failed & ~rechecked] <= -margin + 1e-4) and np.all(distance[failed & rechecked] < 0)
    inside = start_in & (analysis.signed_distance(X[:, :2], polygon) >= 0) & (X[:, 2] >= lo) & (X[:, 2] <= hi)
    assert ok[inside].all()
    return int(inside.sum())


def test_the_study_command_on_a_handful_of_samples(tmp_path):
    """`cosot safe-area` end to end on 8 variants drawn near the stance: the sweep, the steps, the fit, the
    corners run again, the walk inside; every output written and the fit's claim true of its samples."""
    out = tmp_path / "study"
    done = subprocess.run([*COSOT, "safe-area", "--samples", "8", "--seed", "3",
                           "--box=-0.1:0.12,-0.22:-0.13,-0.12:0.12", "--workers", "2", "--out", str(out),
                           "--no-build", "--quiet"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    record = json.loads((out / "study.json").read_text())
    steps = sa.read_samples(out / "samples.csv")
    assert record["samples"] == 8 and record["steps"] == 16 == len(steps) - record["steps_rechecked"]
    assert {s["step"] for s in steps} == {1, 2} and (out / "safe_area.png").stat().st_size > 10_000
    polygon, theta = sa.read_params(out / "safe_area.toml")
    check_polygon(polygon)
    assert analysis.signed_distance(np.array([analysis.STANCE[:2]]), polygon)[0] > 0
    np.testing.assert_allclose(polygon, record["fit"]["polygon"], atol=5e-5)
    assert _claim_holds(steps, polygon, theta, record["fit"]["margin"], record["fit"]["theta_margin"]) >= 1
    corners = record["rounds"][-1]["corners"]
    assert len(corners) == 12 and all(c["feasible"] for c in corners) and record["corners_feasible"]
    assert record["walk"]["status"] == "ok" and not record["walk"]["fell"] and record["walk"]["steps"] == 20


def test_the_committed_study_is_at_its_documented_size_and_its_polygon_holds():
    record = json.loads((sa.RESULTS / "study.json").read_text())
    steps = sa.read_samples(sa.RESULTS / "samples.csv")
    assert record["steps"] >= 500 and record["samples"] * 2 >= record["steps"] >= record["samples"]
    assert len(steps) == record["steps"] + record["steps_rechecked"]
    polygon, theta = sa.read_params()
    fit = record["fit"]
    np.testing.assert_allclose(polygon, fit["polygon"], atol=5e-5)
    np.testing.assert_allclose(theta, fit["theta_limits"], atol=5e-5)
    assert record["corners_feasible"] and not record["walk"]["fell"]
    assert _claim_holds(steps, polygon, theta, fit["margin"], fit["theta_margin"]) == fit["steps_inside"] > 0


def test_the_decider_s_default_is_the_study_s():
    """models/walking/safe_area.py's default SafeArea is configs/params/safe_area.toml, its comment names the
    study's command, date and sample count."""
    polygon, theta = sa.read_params()
    np.testing.assert_allclose(np.array(DEFAULT_POLYGON_RIGHT), polygon, atol=5e-5)
    np.testing.assert_allclose(DEFAULT_THETA_RIGHT, theta, atol=5e-5)
    record = json.loads((sa.RESULTS / "study.json").read_text())
    source = (sa.ROOT / "models" / "walking" / "safe_area.py").read_text()
    for words in (record["command"], record["date"], f"{record['samples']} variants", f"{record['steps']} steps"):
        assert words in source, words
    params = tomllib.loads(sa.PARAMS_FILE.read_text())
    assert set(params) == {"safe_area", "theta_limits"} and record["command"] in sa.PARAMS_FILE.read_text()


@pytest.mark.parametrize("seed", [17])
def test_the_safe_area_is_walked_again(tmp_path, seed):
    """Every corner of the prism (6 vertices at both yaw limits), each by a run of its own from the standing
    start, is a feasible step; a walk of 20 random steps drawn inside it does not fall."""
    report = sa.run_check(tmp_path / "check", workers=2, seed=seed)
    bad = [c for c in report["corners"] if not c["feasible"]]
    assert len(report["corners"]) == 12 and not bad, bad
    walk = report["walk"]
    assert walk["status"] == "ok" and not walk["fell"] and walk["steps_taken"] >= 20, walk
    footprints = np.array(walk["footprints"])
    assert len(footprints) == 20
    polygon, theta = sa.read_params()
    rights = footprints[0::2]
    lefts = footprints[1::2] * [1, -1, -1]                       # mirrored into the right foot's frame
    for fp in np.vstack([rights, lefts]):
        assert analysis.signed_distance(fp[None, :2], polygon)[0] >= 0 and theta[0] <= fp[2] <= theta[1]


def test_the_study_knows_the_generator_queue():
    """orchestrator/safe_area.py may not import models/ (the house's direction): its QUEUE copy of the pattern
    generator's NQ is held equal here, as the walks it writes fill initial_footprints to 3 NQ values."""
    from cosot.models.walking.pg.declaration import NQ
    from cosot.orchestrator import safe_area
    assert safe_area.QUEUE == NQ
