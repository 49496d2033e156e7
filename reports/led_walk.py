"""The figures of a walk led by the hand (paper 001 VI-B), from a run's traces, for summary.json.

A led walk is a run whose traces hold a person's hand (a component with a 7-element ``hand_pose``
output, cosot's ``human``), the robot's hands (``left_hand_pose``, ``right_hand_pose``) and wrist
sensors (``left_wrist_wrench``, ``right_wrist_wrench``), its base (``base_pose``), and a pattern
generator's on-line modifications (``modification_status``) requested by a footstep decider
(``step_request`` with ``next_footprint``). The led hand is the robot hand nearest the person's at the
start. Figures:

* ``wrist_force_peak``, ``wrist_force_rms`` [N]: the norm of the led wrist's force;
* ``hand_error_peak``, ``hand_error_rms`` [m]: the distance between the person's hand and the robot's;
* ``base_offset_error`` [m] and ``base_yaw_offset_error`` [rad]: how far the base ends from where the
  person's path puts it: the base's offset from the person's hand (in the hand's heading frame) at the
  end against the same offset at the start;
* ``steps_decided``, ``steps_accepted``, ``steps_refused``, ``steps_on_the_spot``: the decider's
  requests, those the generator took and refused (its ``modification_status`` after the request), and
  the decided footprints that are steps on the spot (within 1 cm and 0.02 rad of (0, +-width, 0),
  ``width`` the first decision's lateral distance);
* ``fell``.
"""

from __future__ import annotations

import numpy as np

from .interaction import component_with, vector
from .walking import _yaw


def _in_heading(pose: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, float]:
    """``point`` (x, y) in the frame of ``pose``'s position and heading."""
    yaw = float(_yaw(pose[None, 3:7])[0])
    c, s = np.cos(yaw), np.sin(yaw)
    d = point - pose[0:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]), yaw


def led_walk_figures(time: np.ndarray, traces: dict[str, np.ndarray]) -> dict | None:
    """The figures above, or None for a run that is not a led walk."""
    person = component_with(traces, "hand_pose", 7)
    robot = component_with(traces, "base_pose", 7)
    if person is None or robot is None or len(time) < 2:
        return None
    sides = [s for s in ("left", "right") if component_with(traces, f"{s}_hand_pose", 7) == robot
             and component_with(traces, f"{s}_wrist_wrench", 6) == robot]
    if not sides:
        return None
    hand = vector(traces, person, "hand_pose", 1, 7)
    robot_hands = {s: vector(traces, robot, f"{s}_hand_pose", 1, 7) for s in sides}
    side = min(sides, key=lambda s: np.linalg.norm(robot_hands[s][0, 0:3] - hand[0, 0:3]))
    force = np.linalg.norm(vector(traces, robot, f"{side}_wrist_wrench", 1, 3), axis=1)
    error = np.linalg.norm(robot_hands[side][:, 0:3] - hand[:, 0:3], axis=1)
    base = vector(traces, robot, "base_pose", 1, 7)
    start, yaw0 = _in_heading(hand[0], base[0, 0:2])
    end, yaw1 = _in_heading(hand[-1], base[-1, 0:2])
    base_yaw = _yaw(base[:, 3:7])
    turn = (base_yaw[-1] - yaw1) - (base_yaw[0] - yaw0)
    out = {
        "led_hand": side,
        "wrist_force_peak": float(force.max()),
        "wrist_force_rms": float(np.sqrt(np.mean(force ** 2))),
        "hand_error_peak": float(error.max()),
        "hand_error_rms": float(np.sqrt(np.mean(error ** 2))),
        "base_offset_error": float(np.linalg.norm(end - start)),
        "base_yaw_offset_error": float(abs(np.arctan2(np.sin(turn), np.cos(turn)))),
        "fell": bool(f"{robot}.fallen" in traces and np.max(traces[f"{robot}.fallen"]) >= 0.5),
    }
    out.update(_decisions(traces))
    return out


def _decisions(traces) -> dict:
    decider = component_with(traces, "next_footprint", 3)
    pg = next((n.split(".")[0] for n in traces if n.endswith(".modification_status")), None)
    if decider is None or pg is None or f"{decider}.step_request" not in traces:
        return {}
    request = np.asarray(traces[f"{decider}.step_request"]) > 0.5
    ticks = np.flatnonzero(request & ~np.r_[False, request[:-1]])
    status = np.asarray(traces[f"{pg}.modification_status"])
    footprint = vector(traces, decider, "next_footprint", 1, 3)[ticks]
    after = status[np.minimum(ticks + 2, len(status) - 1)]   # the generator reads the request a tick later
    width = abs(footprint[0, 1]) if len(ticks) else 0.0
    spot = (np.abs(footprint[:, 0]) < 0.01) & (np.abs(np.abs(footprint[:, 1]) - width) < 0.01) & \
        (np.abs(footprint[:, 2]) < 0.02)
    return {"steps_decided": int(len(ticks)), "steps_accepted": int(np.sum(after > 0.5)),
            "steps_refused": int(np.sum(after < -0.5)), "steps_on_the_spot": int(np.sum(spot))}
