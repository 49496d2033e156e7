"""Footprints (x, y, theta) on the ground and 7-vector poses (position, unit quaternion w, x, y, z).

Functions work on casadi SX/MX and on floats (numpy) alike.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def _lib(*xs):
    return ca if any(isinstance(x, (ca.SX, ca.MX)) for x in xs) else np


def compose(f, r):
    """Footprint f (+) r: r = (x, y, theta) expressed in the frame of f, returned in f's parent frame."""
    m = _lib(*f, *r)
    c, s = m.cos(f[2]), m.sin(f[2])
    return [f[0] + c * r[0] - s * r[1], f[1] + s * r[0] + c * r[1], f[2] + r[2]]


def relative(f, g):
    """r such that compose(f, r) == g."""
    m = _lib(*f, *g)
    c, s = m.cos(f[2]), m.sin(f[2])
    dx, dy = g[0] - f[0], g[1] - f[1]
    return [c * dx + s * dy, -s * dx + c * dy, g[2] - f[2]]


def yaw_quaternion(theta):
    """Unit quaternion (w, x, y, z) of a rotation theta [rad] about z."""
    m = _lib(theta)
    return [m.cos(theta / 2), 0 * theta, 0 * theta, m.sin(theta / 2)]


def quaternion_yaw(q):
    """Yaw [rad] of a quaternion (w, x, y, z): the heading of its x axis projected on the ground."""
    m = _lib(*q)
    w, x, y, z = q
    return m.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)) if m is np else \
        ca.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quaternion_matrix(q):
    """3x3 rotation matrix (list of rows) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def pose_to_frame(pose):
    """(R rows, t) of a pose 7-vector."""
    return quaternion_matrix(pose[3:7]), list(pose[0:3])


def frame_inverse(R, t):
    Rt = [[R[j][i] for j in range(3)] for i in range(3)]
    return Rt, [-sum(Rt[i][k] * t[k] for k in range(3)) for i in range(3)]


def frame_mul(R1, t1, R2, t2):
    R = [[sum(R1[i][k] * R2[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    t = [sum(R1[i][k] * t2[k] for k in range(3)) + t1[i] for i in range(3)]
    return R, t


def frame_to_footprint(R, t):
    """Projection of a 3D frame on the ground: (x, y, yaw of its x axis)."""
    m = _lib(R[0][0], R[1][0])
    yaw = ca.atan2(R[1][0], R[0][0]) if m is ca else np.arctan2(R[1][0], R[0][0])
    return [t[0], t[1], yaw]
