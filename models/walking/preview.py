"""Kajita's ZMP preview controller, used for the orthogonal correction of paper 001 III-C.

The cart-table model along one axis, sampled at the tick h with the jerk as input:

    x = [c, c', c''],  x+ = A x + B u,  p = C x = c - (z_c/g) c''

Kajita et al. (ICRA 2003) augment it with the sum of ZMP errors and solve a
discrete Riccati equation offline; the control is

    u(k) = -G_i sum_{i<=k} (p(i) - p_ref(i)) - G_x x(k) - sum_{j=1}^{N} G_p(j) p_ref(k+j)

Here p_ref is the difference between the ideal ZMP and the polynomial ZMP of the
pattern generator (the correction must cancel the window's deviation). That
reference is not known long in advance: it appears at once, over the whole
preview window, on the tick a window is replanned. The summed form above then
acts as if it had always been there and kicks the ZMP by tens of centimetres;
the incremental form it is derived from (Katayama et al. 1985, the one Kajita's
gains solve) does not:

    du(k) = -G_i e(k) - G_x (x(k) - x(k-1)) - sum_j G_p(j) (r(k+j) - r(k+j-1)),  u(k) = u(k-1) + du(k)

with r the reference known at tick k. It reaches the finite-horizon optimum
(checked against a least-squares solution in the tests). The deviation is a
polynomial q(tau) on a known interval and zero elsewhere, so the preview sums are
rewritten with the moments M_l(n) = sum_{j=1}^{n} G_p(j) (j h)^l, l = 0..4:

    sum_{j=lo}^{hi} G_p(j) q(tau0 + j h) = sum_l w_l (M_l(hi) - M_l(lo-1)),
    w_l = sum_{i>=l} binom(i, l) q_i tau0^(i-l)

and a tick costs a few table look-ups instead of 2N polynomial evaluations. The
gains and the moment table are computed here once (numpy) and passed to the
kernel as parameters.
"""

from __future__ import annotations

from math import comb
from typing import NamedTuple

import numpy as np

from ..robot import talos

NMOMENTS = 5     # the deviation polynomials are of degree <= 4


class PreviewGains(NamedTuple):
    gain_integral: float
    """G_i [1/s^3 per m of accumulated ZMP error]"""
    gain_state: np.ndarray
    """G_x, on [c, c', c''] (3,)"""
    gain_preview: np.ndarray
    """G_p(j), j = 1..N (N,)"""
    moments: np.ndarray
    """M_l(n), l = 0..4, n = 0..N, shape (5, N+1)"""


def cart_table(z_c: float, g: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the discrete cart-table model, tick h [s], CoM height z_c [m]."""
    A = np.array([[1.0, h, h * h / 2], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    B = np.array([h**3 / 6, h * h / 2, h])
    C = np.array([1.0, 0.0, -z_c / g])
    return A, B, C


def _dare(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: float, tol: float = 1e-12,
          max_iter: int = 200) -> np.ndarray:
    """Stabilising solution of the discrete algebraic Riccati equation (structured doubling)."""
    n = A.shape[0]
    G = np.outer(B, B) / R
    Ak, Gk, Hk = A.copy(), G.copy(), Q.copy()
    eye = np.eye(n)
    for _ in range(max_iter):
        W = np.linalg.inv(eye + Gk @ Hk)
        A1 = Ak @ W @ Ak
        G1 = Gk + Ak @ W @ Gk @ Ak.T
        H1 = Hk + Ak.T @ Hk @ W @ Ak
        done = np.linalg.norm(H1 - Hk) <= tol * max(1.0, np.linalg.norm(H1))
        Ak, Gk, Hk = A1, G1, H1
        if done:
            return (Hk + Hk.T) / 2
    raise RuntimeError("the preview-control Riccati equation did not converge; check z_c, g and the tick")


def preview_gains(z_c: float, g: float = talos.GRAVITY, h: float = 0.005, horizon: int = 320,
                  q_error: float = 1.0, r_jerk: float = 1e-6) -> PreviewGains:
    """Gains of Kajita's preview controller and their moment table.

    :param z_c: CoM height [m]; :param g: gravity [m/s^2]; :param h: tick [s];
    :param horizon: preview length N in ticks (1.6 s at 5 ms by default);
    :param q_error: weight on the ZMP error; :param r_jerk: weight on the jerk.
    """
    if not (z_c > 0 and g > 0 and h > 0 and horizon >= 1 and r_jerk > 0 and q_error > 0):
        raise ValueError(f"preview_gains needs positive z_c, g, h, q_error, r_jerk and horizon >= 1; "
                         f"got z_c={z_c}, g={g}, h={h}, horizon={horizon}, q_error={q_error}, r_jerk={r_jerk}")
    A, B, C = cart_table(z_c, g, h)
    # augmented system on [e_sum, dx] (Katayama's form used by Kajita 2003)
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    Bt = np.concatenate([[C @ B], B])
    Qt = np.zeros((4, 4))
    Qt[0, 0] = q_error
    P = _dare(At, Bt, Qt, r_jerk)
    s = r_jerk + Bt @ P @ Bt
    K = (Bt @ P @ At) / s
    gi, gx = float(K[0]), K[1:].copy()
    Ac = At - np.outer(Bt, K)
    X = -Ac.T @ P @ np.array([1.0, 0.0, 0.0, 0.0])
    gp = np.empty(horizon)
    gp[0] = -gi
    for j in range(1, horizon):
        gp[j] = (Bt @ X) / s
        X = Ac.T @ X
    jh = np.arange(1, horizon + 1) * h
    moments = np.zeros((NMOMENTS, horizon + 1))
    for l in range(NMOMENTS):
        moments[l, 1:] = np.cumsum(gp * jh**l)
    return PreviewGains(gi, gx, gp, moments)


def moment_weights(q, tau0):
    """w_l = sum_{i>=l} binom(i,l) q_i tau0^(i-l): q(tau0 + s) = sum_l w_l s^l (floats or casadi)."""
    n = len(q)
    return [sum(comb(i, l) * q[i] * tau0 ** (i - l) for i in range(l, n)) for l in range(n)]


class PreviewFilter:
    """Plain numpy preview controller on one axis, incremental form (the reference for tests).

    ``step(r_now, r_future, r_future_prev)`` advances one tick: ``r_future`` = r(k+1..k+N)
    and ``r_future_prev`` = r(k..k+N-1), both as known at tick k.
    """

    def __init__(self, z_c: float, g: float, h: float, gains: PreviewGains):
        self.A, self.B, self.C = cart_table(z_c, g, h)
        self.g = gains
        self.x = np.zeros(3)
        self.dx = np.zeros(3)
        self.u = 0.0

    def step(self, r_now: float, r_future: np.ndarray, r_future_prev: np.ndarray) -> np.ndarray:
        n = len(r_future)
        e = self.C @ self.x - r_now
        du = -self.g.gain_integral * e - self.g.gain_state @ self.dx \
            - self.g.gain_preview[:n] @ (np.asarray(r_future) - np.asarray(r_future_prev))
        self.u += du
        x_next = self.A @ self.x + self.B * self.u
        self.dx = x_next - self.x
        self.x = x_next
        return self.x
