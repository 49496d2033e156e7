"""Small spatial-algebra helpers over casadi SX for the symbolic robot.

Spatial vectors follow pinocchio's order: a motion is (linear, angular) and a
force is (force, torque), both taken at the origin of the frame whose axes
express them. Constants enter as *sparse* SX so that casadi drops structural
zeros, and products with exact 0/1 simplify away: the generated code then holds
only the arithmetic the robot's geometry really needs.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as cs
import numpy as np


def const(array) -> cs.SX:
    """A numeric array as SX with its exact zeros made structural."""
    return cs.SX(cs.sparsify(cs.DM(np.asarray(array, dtype=float))))


def skew(w: cs.SX) -> cs.SX:
    """[w]x, the 3x3 matrix of the cross product by w."""
    out = cs.SX(3, 3)
    out[0, 1], out[0, 2] = -w[2], w[1]
    out[1, 0], out[1, 2] = w[2], -w[0]
    out[2, 0], out[2, 1] = -w[1], w[0]
    return out


def cross(a: cs.SX, b: cs.SX) -> cs.SX:
    """a x b for 3-vectors (six products, no skew matrix)."""
    return cs.vertcat(
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def dot(a: cs.SX, b: cs.SX) -> cs.SX:
    return cs.dot(a, b)


def rotation_about_axis(axis: np.ndarray, c: cs.SX, s: cs.SX) -> cs.SX:
    """Rotation by the angle whose cosine and sine are (c, s) about a unit axis.

    Unit axes x, y, z yield the sparse four-entry matrix (Rodrigues otherwise).
    """
    axis = np.asarray(axis, dtype=float)
    for k in range(3):
        if np.array_equal(axis, np.eye(3)[k]):
            i, j = (k + 1) % 3, (k + 2) % 3
            rot = cs.SX(3, 3)
            rot[k, k] = 1
            rot[i, i], rot[i, j] = c, -s
            rot[j, i], rot[j, j] = s, c
            return rot
    outer = const(np.outer(axis, axis))
    return c * const(np.eye(3)) + s * const(_skew_np(axis)) + (1 - c) * outer


def _skew_np(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def rotation_from_quaternion_xyzw(quat: cs.SX) -> cs.SX:
    """Rotation matrix of a quaternion stored (x, y, z, w), Eigen's formula.

    Like pinocchio, the quaternion is used as given (not re-normalized).
    """
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    tx, ty, tz = 2 * x, 2 * y, 2 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return cs.vertcat(
        cs.horzcat(1 - (tyy + tzz), txy - twz, txz + twy),
        cs.horzcat(txy + twz, 1 - (txx + tzz), tyz - twx),
        cs.horzcat(txz - twy, tyz + twx, 1 - (txx + tyy)),
    )


def symmetric(upper: dict[tuple[int, int], cs.SX]) -> cs.SX:
    """3x3 symmetric SX whose mirrored entries are the same nodes."""
    out = cs.SX(3, 3)
    for (i, j), val in upper.items():
        out[i, j] = val
        out[j, i] = val
    return out


_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def rotate_symmetric(rot: cs.SX, inertia: np.ndarray) -> cs.SX:
    """R I R^T for a constant symmetric I, computing the six distinct entries only."""
    ri = cs.mtimes(rot, const(inertia))
    return symmetric({(i, j): cs.dot(ri[i, :].T, rot[j, :].T) for i, j in _UPPER})


def add_symmetric(a: cs.SX, b: cs.SX) -> cs.SX:
    return symmetric({(i, j): a[i, j] + b[i, j] for i, j in _UPPER})


def inverse_symmetric(mat: cs.SX) -> cs.SX:
    """Inverse of a 3x3 symmetric positive definite matrix by its adjugate."""
    a, b, c = mat[0, 0], mat[0, 1], mat[0, 2]
    d, e, f = mat[1, 1], mat[1, 2], mat[2, 2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    inv_det = 1 / (a * c00 + b * c01 + c * c02)
    return symmetric({
        (0, 0): c00 * inv_det, (0, 1): c01 * inv_det, (0, 2): c02 * inv_det,
        (1, 1): c11 * inv_det, (1, 2): c12 * inv_det, (2, 2): c22 * inv_det,
    })


class Inertia(NamedTuple):
    """Spatial inertia about a frame origin: mass m [kg], first moment h = m c
    [kg m] and rotational inertia about the origin I_O [kg m^2] (3x3)."""

    mass: cs.SX | float
    first_moment: cs.SX
    rotational: cs.SX

    def __add__(self, other: "Inertia") -> "Inertia":  # type: ignore[override]
        return Inertia(
            self.mass + other.mass,
            self.first_moment + other.first_moment,
            add_symmetric(self.rotational, other.rotational),
        )

    def momentum(self, lin: cs.SX, ang: cs.SX) -> tuple[cs.SX, cs.SX]:
        """Y (v, w) = (m v + w x h, I_O w + h x v)."""
        h = self.first_moment
        return (self.mass * lin + cross(ang, h), cs.mtimes(self.rotational, ang) + cross(h, lin))

    def matrix(self) -> cs.SX:
        """The 6x6 matrix [[m I, -[h]x], [[h]x, I_O]] (linear first)."""
        hx = skew(self.first_moment)
        return cs.vertcat(
            cs.horzcat(self.mass * const(np.eye(3)), -hx),
            cs.horzcat(hx, self.rotational),
        )


def body_inertia(rot: cs.SX, pos: cs.SX, mass: float, lever: np.ndarray,
                 inertia_com: np.ndarray) -> Inertia:
    """Inertia of a body, given in its joint frame (mass, com lever, inertia at
    the com), seen from a frame where the joint frame has rotation rot and origin pos."""
    com = pos + cs.mtimes(rot, const(lever))
    about_com = rotate_symmetric(rot, inertia_com)
    # parallel-axis theorem: I_O = I_C + m (|c|^2 I - c c^T)
    cc = {(i, j): com[i] * com[j] for i, j in _UPPER}
    sq = cc[0, 0] + cc[1, 1] + cc[2, 2]
    shifted = {(i, j): about_com[i, j] + mass * ((sq if i == j else 0) - cc[i, j]) for i, j in _UPPER}
    return Inertia(mass, mass * com, symmetric(shifted))


def motion_cross(lin: cs.SX, ang: cs.SX, lin2: cs.SX, ang2: cs.SX) -> tuple[cs.SX, cs.SX]:
    """(v, w) x (v2, w2) = (w x v2 + v x w2, w x w2)."""
    return cross(ang, lin2) + cross(lin, ang2), cross(ang, ang2)


def force_cross(lin: cs.SX, ang: cs.SX, force: cs.SX, torque: cs.SX) -> tuple[cs.SX, cs.SX]:
    """(v, w) x* (f, n) = (w x f, w x n + v x f)."""
    return cross(ang, force), cross(ang, torque) + cross(lin, force)
