"""Pose of one frame relative to another (paper 000's FeaturePoint6dRelative: the two feet).

s = (p_ab, R_ab) with p_ab = R_b^T (p_a - p_b) and R_ab = R_b^T R_a: frame a
seen from frame b; s* arrives as a pose (x, y, z, qw, qx, qy, qz) in frame b.

Error (6, axes of frame b): e = (p_ab - p*, log(R_ab R*^T)).

Jacobian, from the two LOCAL_WORLD_ALIGNED frame Jacobians: with d = p_a - p_b,
dp_ab/dt = R_b^T (v_a - v_b + [d] w_b) and dR_ab/dt = [R_b^T (w_a - w_b)] R_ab, so
J = [R_b^T (J_a,lin - J_b,lin + [d] J_b,ang); J_l^-1(e_R) R_b^T (J_a,ang - J_b,ang)].
It depends only on the joints between the two frames (the base cancels).
"""

from __future__ import annotations

from typing import Sequence

import casadi as cs
import numpy as np

from ...robot import so3
from ...robot import spatial as sp
from .base import Feature, FeatureValue, check_frame, placement_function, quaternion_wxyz_from_rotation


class RelativePoseFeature(Feature):
    """Pose of ``frame`` in ``reference_frame``."""

    kind = "relative_pose"

    def __init__(self, frame: str, reference_frame: str, mask: Sequence[str] | None = None):
        super().__init__(mask)
        if frame == reference_frame:
            raise ValueError(f"relative_pose feature: frame and reference_frame are both '{frame}'")
        self.frame = frame
        self.reference_frame = reference_frame

    @property
    def rows(self) -> tuple[str, ...]:
        return ("x", "y", "z", "rx", "ry", "rz")

    @property
    def reference_size(self) -> int:
        return 7

    @property
    def reference_description(self) -> str:
        return (f"desired pose of {self.frame} in {self.reference_frame}: position [m] then unit "
                "quaternion (w, x, y, z)")

    def _evaluate(self, robot, reference, velocity):
        check_frame(robot, self.frame, "relative_pose feature")
        check_frame(robot, self.reference_frame, "relative_pose feature")
        pos_a, rot_a = robot.frame_placement(self.frame)
        pos_b, rot_b = robot.frame_placement(self.reference_frame)
        jac_a, jac_b = robot.frame_jacobian(self.frame), robot.frame_jacobian(self.reference_frame)
        d = pos_a - pos_b
        pos_rel = cs.mtimes(rot_b.T, d)
        rot_rel = cs.mtimes(rot_b.T, rot_a)
        pos_des = reference[0:3]
        rot_des = so3.rotation_from_quaternion_wxyz(reference[3:7])
        e_rot = so3.log3(cs.mtimes(rot_rel, rot_des.T))
        lin = jac_a[0:3, :] - jac_b[0:3, :] + cs.mtimes(sp.skew(d), jac_b[3:6, :])
        ang = jac_a[3:6, :] - jac_b[3:6, :]
        jac = cs.vertcat(cs.mtimes(rot_b.T, lin),
                         cs.mtimes(cs.mtimes(so3.left_jacobian_inverse(e_rot), rot_b.T), ang))
        return FeatureValue(
            value=cs.vertcat(pos_rel, cs.vec(rot_rel)),
            desired=cs.vertcat(pos_des, cs.vec(rot_des)),
            error=cs.vertcat(pos_rel - pos_des, e_rot),
            jacobian=jac,
            feedforward=cs.SX(6, 1),
        )

    def current_reference(self, robot, q):
        pos_a, rot_a = (v.full() for v in placement_function(robot, self.frame)(q))
        pos_b, rot_b = (v.full() for v in placement_function(robot, self.reference_frame)(q))
        return np.concatenate([(rot_b.T @ (pos_a - pos_b)).ravel(), quaternion_wxyz_from_rotation(rot_b.T @ rot_a)])

    def describe(self) -> str:
        return super().describe() + f" of {self.frame} in {self.reference_frame}"
