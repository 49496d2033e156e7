"""The reaches of paper 003 standing on Talos' feet, with gravity and the ground (configs/*_standing.toml):
the soles are the support constraint above every level, a CoM task holds the CoM, the lowest level holds
the posture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosot.models.robot import talos
from cosot.orchestrator.api import load_system

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _vec(result, name, n):
    return np.column_stack([np.asarray(result[f"{name}[{i}]"]) for i in range(1, n + 1)])


def _figures(result):
    """CoM error to its goal [m], each sole's horizontal slip from its first-tick position [m] (samples from
    the first tick on: sample 0 precedes it)."""
    com, goal = _vec(result, "robot.com", 3)[1:], _vec(result, "wbc.com_goal", 3)[1:]
    slips = [np.linalg.norm(_vec(result, f"robot.{side}_foot_pose", 7)[1:, :2]
                            - _vec(result, f"robot.{side}_foot_pose", 7)[1, :2], axis=1) for side in ("left", "right")]
    return np.linalg.norm(com - goal, axis=1), slips


@pytest.fixture(scope="module")
def shoulder():
    result = load_system(CONFIGS / "reach_shoulder_limit_standing.toml").run(stop_time=1.5)
    assert result.status == "ok", result.error
    return result


def test_standing_shoulder_reach(shoulder):
    """Fig. 4-5 on the feet: no fall, the CoM within 1 cm of its goal (it stays within a millimetre), neither
    sole slips by 2 mm, and the hand reaches its goal while the shoulder's lateral joint sits on its limit."""
    r = shoulder
    com_err, slips = _figures(r)
    assert np.asarray(r["robot.fallen"]).max() == 0.0
    assert np.asarray(r["robot.contacts[1]"])[1:].min() == 1.0 == np.asarray(r["robot.contacts[2]"])[1:].min()
    print(f"CoM error max {com_err.max() * 1000:.2f} mm, slip max {max(s.max() for s in slips) * 1000:.2f} mm")
    assert com_err.max() < 0.01 and max(s.max() for s in slips) < 0.002
    hand = _vec(r, "robot.right_hand_pose", 7)[1:, :3]
    err = np.linalg.norm(hand - _vec(r, "wbc.right_hand_goal", 3)[1:], axis=1)
    joint = talos.ACTUATED_JOINT_NAMES.index("arm_right_2_joint")
    held = _vec(r, "wbc.jlc_violating", 32)[1:, joint]
    k_goal = int(np.argmax(err < 0.01))
    assert 0 < int(np.argmax(held > 0.5)) < k_goal and err[k_goal:].max() < 0.01 and err[-1] < 0.002
    assert np.asarray(r["wbc.infeasible[3]"]).max() == 0.0


def _intervals(flag, dt=0.001, gap=0.02):
    """[start, end) times [s] of the runs of ``flag``, runs less than ``gap`` apart merged."""
    edges = np.flatnonzero(np.diff(np.r_[0, np.asarray(flag, int), 0]))
    out = []
    for a, b in zip(edges[::2] * dt, edges[1::2] * dt):
        if out and a - out[-1][1] < gap:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return [(round(float(a), 3), round(float(b), 3)) for a, b in out]


@pytest.fixture(scope="module")
def sinusoid():
    result = load_system(CONFIGS / "free_floating_reach_standing.toml").run(stop_time=6.0)
    assert result.status == "ok", result.error
    return result


def test_standing_sinusoid_reach(sinusoid):
    """Fig. 2-3's sinusoid on the feet, 6 s, through both infeasible intervals: no fall, both soles in contact
    throughout, the CoM within 1 cm of its goal and neither sole slipping by 2 mm. Holding the stretched arm
    out sideways needs more than the left shoulder's 22.3 N m (gravity alone reaches 1.08 times it): with
    ``torque_limit`` the hand's level gives way there (torque_scale < 1) instead of the plant clamping the
    torque under the CoM's level, which let the CoM go 2 cm (measured without it: 18-19 mm); the hand is back on
    its goal once the goal comes back within reach."""
    r = sinusoid
    assert np.asarray(r["robot.fallen"]).max() == 0.0
    assert np.asarray(r["robot.contacts[1]"])[1:].min() == 1.0 == np.asarray(r["robot.contacts[2]"])[1:].min()
    com_err, slips = _figures(r)
    assert com_err.max() < 0.01 and max(s.max() for s in slips) < 0.002
    scale = np.asarray(r["wbc.torque_scale"])[1:]
    cut = _intervals(scale < 0.999)
    assert len([c for c in cut if c[1] - c[0] > 0.2]) >= 2    # the hand gave way twice, on each stretch
    assert len(_intervals(np.asarray(r["wbc.infeasible[2]"])[1:] > 0.5)) >= 1
    hand = _vec(r, "robot.left_hand_pose", 7)[1:, :3]
    err = np.linalg.norm(hand - _vec(r, "wbc.left_hand_goal", 3)[1:], axis=1)
    settled = slice(int(2.5 / 0.001), int(4.2 / 0.001))     # between the stretches, the goal within reach
    assert err[settled].max() < 0.01
    tau = _vec(r, "wbc.tau", 32)
    over = (np.abs(tau) / talos.joint_limits().effort).max(axis=1) > 1.0
    print(f"CoM error max {com_err.max() * 1000:.2f} mm, slip max {max(s.max() for s in slips) * 1000:.2f} mm, "
          f"hand within {err[settled].max() * 1000:.1f} mm between the stretches, scaled {cut} s, a torque past "
          f"its effort limit in {over.mean():.1%} of the ticks")


def test_standing_sinusoid_without_the_torque_limit_loses_the_com():
    """The same reach with ``torque_limit`` 0 (paper 003's law as it is): the plant clamps the shoulder's torque
    and the CoM is off by more than 1 cm -- what the limit is for."""
    r = load_system(CONFIGS / "free_floating_reach_standing.toml").run(stop_time=1.5, set={"wbc.torque_limit": 0.0})
    assert r.status == "ok", r.error
    com_err, _ = _figures(r)
    assert com_err.max() > 0.01
