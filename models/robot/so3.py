"""Rotations over casadi SX for the features and the configuration integrator.

Conventions: a rotation vector ``e`` [rad] has angle ``theta = |e|`` and axis
``e / theta``; ``[e]`` is its 3x3 cross-product matrix. The log map returns the
rotation vector of angle in [0, pi). Every function here is smooth at
``theta = 0``: the ratios that are 0/0 there switch to their Taylor series below
a threshold (``if_else`` compiles to a branch-free select, so both sides are
evaluated, and the unused one is kept finite).
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from . import spatial as sp

# Below these squared angles [rad^2] the closed forms lose digits to cancellation
# and the Taylor series (errors below 1e-17) take over.
_SMALL_LOG = 1e-10
_SMALL_JAC = 1e-4


def quaternion_wxyz_to_xyzw(quat: cs.SX) -> cs.SX:
    return cs.vertcat(quat[1], quat[2], quat[3], quat[0])


def normalized(quat: cs.SX) -> cs.SX:
    """The quaternion divided by its norm (the ports carry unit quaternions; this
    removes the drift of a connected signal, not a zero quaternion)."""
    return quat / cs.sqrt(cs.dot(quat, quat))


def rotation_from_quaternion_wxyz(quat: cs.SX) -> cs.SX:
    """Rotation matrix of a quaternion (w, x, y, z) given as on cosot's pose ports (normalized here)."""
    return sp.rotation_from_quaternion_xyzw(quaternion_wxyz_to_xyzw(normalized(quat)))


def vee(mat: cs.SX) -> cs.SX:
    """The vector w of an antisymmetric [w] (of its antisymmetric part, halved twice: (M - M^T)/2)."""
    return 0.5 * cs.vertcat(mat[2, 1] - mat[1, 2], mat[0, 2] - mat[2, 0], mat[1, 0] - mat[0, 1])


def log3(rot: cs.SX) -> cs.SX:
    """Rotation vector ``e`` with ``exp([e]) = rot`` [rad].

    ``sin(theta) * axis`` is the vee of the antisymmetric part and ``cos(theta)``
    comes from the trace, so ``theta = atan2(|vee|, cos)`` is accurate at every
    angle. At exactly pi the axis is undefined (the antisymmetric part vanishes)
    and the result is 0; within 1e-8 rad of pi it loses digits. Tracking errors
    of a task never come near that.
    """
    s = vee(rot)
    c = 0.5 * (rot[0, 0] + rot[1, 1] + rot[2, 2] - 1)
    s2 = cs.dot(s, s)
    sin_t = cs.sqrt(s2)
    theta = cs.atan2(sin_t, c)
    # theta / sin(theta), 1 + theta^2/6 + 7 theta^4/360 near 0
    ratio = cs.if_else(s2 < _SMALL_LOG, 1 + s2 / 6, theta / cs.fmax(sin_t, 1e-300))
    return ratio * s


def _beta(theta2: cs.SX) -> cs.SX:
    """(1 - (theta/2) cot(theta/2)) / theta^2: the [e]^2 coefficient of the inverse SO(3) Jacobians."""
    theta = cs.sqrt(theta2)
    half = 0.5 * theta
    exact = (1 - half * cs.cos(half) / cs.sin(cs.fmax(half, 1e-300))) / cs.fmax(theta2, 1e-300)
    series = 1.0 / 12 + theta2 / 720 + theta2 * theta2 / 30240
    return cs.if_else(theta2 < _SMALL_JAC, series, exact)


def left_jacobian_inverse(e: cs.SX) -> cs.SX:
    """J_l^-1(e) = I - [e]/2 + beta [e]^2: maps a world angular velocity w to de/dt
    when exp([e]) = R R*^T and dR/dt = [w] R (R* fixed)."""
    ex = sp.skew(e)
    return sp.const(np.eye(3)) - 0.5 * ex + _beta(cs.dot(e, e)) * cs.mtimes(ex, ex)


def right_jacobian_inverse(e: cs.SX) -> cs.SX:
    """J_r^-1(e) = I + [e]/2 + beta [e]^2 = J_l^-1(e) exp([e]): maps the reference's
    angular velocity w* to its contribution to de/dt (feed-forward)."""
    ex = sp.skew(e)
    return sp.const(np.eye(3)) + 0.5 * ex + _beta(cs.dot(e, e)) * cs.mtimes(ex, ex)


def exp3_quaternion_xyzw(w: cs.SX) -> cs.SX:
    """Unit quaternion (x, y, z, w) of exp([w]) for a rotation vector w [rad]."""
    theta2 = cs.dot(w, w)
    theta = cs.sqrt(theta2)
    # sin(theta/2) / theta, 1/2 - theta^2/48 near 0
    k = cs.if_else(theta2 < _SMALL_JAC, 0.5 - theta2 / 48 + theta2 * theta2 / 3840,
                   cs.sin(0.5 * theta) / cs.fmax(theta, 1e-300))
    return cs.vertcat(k * w, cs.cos(0.5 * theta))


def quaternion_product_xyzw(a: cs.SX, b: cs.SX) -> cs.SX:
    """a * b for quaternions stored (x, y, z, w) (Hamilton product: rotation a then b in a's frame)."""
    av, aw = a[0:3], a[3]
    bv, bw = b[0:3], b[3]
    return cs.vertcat(aw * bv + bw * av + sp.cross(av, bv), aw * bw - cs.dot(av, bv))


def se3_translation_factor(w: cs.SX) -> cs.SX:
    """V(w) = I + (1 - cos t)/t^2 [w] + (t - sin t)/t^3 [w]^2, the translation part of exp6:
    exp6(v, w) moves the origin by V(w) v (both in the moving frame)."""
    theta2 = cs.dot(w, w)
    theta = cs.sqrt(theta2)
    safe = cs.fmax(theta, 1e-300)
    a = cs.if_else(theta2 < _SMALL_JAC, 0.5 - theta2 / 24 + theta2 * theta2 / 720,
                   (1 - cs.cos(theta)) / (safe * safe))
    b = cs.if_else(theta2 < _SMALL_JAC, 1.0 / 6 - theta2 / 120 + theta2 * theta2 / 5040,
                   (theta - cs.sin(theta)) / (safe * safe * safe))
    wx = sp.skew(w)
    return sp.const(np.eye(3)) + a * wx + b * cs.mtimes(wx, wx)
