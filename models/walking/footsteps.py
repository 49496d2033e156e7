"""The footstep decider entity ``footsteps`` (paper 001 V-A/B).

At the beginning of each single support (``step_begin`` = 1 with a support foot),
the next footprint is where the swing foot must go for the hand to be back at its
rest pose relative to it (eq. 6, paper 001):

    Nfp^sp = Rh^sp(t) (Rh_r^nfp)^-1

Rh^sp(t) is the hand pose in the support-foot frame (from the world poses of the
hand and of the support foot), Rh_r^nfp the hand's rest pose in the frame of the
swing foot (parameters, one per foot). The result is projected on the ground,
(x, y, yaw), and clipped into the SafeArea (:mod:`safe_area`). With the hand at
rest this is the step on the spot.

**No accumulated drift.** The pattern generator places a footprint relative to
the support foot of its own plan; the real support foot is where the robot's
last landing and slips put it. With ``anchor_to_plan`` = 1 the landing decided
from the measured support foot S_m is given relative to the planned one S_p
(``left_foot_plan`` / ``right_foot_plan``, the generator's references):

    Nfp^Sp = Sp^-1 Sm Nfp^Sm     (footprints on the ground: x, y, yaw)

so every landing is anchored to where the robot really is, and a plan's error
no longer adds up step after step. The SafeArea clips Nfp^Sm, the step the robot
really takes.

The entity has no state; its output depends directly on its inputs. The footprint
is computed at every call (a left-support decision in double support) and
``step_request`` is 1 only on the decision tick.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..entity import FOOTPRINT, POSE, CasadiKernel, Entity, Layout, parameter, port
from ..robot import talos
from .pose import compose, frame_inverse, frame_mul, frame_to_footprint, quaternion_matrix, quaternion_yaw, relative
from .safe_area import DEFAULT_POLYGON_RIGHT, DEFAULT_THETA_RIGHT, NVERT, check_polygon, clip

INPUTS = (
    port("hand_pose", 7, "", "hand pose in the world: position [m], unit quaternion (w, x, y, z)", (0, 0, 0, 1, 0, 0, 0), elements=POSE),
    port("left_foot", 7, "", "left sole pose in the world", (0, 0, 0, 1, 0, 0, 0), elements=POSE),
    port("right_foot", 7, "", "right sole pose in the world", (0, 0, 0, 1, 0, 0, 0), elements=POSE),
    port("left_foot_plan", 7, "", "left sole pose of the pattern generator's plan (its left_foot_ref), for "
         "anchor_to_plan", (0, 0, 0, 1, 0, 0, 0), elements=POSE),
    port("right_foot_plan", 7, "", "right sole pose of the plan (right_foot_ref), for anchor_to_plan",
         (0, 0, 0, 1, 0, 0, 0), elements=POSE),
    port("support_phase", 1, "1", "0 double support, 1 left foot support, 2 right foot support"),
    port("step_begin", 1, "1", "1 on the tick a step begins (the pattern generator's step_begin)"),
)
OUTPUTS = (
    port("next_footprint", 3, "", "next footprint (x [m], y [m], theta [rad]) of the swing foot relative to the support foot", elements=FOOTPRINT),
    port("step_request", 1, "1", "1 on a decision tick"),
)
PARAMETERS = (
    parameter("hand_rest_in_left", 7, "", "hand rest pose Rh_r^lf in the left sole frame (position [m], quaternion)",
              talos.RIGHT_HAND_REST_IN_LEFT_SOLE, -10.0, 10.0, elements=POSE),
    parameter("hand_rest_in_right", 7, "", "hand rest pose Rh_r^rf in the right sole frame", talos.RIGHT_HAND_REST_IN_RIGHT_SOLE,
              -10.0, 10.0, elements=POSE),
    parameter("safe_area", 2 * NVERT, "m", "SafeArea polygon (x, y pairs, counter-clockwise) of the right foot "
              "relative to the left support foot; mirrored for the left foot",
              np.ravel(DEFAULT_POLYGON_RIGHT), -2.0, 2.0),
    parameter("theta_limits", 2, "rad", "min and max relative yaw of the right foot; mirrored for the left foot",
              DEFAULT_THETA_RIGHT, -3.2, 3.2),
    parameter("anchor_to_plan", 1, "1", "1: the footprint is given relative to the planned support foot "
              "(left/right_foot_plan), from the measured one (no accumulated drift); 0: relative to the measured "
              "support foot", 0.0, 0.0, 1.0),
)
U = Layout([(p.name, p.size, p.description) for p in INPUTS])
PARAM = Layout([(p.name, p.size, p.description) for p in PARAMETERS])


def _normalized(q):
    n = ca.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    return [q[k] / n for k in range(4)]


def _frame(pose):
    return quaternion_matrix(_normalized([pose[3 + k] for k in range(4)])), [pose[k] for k in range(3)]


def _decide(t, x, u, p):
    Uv, P = U.view(u), PARAM.view(p)
    phase = Uv["support_phase"][0]
    right_support = phase > 1.5
    # support foot and the swing foot's rest pose; in double support decide as for a left support
    sp = [ca.if_else(right_support, Uv["right_foot"][k], Uv["left_foot"][k]) for k in range(7)]
    rest = [ca.if_else(right_support, P["hand_rest_in_left"][k], P["hand_rest_in_right"][k]) for k in range(7)]
    Rs, ts = _frame(sp)
    Rh, th = _frame(Uv["hand_pose"])
    Rr, tr = _frame(rest)
    R1, t1 = frame_mul(*frame_inverse(Rs, ts), Rh, th)          # Rh^sp(t)
    R, tt = frame_mul(R1, t1, *frame_inverse(Rr, tr))          # eq. 6
    fx, fy, fth = frame_to_footprint(R, tt)
    mirror = ca.if_else(right_support, -1, 1)
    verts = [(P["safe_area"][2 * i], P["safe_area"][2 * i + 1]) for i in range(NVERT)]
    cx, cy, cth = clip((fx, mirror * fy), mirror * fth, verts, P["theta_limits"][0], P["theta_limits"][1])
    step = [cx, mirror * cy, mirror * cth]
    plan = [ca.if_else(right_support, Uv["right_foot_plan"][k], Uv["left_foot_plan"][k]) for k in range(7)]
    anchored = relative(_footprint(plan), compose(_footprint(sp), step))
    step = [ca.if_else(P["anchor_to_plan"][0] > 0.5, anchored[k], step[k]) for k in range(3)]
    request = ca.logic_and(Uv["step_begin"][0] > 0.5, phase > 0.5)
    return ca.vertcat(*step, ca.if_else(request, 1, 0))


def _footprint(pose):
    """A pose's footprint on the ground: (x, y, yaw)."""
    return [pose[0], pose[1], quaternion_yaw([pose[3 + k] for k in range(4)])]


@dataclass(frozen=True)
class FootstepFunctions:
    init: ca.Function
    step: ca.Function
    output: ca.Function


@functools.cache  # one casadi build per prefix and process
def build_functions(prefix: str = "footsteps") -> FootstepFunctions:
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x = ca.SX.sym("x", 0)
    u = ca.SX.sym("u", U.size)
    p = ca.SX.sym("p", PARAM.size)
    init = ca.Function(f"{prefix}_init", [p], [ca.SX(0, 1)], ["p"], ["x0"])
    step = ca.Function(f"{prefix}_step", [t, h, x, u, p], [ca.SX(0, 1)], ["t", "h", "x", "u", "p"], ["x_next"])
    output = ca.Function(f"{prefix}_output", [t, x, u, p], [_decide(t, x, u, p)], ["t", "x", "u", "p"], ["y"])
    return FootstepFunctions(init, step, output)


def footsteps_parameter_vector(**overrides) -> np.ndarray:
    """The parameter vector, start values overridden by name; the polygon is checked (convex, CCW)."""
    known = {prm.name: prm for prm in PARAMETERS}
    for name in overrides:
        if name not in known:
            raise ValueError(f"footsteps: no parameter named '{name}'; known: {', '.join(known)}")
    parts = []
    for prm in PARAMETERS:
        v = np.asarray(overrides.get(prm.name, prm.start), float).ravel()
        if v.size != prm.size:
            raise ValueError(f"footsteps: parameter '{prm.name}' needs {prm.size} values, got {v.size}")
        parts.append(v)
    check_polygon(parts[2])
    th = parts[3]
    if not th[0] <= th[1]:
        raise ValueError(f"footsteps: theta_limits {th.tolist()} must be (min, max) with min <= max")
    return np.concatenate(parts)




def footstep_decider_entity(prefix: str = "footsteps") -> Entity:
    """The ``footsteps`` entity: ports, parameters, state size (0) and kernel."""
    f = build_functions(prefix)
    return Entity(
        name=prefix,
        description="Footstep decider (paper 001 V): eq. 6 from the hand pose in the support-foot frame, "
                    "clipped into the SafeArea.",
        inputs=INPUTS, outputs=OUTPUTS, parameters=PARAMETERS,
        kernel=CasadiKernel(f.init, f.step, f.output),
        documentation=__doc__,
    )
