"""Two frame entities of the led walk (paper 001 IV-B, VI-B): the hand reference and the grip.

**hand_reference.** The admittance (paper 000 eq. 11) turns the wrist wrench into
a displacement ``r = (d, phi)`` of the hand from its rest pose and its velocity
``(v, w)``, both in world axes. The hand task of the stack of tasks (eq. 12-14)
needs a pose and a twist:

    p_ref = p_rest + d,     R_ref = exp([phi]) R_rest,     twist_ref = (v, w)

(``exp`` the SO(3) exponential of the rotation vector phi, applied in the world
frame, so that the rotation of the admittance is about world axes as its
torque is). ``rest`` is where the hand is held when nothing pulls it.

**grip.** A person's hand holds the robot's hand with its own orientation: the
robot's gripper is where the person's hand is, turned by the grip. The grip is
a constant pose ``G`` in the frame of the person's hand H:

    p_out = p_H + R_H p_G,     R_out = R_H R_G,
    v_out = v_H + w_H x (R_H p_G),     w_out = w_H

so the weld of the plant (``hand_target_*``) holds the gripper at ``H G``; with
``G`` the gripper's pose relative to the person's hand at the start, the weld
starts at rest.

Both have no state: their outputs depend directly on their inputs (the
orchestrator orders them between their producers and consumers).
"""

from __future__ import annotations

import casadi as ca

from ..entity import DISPLACEMENT, POSE, TWIST, CasadiKernel, Entity, Layout, parameter, port
from ..robot import so3, spatial

IDENTITY = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
POSE_TEXT = "position [m] then unit quaternion (w, x, y, z), world frame"


def _wxyz(q_xyzw):
    return ca.vertcat(q_xyzw[3], q_xyzw[0:3])


def _kernel(name: str, inputs, params, outputs) -> CasadiKernel:
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    U = Layout([(p.name, p.size, p.description) for p in inputs])
    P = Layout([(p.name, p.size, p.description) for p in params])
    x, u, p = ca.SX.sym("x", 0), ca.SX.sym("u", U.size), ca.SX.sym("p", P.size)
    y = outputs(U.view(u), P.view(p))
    none = ca.SX(0, 1)
    return CasadiKernel(ca.Function(f"{name}_init", [p], [none], ["p"], ["x0"]),
                        ca.Function(f"{name}_step", [t, h, x, u, p], [none], ["t", "h", "x", "u", "p"], ["x_next"]),
                        ca.Function(f"{name}_output", [t, x, u, p], [y], ["t", "x", "u", "p"], ["y"]))


def hand_reference_pose(rest, displacement):
    """rest (+) displacement: the hand task's reference pose (casadi)."""
    q = so3.quaternion_product_xyzw(so3.exp3_quaternion_xyzw(displacement[3:6]),
                                    so3.quaternion_wxyz_to_xyzw(so3.normalized(rest[3:7])))
    return ca.vertcat(rest[0:3] + displacement[0:3], _wxyz(q))


def hand_reference_entity(name: str = "hand_reference") -> Entity:
    inputs = (
        port("displacement", 6, "", "the admittance's displacement of the hand from its rest pose, world axes: "
             "translation [m] then rotation vector [rad]", elements=DISPLACEMENT),
        port("velocity", 6, "", "the admittance's velocity, world axes: linear [m/s] then angular [rad/s]",
             elements=TWIST),
    )
    params = (parameter("rest", 7, "", f"the hand's rest pose, {POSE_TEXT}", IDENTITY, -100.0, 100.0,
                        elements=POSE),)
    outputs = (
        port("pose", 7, "", f"the hand task's reference: rest moved by the displacement, {POSE_TEXT}", IDENTITY,
             elements=POSE),
        port("twist", 6, "", "the hand task's reference twist (the admittance's velocity), world axes",
             elements=TWIST),
    )
    kernel = _kernel(name, inputs, params,
                     lambda u, p: ca.vertcat(hand_reference_pose(p["rest"], u["displacement"]), u["velocity"]))
    return Entity(name=name, description="The hand task's reference from the admittance: rest pose moved by the "
                                         "displacement (paper 001 IV-B)",
                  inputs=inputs, outputs=outputs, parameters=params, kernel=kernel, documentation=__doc__)


def grip_pose(hand, grip):
    """H (+) G: the pose held by a hand H with the grip G (casadi)."""
    R = so3.rotation_from_quaternion_wxyz(hand[3:7])
    q = so3.quaternion_product_xyzw(so3.quaternion_wxyz_to_xyzw(so3.normalized(hand[3:7])),
                                    so3.quaternion_wxyz_to_xyzw(so3.normalized(grip[3:7])))
    return ca.vertcat(hand[0:3] + R @ grip[0:3], _wxyz(q)), R @ grip[0:3]


def grip_entity(name: str = "grip") -> Entity:
    inputs = (
        port("hand_pose", 7, "", f"the person's hand, {POSE_TEXT}", IDENTITY, elements=POSE),
        port("hand_twist", 6, "", "the person's hand twist, world axes: linear [m/s] then angular [rad/s]",
             elements=TWIST),
    )
    params = (parameter("grip", 7, "", "the held pose in the frame of the person's hand: position [m] then unit "
                        "quaternion (w, x, y, z)", IDENTITY, -10.0, 10.0, elements=POSE),)
    outputs = (
        port("pose", 7, "", f"the held pose, {POSE_TEXT}", IDENTITY, elements=POSE),
        port("twist", 6, "", "the held pose's twist, world axes", elements=TWIST),
    )

    def out(u, p):
        pose, arm = grip_pose(u["hand_pose"], p["grip"])
        v, w = u["hand_twist"][0:3], u["hand_twist"][3:6]
        return ca.vertcat(pose, v + spatial.cross(w, arm), w)

    return Entity(name=name, description="The pose a person's hand holds, turned by the grip (paper 001 VI-B)",
                  inputs=inputs, outputs=outputs, parameters=params, kernel=_kernel(name, inputs, params, out),
                  documentation=__doc__)
