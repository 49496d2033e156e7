"""Plain numpy references of the walking kernels, written straight from the papers' equations.

They share no code path with the casadi kernels beyond the state layout, so
tests hold one against the other, and the benchmarks time the generated C
against them:

* :func:`solve_window` — the window of paper 001 III-A in the V, W unknowns of
  eq. 2 with cosh/sinh rows, solved by numpy.linalg.solve;
* :func:`com_at` / :class:`TickReference` — the closed form (eq. 1-2) at one time,
  from the pattern generator's state vector;
* :func:`decide_footstep` — eq. 6 and the SafeArea clipping of paper 001 V.
"""

from __future__ import annotations

from math import cosh, sinh, sqrt

import numpy as np

NCOEF = 5


def _particular(a: np.ndarray, w2: float) -> np.ndarray:
    """CoM polynomial A with A - A''/w^2 = a (coefficients lowest first)."""
    A = np.zeros_like(a)
    for i in reversed(range(len(a))):
        A[i] = a[i] + ((i + 1) * (i + 2) * A[i + 2] / w2 if i + 2 < len(a) else 0.0)
    return A


def _zmp_polys(T, K, p0, dp0):
    """Per-interval ideal ZMP polynomials (cubic between knots), with the current state on the first."""
    polys = []
    for j, Tj in enumerate(T):
        d = K[j + 1] - K[j]
        polys.append(np.array([K[j], 0.0, 3 * d / Tj**2, -2 * d / Tj**3, 0.0]))
    T0 = T[0]
    e0, e1 = p0 - K[0], dp0
    polys[0] = polys[0] + np.array([e0, e1, -3 * e0 / T0**2 - 2 * e1 / T0, 2 * e0 / T0**3 + e1 / T0**2, 0.0])
    return polys


def _bump(T):
    return np.array([0.0, 0.0, T * T, -2 * T, 1.0])


def solve_window(T, Kx, Ky, s0, w):
    """Window coefficients (A [5m x 2], V [m x 2], W [m x 2], alpha first/last [2 x 2]).

    ``s0`` = (c, c', p, p') along x then y; ``Kx``, ``Ky`` the m+1 ZMP knots.
    """
    T = np.asarray(T, float)
    m = len(T)
    w2 = w * w
    n = 2 * m + 2
    out_A = np.zeros((NCOEF * m, 2))
    out_V = np.zeros((m, 2))
    out_W = np.zeros((m, 2))
    out_alpha = np.zeros((2, 2))
    for axis, K in enumerate((Kx, Ky)):
        c0, v0, p0, dp0 = s0[4 * axis: 4 * axis + 4]
        base = _zmp_polys(T, K, p0, dp0)
        PB = [_particular(b, w2) for b in base]
        PX = {0: _particular(_bump(T[0]), w2), m - 1: _particular(_bump(T[-1]), w2)}
        col = {0: 2 * m, m - 1: 2 * m + 1}

        def pv(P, tau):
            return np.polynomial.polynomial.polyval(tau, P), \
                np.polynomial.polynomial.polyval(tau, np.polynomial.polynomial.polyder(P))

        M = np.zeros((n, n))
        b = np.zeros(n)
        # initial CoM position and velocity
        M[0, 0] = 1.0
        M[0, col[0]] += pv(PX[0], 0.0)[0]
        b[0] = c0 - pv(PB[0], 0.0)[0]
        M[1, m] = w
        M[1, col[0]] += pv(PX[0], 0.0)[1]
        b[1] = v0 - pv(PB[0], 0.0)[1]
        r = 2
        for j in range(m - 1):
            ch, sh = cosh(w * T[j]), sinh(w * T[j])
            # position: V_j ch + W_j sh + P_j(T) = V_{j+1} + P_{j+1}(0)
            M[r, j], M[r, m + j], M[r, j + 1] = ch, sh, -1.0
            if j in PX:
                M[r, col[j]] += pv(PX[j], T[j])[0]
            if j + 1 in PX:
                M[r, col[j + 1]] -= pv(PX[j + 1], 0.0)[0]
            b[r] = pv(PB[j + 1], 0.0)[0] - pv(PB[j], T[j])[0]
            # velocity
            M[r + 1, j], M[r + 1, m + j], M[r + 1, m + j + 1] = w * sh, w * ch, -w
            if j in PX:
                M[r + 1, col[j]] += pv(PX[j], T[j])[1]
            if j + 1 in PX:
                M[r + 1, col[j + 1]] -= pv(PX[j + 1], 0.0)[1]
            b[r + 1] = pv(PB[j + 1], 0.0)[1] - pv(PB[j], T[j])[1]
            r += 2
        j = m - 1
        ch, sh = cosh(w * T[j]), sinh(w * T[j])
        M[r, j], M[r, m + j] = ch, sh
        M[r, col[j]] += pv(PX[j], T[j])[0]
        b[r] = K[m] - pv(PB[j], T[j])[0]
        M[r + 1, j], M[r + 1, m + j] = w * sh, w * ch
        M[r + 1, col[j]] += pv(PX[j], T[j])[1]
        b[r + 1] = -pv(PB[j], T[j])[1]
        z = np.linalg.solve(M, b)
        for j in range(m):
            a = base[j].copy()
            if j == 0:
                a += z[2 * m] * _bump(T[0])
            if j == m - 1:
                a += z[2 * m + 1] * _bump(T[-1])
            out_A[NCOEF * j: NCOEF * (j + 1), axis] = _particular(a, w2)
        out_V[:, axis] = z[:m]
        out_W[:, axis] = z[m: 2 * m]
        out_alpha[:, axis] = z[2 * m:]
    return out_A, out_V, out_W, out_alpha


def com_at(V: float, W: float, A: np.ndarray, w: float, tau: float) -> tuple[float, float, float, float]:
    """(c, c', c'', p) of eq. 2 at local time tau; p = c - c''/w^2 from eq. 1."""
    e = np.exp(w * tau)
    ch, sh = (e + 1 / e) / 2, (e - 1 / e) / 2
    P = np.polynomial.polynomial
    c = V * ch + W * sh + P.polyval(tau, A)
    dc = w * (V * sh + W * ch) + P.polyval(tau, P.polyder(A))
    ddc = w * w * (V * ch + W * sh) + P.polyval(tau, P.polyder(A, 2))
    return c, dc, ddc, c - ddc / (w * w)


class TickReference:
    """CoM, CoM velocity/acceleration and ZMP (with the correction) from the pg state, in numpy.

    The per-tick reference of the benchmark: what the generated output function
    computes for the CoM/ZMP ports, written as a Python loop over the slots.
    """

    def __init__(self, layout, param_values: dict):
        self.sl = layout.slices
        self.zc = float(param_values["com_height"][0])
        self.g = float(param_values["gravity"][0])
        self.w = sqrt(self.g / self.zc)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        sl, w = self.sl, self.w
        tb = x[sl["tb"]]
        K = x[sl["K"]].reshape(2, -1)
        nslot = len(tb) - 1
        out = np.zeros(8)          # c(2), dc(2), ddc(2), zmp(2)
        slot = nslot
        for k in range(nslot):
            if tb[k] - 1e-7 <= t < tb[k + 1] - 1e-7:
                slot = k
                break
        corr = x[sl["corr"]].reshape(2, 7)    # per axis: c, c', c'', their last change, jerk
        A = x[sl["A"]].reshape(2, nslot, NCOEF)
        V = x[sl["V"]].reshape(2, nslot)
        W = x[sl["W"]].reshape(2, nslot)
        for axis in range(2):
            if slot == nslot:
                c, dc, ddc, p = K[axis, -1], 0.0, 0.0, K[axis, -1]
            else:
                tau = min(max(t - tb[slot], 0.0), tb[slot + 1] - tb[slot])
                c, dc, ddc, p = com_at(V[axis, slot], W[axis, slot], A[axis, slot], w, tau)
            cc = corr[axis]
            out[axis] = c + cc[0]
            out[2 + axis] = dc + cc[1]
            out[4 + axis] = ddc + cc[2]
            out[6 + axis] = p + cc[0] - self.zc / self.g * cc[2]
        return out


# -- footstep decision -----------------------------------------------------------------------

def _quat_matrix(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def homogeneous(pose) -> np.ndarray:
    """4x4 matrix of a pose 7-vector (position, quaternion w, x, y, z)."""
    H = np.eye(4)
    q = np.asarray(pose[3:7], float)
    H[:3, :3] = _quat_matrix(q / np.linalg.norm(q))
    H[:3, 3] = pose[:3]
    return H


def project_polygon(point, vertices) -> np.ndarray:
    """Euclidean projection of a 2D point on a convex polygon (vertices counter-clockwise)."""
    pt = np.asarray(point, float)
    V = np.asarray(vertices, float)
    n = len(V)
    inside = True
    best, best_d = None, np.inf
    for i in range(n):
        a, b = V[i], V[(i + 1) % n]
        e = b - a
        if e[0] * (pt[1] - a[1]) - e[1] * (pt[0] - a[0]) < 0:
            inside = False
        s = np.clip(np.dot(pt - a, e) / max(np.dot(e, e), 1e-18), 0.0, 1.0)
        q = a + s * e
        d = np.dot(pt - q, pt - q)
        if d < best_d:
            best, best_d = q, d
    return pt.copy() if inside else best


def decide_footstep(hand_pose, left_foot, right_foot, support_phase, step_begin,
                    rest_in_left, rest_in_right, polygon_right, theta_right) -> tuple[np.ndarray, float]:
    """Eq. 6 of paper 001 then SafeArea clipping: (next footprint (x, y, theta), step request).

    ``polygon_right`` (counter-clockwise) and ``theta_right`` = (min, max) bound the right
    foot relative to the left support; a left swing uses their mirror image (y, theta -> -y, -theta).
    """
    right_support = support_phase > 1.5
    sp, rest = (right_foot, rest_in_left) if right_support else (left_foot, rest_in_right)
    N = np.linalg.inv(homogeneous(sp)) @ homogeneous(hand_pose) @ np.linalg.inv(homogeneous(rest))
    fp = np.array([N[0, 3], N[1, 3], np.arctan2(N[1, 0], N[0, 0])])
    mirror = np.array([1.0, -1.0, -1.0]) if right_support else np.ones(3)
    local = fp * mirror
    xy = project_polygon(local[:2], polygon_right)
    th = np.clip(local[2], theta_right[0], theta_right[1])
    out = np.array([xy[0], xy[1], th]) * mirror
    request = 1.0 if (step_begin > 0.5 and support_phase > 0.5) else 0.0
    return out, request
