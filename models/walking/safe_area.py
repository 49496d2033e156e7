"""The SafeArea of paper 001 V-B (Fig. 4): where the swing foot may land relative to the support foot.

A convex polygon in (x, y) for the right foot relative to the left support foot,
plus bounds on the relative yaw; a left foot relative to the right support uses
the mirror image (y -> -y, theta -> -theta). Clipping is the Euclidean projection
on the polygon and a clamp of theta: a projection on a convex set, so points
inside are kept, points outside go to the nearest boundary point, and clipping
twice changes nothing.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

NVERT = 6    # polygon vertices (structural); repeat a vertex for fewer

# For Talos (feet 0.17 m apart, soles 0.2 x 0.11 m): sagittal steps up to 0.25 m forward (VI-B
# walks with 0.2 m), 0.15 m back, lateral distance 0.16..0.30 m, corners cut; counter-clockwise.
DEFAULT_POLYGON_RIGHT = ((-0.05, -0.30), (0.15, -0.30), (0.25, -0.24), (0.25, -0.16), (-0.15, -0.16), (-0.15, -0.26))
DEFAULT_THETA_RIGHT = (-0.35, 0.15)     # [rad]: turning the right foot outwards more than inwards


def check_polygon(vertices) -> np.ndarray:
    """The vertices as an (n, 2) array; ValueError unless convex and counter-clockwise."""
    V = np.asarray(vertices, float).reshape(-1, 2)
    n = len(V)
    crosses = []
    for i in range(n):
        a, b, c = V[i], V[(i + 1) % n], V[(i + 2) % n]
        e1, e2 = b - a, c - b
        if np.hypot(*e1) < 1e-12:
            continue
        crosses.append(e1[0] * e2[1] - e1[1] * e2[0])
    if len(crosses) < 3 or min(crosses) < -1e-12:
        raise ValueError(f"the SafeArea polygon {V.tolist()} must be convex with its vertices counter-clockwise")
    return V


def clip(point, theta, vertices, theta_min, theta_max):
    """Projection of (x, y) on the polygon and of theta on [theta_min, theta_max] (casadi)."""
    n = len(vertices)
    px, py = point
    inside = 1
    best_x, best_y, best_d = None, None, None
    for i in range(n):
        ax, ay = vertices[i]
        bx, by = vertices[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        inside = ca.logic_and(inside, ex * (py - ay) - ey * (px - ax) >= -1e-12)
        s = ca.fmin(ca.fmax(((px - ax) * ex + (py - ay) * ey) / ca.fmax(ex * ex + ey * ey, 1e-18), 0), 1)
        qx, qy = ax + s * ex, ay + s * ey
        d = (px - qx) ** 2 + (py - qy) ** 2
        if best_d is None:
            best_x, best_y, best_d = qx, qy, d
        else:
            closer = d < best_d
            best_x = ca.if_else(closer, qx, best_x)
            best_y = ca.if_else(closer, qy, best_y)
            best_d = ca.if_else(closer, d, best_d)
    x = ca.if_else(inside, px, best_x)
    y = ca.if_else(inside, py, best_y)
    return x, y, ca.fmin(ca.fmax(theta, theta_min), theta_max)
