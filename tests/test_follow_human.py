"""Led by the hand (configs/follow_human.toml, paper 001 VI-B Fig. 5 a-d), every part an FMU, in MuJoCo.

The person's hand holds the robot's gripper through the plant's weld; nothing feeds the force in. The
person leads forward, sideways, around a turn and backward, then stands. The bounds are issue 13's for
follow_human; its ZMP tracking (34 / 38 mm RMS against 20 mm) is the walking controller's (issue 12) and
not asserted here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosot.models.walking.safe_area import DEFAULT_POLYGON_RIGHT, DEFAULT_THETA_RIGHT
from cosot.orchestrator.api import load_system
from cosot.reports.walking import _yaw

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "follow_human.toml"
STANDS_FROM = 3.0 + 10.0 + 8.0 + 8.0 + 8.0     # [s] the person stands still from here (the config's legs)


@pytest.fixture(scope="module")
def led(tmp_path_factory):
    out = tmp_path_factory.mktemp("follow_human") / "run"
    result = load_system(CONFIG).run(out, reports="none")
    return result, json.loads((out / "summary.json").read_text())


def test_the_person_leads_the_robot_through_fig_5_without_a_fall(led):
    """Forward 0.95 m, sideways 0.375 m, a 1.125 rad turn, backward 0.375 m: the robot follows every leg."""
    result, summary = led
    assert result.status == "ok" and summary["fell"] is None, summary.get("fell")
    assert result.time[-1] >= 40.0
    t = result.time
    for begin, end, what in ((3.0, 13.0, "forward"), (13.0, 21.0, "sideways"), (29.0, 37.0, "backward")):
        a, b = np.searchsorted(t, begin), np.searchsorted(t, end + 1.0)    # the robot lags the hand by ~1 s
        hand = np.array([result[f"human.hand_pose[{k}]"][b] - result[f"human.hand_pose[{k}]"][a] for k in (1, 2)])
        feet = np.array([[result[f"robot.{side}_foot_pose[{k}]"] for k in (1, 2)] for side in ("left", "right")])
        moved = feet[:, :, b].mean(axis=0) - feet[:, :, a].mean(axis=0)      # the feet's midpoint
        assert np.linalg.norm(hand) > 0.3, what
        # the feet went the hand's way, most of its distance
        assert moved @ hand / np.linalg.norm(hand) > 0.6 * np.linalg.norm(hand), (what, moved, hand)

    def yaw(name):
        return np.unwrap(_yaw(np.column_stack([result[f"{name}[{k}]"] for k in (4, 5, 6, 7)])))
    a, b = np.searchsorted(t, 21.0), np.searchsorted(t, 30.0)           # the turn, 21-29 s
    turned_hand, turned_base = yaw("human.hand_pose")[b] - yaw("human.hand_pose")[a], \
        yaw("robot.base_pose")[b] - yaw("robot.base_pose")[a]
    assert abs(turned_hand) > 1.0 and turned_base * turned_hand > 0.6 * turned_hand ** 2, (turned_hand, turned_base)


def test_the_pull_stays_gentle(led):
    """Issue 13's bounds for a led walk: wrist force <= 50 N peak and <= 15 N RMS (measured 42.0 N, 10.1 N)."""
    figures = led[1]["led_walk"]
    assert figures["led_hand"] == "right"
    assert figures["wrist_force_peak"] <= 50.0, figures
    assert figures["wrist_force_rms"] <= 15.0, figures
    assert figures["hand_error_peak"] < 0.05, figures             # the weld holds the hands together


def test_the_robot_ends_at_rest_offset_from_the_hand(led):
    """At the end, the base is within 0.10 m and 0.10 rad of its start offset from the person's hand."""
    figures = led[1]["led_walk"]
    assert figures["base_offset_error"] <= 0.10, figures
    assert figures["base_yaw_offset_error"] <= 0.10, figures


def test_every_step_is_decided_on_line(led):
    """No plan: the decider's modifications make every step; standing, the person gets steps on the spot."""
    result, summary = led
    figures = summary["led_walk"]
    assert figures["steps_decided"] >= 15 and figures["steps_refused"] == 0, figures
    assert figures["steps_accepted"] == figures["steps_decided"], figures
    assert figures["steps_on_the_spot"] >= 2, figures
    request = result["footsteps.step_request"] > 0.5
    forward = result["footsteps.next_footprint[1]"][request]
    assert np.max(forward) > 0.05                                  # walking steps forward, from the pull


def _inside(point, polygon) -> bool:
    """point in the convex counter-clockwise polygon (to 1e-9 m: the decider's clip lands on its edges)."""
    V = np.asarray(polygon)
    E = np.roll(V, -1, axis=0) - V
    return bool(np.all(E[:, 0] * (point[1] - V[:, 1]) - E[:, 1] * (point[0] - V[:, 0]) >= -1e-9))


def test_every_decided_footprint_is_inside_the_safe_area(led):
    """The decider's footprints (relative to the support foot) lie in the SafeArea, mirrored for the left foot."""
    result, _ = led
    request = np.nonzero(result["footsteps.step_request"] > 0.5)[0]
    right = np.asarray(DEFAULT_POLYGON_RIGHT)
    left = right[::-1] * [1.0, -1.0]                  # mirrored in y, still counter-clockwise
    theta_min, theta_max = DEFAULT_THETA_RIGHT
    checked = 0
    for i in request:
        phase = result["pg.support_phase"][i]
        if phase < 0.5:
            continue
        x, y, theta = (result[f"footsteps.next_footprint[{k}]"][i] for k in (1, 2, 3))
        swing_right = phase < 1.5                     # left support: the right foot swings
        polygon, (lo, hi) = (right, (theta_min, theta_max)) if swing_right else (left, (-theta_max, -theta_min))
        assert _inside((x, y), polygon), (result.time[i], x, y)
        assert lo - 1e-9 <= theta <= hi + 1e-9, (result.time[i], theta)
        checked += 1
    assert checked >= 40


def test_standing_still_the_person_gets_steps_on_the_spot(led):
    """Once the person stands, the robot steps on the spot: its landings stay within 1 cm of each other."""
    result, _ = led
    t = result.time
    late = t >= STANDS_FROM + 4.0                      # the robot has caught up with the hand (it lags ~1 s)
    request = (result["footsteps.step_request"] > 0.5) & late
    assert request.sum() >= 3
    assert np.all(np.abs(result["footsteps.next_footprint[1]"][request]) < 0.01)    # no step forward or back
    for side in ("left", "right"):
        contact = result[f"robot.contacts[{1 if side == 'left' else 2}]"] > 0.5
        xy = np.column_stack([result[f"robot.{side}_foot_pose[{k}]"] for k in (1, 2)])[late & contact]
        assert np.max(np.linalg.norm(xy - xy.mean(axis=0), axis=1)) < 0.01, side


def test_every_landing_is_where_it_was_decided_and_the_error_does_not_grow(led):
    """Bounded drift: each decided footprint, put in the world from the measured support foot at the decision,
    against where the swing foot stands at the next decision (it has landed): within 10 mm for all the lead's
    steps (measured: 8.6 mm at most, 6 mm typical), and no larger over the last ten than over the first ten."""
    result, _ = led
    t = result.time
    feet = {side: np.column_stack([result[f"robot.{side}_foot_pose[{k}]"] for k in range(1, 8)])
            for side in ("left", "right")}
    request = np.nonzero(result["footsteps.step_request"] > 0.5)[0]
    errors = []
    for n, i in enumerate(request[:-1]):
        left_support = result["pg.support_phase"][i] < 1.5
        support, swing = (feet["left"], feet["right"]) if left_support else (feet["right"], feet["left"])
        yaw = _yaw(support[i, 3:])
        step = np.array([result[f"footsteps.next_footprint[{k}]"][i] for k in (1, 2)])
        target = support[i, :2] + np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]) @ step
        errors.append(np.linalg.norm(swing[request[n + 1], :2] - target))
    errors = np.array(errors)
    assert len(errors) >= 40 and t[request[-1]] > 40.0
    assert errors.max() < 0.010, errors.max()
    assert errors[-10:].max() <= errors[:10].max() + 0.002, (errors[:10], errors[-10:])
