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

# Computed by the SafeArea study (issue 17, orchestrator/safe_area.py) on 2026-12-16 with
#   cosot safe-area --samples 1000 --seed 17 --write
# 1000 variants of configs/safe_area/two_steps.toml through the full walking loop (pg -> stabilizer -> sot
# -> robot in MuJoCo), 2000 steps simulated, 954 feasible (no fall, ZMP margin >= 5 mm away from contact
# changes, landing within 1 cm); the largest hexagon around the standing footprint with a 1 cm / 0.05 rad
# margin, its 12 corners each re-checked by a run of its own. The same numbers as configs/params/safe_area.toml
# (tests/test_safe_area.py holds them equal); the samples are configs/safe_area/samples.csv. The guess it
# replaces: ((-0.05, -0.30), (0.15, -0.30), (0.25, -0.24), (0.25, -0.16), (-0.15, -0.16), (-0.15, -0.26)),
# yaw (-0.35, 0.15). Counter-clockwise, the right foot relative to the left support foot.
DEFAULT_POLYGON_RIGHT = ((0.1597, -0.1864), (-0.0153, -0.1494), (-0.2099, -0.1690), (-0.1737, -0.2872),
                         (0.0026, -0.3525), (0.2084, -0.2954))
DEFAULT_THETA_RIGHT = (-0.15, 0.25)     # [rad]: the right foot turned outwards (< 0) or inwards (> 0)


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
