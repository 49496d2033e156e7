"""6D pose of a frame in the world (paper 000's FeaturePoint6d).

s = (p, R): the frame's origin p [m] and rotation R in the world; s* = (p*, R*)
arrives as a pose (x, y, z, qw, qx, qy, qz).

Error (6, world axes): e = (p - p*, log(R R*^T)): the position error [m], then
the rotation vector [rad] that turns R* into R about world axes (its norm is
the angle between the two orientations, in [0, pi)).

Jacobian: with the LOCAL_WORLD_ALIGNED frame Jacobian (v_p = J_lin v, w = J_ang v),
dp/dt = J_lin v and, for E = R R*^T = exp([e_R]), dE/dt = [w] E, so
de_R/dt = J_l^-1(e_R) w with the left Jacobian of SO(3). Hence
J = [J_lin; J_l^-1(e_R) J_ang] (L_s = diag(I, J_l^-1), eq. 7).

Feed-forward: a reference twist (v*, w*) (world axes, the origin's velocity
then the angular velocity) contributes (v*, J_r^-1(e_R) w*) to de*/dt, so
that e keeps -lambda e while the reference moves.
"""

from __future__ import annotations

from typing import Sequence

import casadi as cs
import numpy as np

from ...robot import so3
from .base import Feature, FeatureValue, check_frame, placement_function, quaternion_wxyz_from_rotation


class PoseFeature(Feature):
    """Position and orientation of ``frame`` (a key of the SymbolicRobot's frames)."""

    kind = "pose"
    velocity_unit = ""

    def __init__(self, frame: str, mask: Sequence[str] | None = None):
        super().__init__(mask)
        self.frame = frame

    @property
    def rows(self) -> tuple[str, ...]:
        return ("x", "y", "z", "rx", "ry", "rz")

    @property
    def reference_size(self) -> int:
        return 7

    @property
    def reference_description(self) -> str:
        return f"desired pose of {self.frame}: position [m] then unit quaternion (w, x, y, z), world frame"

    @property
    def velocity_size(self) -> int:
        return 6

    def _evaluate(self, robot, reference, velocity):
        check_frame(robot, self.frame, "pose feature")
        pos, rot = robot.frame_placement(self.frame)
        jac = robot.frame_jacobian(self.frame)
        pos_des = reference[0:3]
        rot_des = so3.rotation_from_quaternion_wxyz(reference[3:7])
        e_rot = so3.log3(cs.mtimes(rot, rot_des.T))
        jac_rot = cs.mtimes(so3.left_jacobian_inverse(e_rot), jac[3:6, :])
        if velocity is None:
            ff = cs.SX(6, 1)
        else:
            ff = cs.vertcat(velocity[0:3], cs.mtimes(so3.right_jacobian_inverse(e_rot), velocity[3:6]))
        return FeatureValue(
            value=cs.vertcat(pos, cs.vec(rot)),
            desired=cs.vertcat(pos_des, cs.vec(rot_des)),
            error=cs.vertcat(pos - pos_des, e_rot),
            jacobian=cs.vertcat(jac[0:3, :], jac_rot),
            feedforward=ff,
        )

    def current_reference(self, robot, q):
        pos, rot = (v.full() for v in placement_function(robot, self.frame)(q))
        return np.concatenate([pos.ravel(), quaternion_wxyz_from_rotation(rot)])

    def describe(self) -> str:
        return super().describe() + f" of {self.frame}"
