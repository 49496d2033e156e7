"""A walk led by the hand (configs/lead_forward.toml, paper 001 VI-B Fig. 5 a), every part an FMU, in MuJoCo.

The person's hand holds the robot's gripper through the plant's weld; nothing feeds the force in. The
bounds are issue 13's for follow_human where this forward lead meets them (no fall, the wrist force, the
base's end offset); its ZMP tracking (20-70 mm RMS) is the walking controller's and not asserted here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosot.orchestrator.api import load_system

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "lead_forward.toml"


@pytest.fixture(scope="module")
def led(tmp_path_factory):
    out = tmp_path_factory.mktemp("lead_forward") / "run"
    result = load_system(CONFIG).run(out, reports="none")
    return result, json.loads((out / "summary.json").read_text())


def test_the_person_leads_the_robot_forward_without_a_fall(led):
    result, summary = led
    assert result.status == "ok" and summary["fell"] is None, summary.get("fell")
    base = result["robot.base_pose[1]"]
    hand = result["human.hand_pose[1]"]
    assert hand[-1] - hand[0] == pytest.approx(0.95, abs=1e-6)     # 10 s at 0.1 m/s, 0.5 s ramps at both ends
    assert base[-1] - base[0] > 0.85                                # and the robot followed


def test_the_pull_stays_gentle(led):
    """Issue 13's bounds for a led walk: wrist force <= 50 N peak and <= 15 N RMS (measured 30 N, 12.6 N)."""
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
