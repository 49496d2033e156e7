"""Integration of the commanded configuration on its manifold (SX), as the SoT's device does.

Joints are Euclidean: q_j <- q_j + h dq_j [rad]. The free flyer moves on SE(3)
exactly as pinocchio.integrate does for a JointModelFreeFlyer: the base twist
dq[0:6] = (v, w) is in the base frame, and the pose is right-multiplied by
exp6(h v, h w): R <- R exp3(h w) (the quaternion exponential), p <- p + R V(h w) h v.
"""

from __future__ import annotations

import casadi as cs

from ..robot import so3
from ..robot import spatial as sp


def integrate_base(pose_wxyz: cs.SX, twist: cs.SX, h) -> cs.SX:
    """Base pose (x, y, z [m], qw, qx, qy, qz) after moving with the base-frame twist
    ``twist`` (v [m/s], w [rad/s]) for h [s]; the quaternion is renormalized."""
    quat_xyzw = so3.quaternion_wxyz_to_xyzw(so3.normalized(pose_wxyz[3:7]))
    rot = sp.rotation_from_quaternion_xyzw(quat_xyzw)
    v, w = h * twist[0:3], h * twist[3:6]
    pos = pose_wxyz[0:3] + cs.mtimes(rot, cs.mtimes(so3.se3_translation_factor(w), v))
    quat = so3.normalized(so3.quaternion_product_xyzw(quat_xyzw, so3.exp3_quaternion_xyzw(w)))
    return cs.vertcat(pos, quat[3], quat[0], quat[1], quat[2])


def integrate_joints(joints: cs.SX, rates: cs.SX, h, lower=None, upper=None, clamp=None) -> cs.SX:
    """q + h dq [rad]; with ``clamp`` (SX flag, 1: on) held inside [lower, upper]."""
    out = joints + h * rates
    if clamp is None:
        return out
    bounded = cs.fmin(cs.fmax(out, lower), upper)
    return cs.if_else(clamp > 0.5, bounded, out)
