"""Walk, then interact (configs/walk_then_interact.toml, paper 000 IV-D), every part an FMU, in MuJoCo.

Talos walks 0.8 m and stops; an event pushes the right-hand task into the running stack; the person takes
the hand (the weld switched on, the decider and the wrist plugged by events); the person leads; the person
lets go; standing, the hand task is removed. Issue 13's bounds: no fall, the higher-priority tasks' errors
jump by <= 1 mm at the push and at the removal, and while the hand is held follow_human's force bounds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosot.orchestrator.api import load_system

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "walk_then_interact.toml"
PUSH, TAKE, LET_GO, REMOVE = 8.0, 10.0, 31.0, 34.0     # [s] the config's events


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("walk_then_interact") / "run"
    result = load_system(CONFIG).run(out, reports="none")
    return result, json.loads((out / "summary.json").read_text())


def _window(t, begin, end):
    return (t >= begin) & (t < end)


def test_no_fall_and_talos_walks_to_the_place_and_stops(run):
    result, summary = run
    assert result.status == "ok" and summary["fell"] is None, summary.get("fell")
    i = np.searchsorted(result.time, PUSH - 0.05)
    assert result["pg.walking"][i] == 0.0                          # standing when the task is pushed
    for side in ("left", "right"):
        assert result[f"robot.{side}_foot_pose[1]"][i] == pytest.approx(0.8, abs=0.02), side
    assert result["pg.walking"][-1] == 0.0 and result["robot.fallen"].max() == 0.0


@pytest.mark.parametrize("at", [PUSH, REMOVE], ids=["push", "removal"])
def test_the_higher_priority_tasks_keep_their_errors_through_the_switch(run, at):
    """Levels 1-4 of the walking stack (feet, CoM, waist) above the hand: their largest error over 0.3 s after
    the switch exceeds the largest over 0.1 s before by 1 mm at most (measured: 0.004 mm and 0)."""
    result, _ = run
    t = result.time
    errors = np.column_stack([result[f"sot.task_errors[{k}]"] for k in (1, 2, 3, 4)])
    before = errors[_window(t, at - 0.1, at)].max(axis=0)
    after = errors[_window(t, at, at + 0.3)].max(axis=0)
    assert np.all(after - before <= 1e-3), (before, after)
    active = result["sot.task_errors[5]"]                       # the hand task's own error moves
    assert np.ptp(active[_window(t, at - 0.1, at + 0.3)]) > 1e-3


def test_while_the_hand_is_held_the_pull_stays_gentle(run):
    """follow_human's bounds between the take and the let-go: <= 50 N peak, <= 15 N RMS (47.2 N, 11.5 N)."""
    result, _ = run
    held = _window(result.time, TAKE, LET_GO)
    force = np.linalg.norm(np.column_stack([result[f"robot.right_wrist_wrench[{k}]"] for k in (1, 2, 3)]), axis=1)
    assert force[held].max() <= 50.0 and np.sqrt(np.mean(force[held] ** 2)) <= 15.0


def test_the_robot_follows_the_hand_and_stands_after_the_let_go(run):
    result, _ = run
    t = result.time
    lead = _window(t, TAKE, LET_GO)
    assert (result["footsteps.step_request"][lead] > 0.5).sum() >= 15       # on-line decisions while held
    standing = t >= REMOVE                                                    # stopped after the let-go
    assert np.all(result["pg.walking"][standing] == 0.0)
    for side in ("left", "right"):
        xy = np.column_stack([result[f"robot.{side}_foot_pose[{k}]"][standing] for k in (1, 2)])
        assert np.max(np.linalg.norm(xy - xy[0], axis=1)) < 0.005, side
    # the person leads 0.55 m forward (11-17 s): the feet follow most of it
    a, b = np.searchsorted(t, TAKE), np.searchsorted(t, 18.0)
    moved = np.mean([result[f"robot.{side}_foot_pose[1]"][b] - result[f"robot.{side}_foot_pose[1]"][a]
                     for side in ("left", "right")])
    assert moved > 0.35, moved
