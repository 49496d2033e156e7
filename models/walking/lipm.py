"""The analytical ZMP/CoM trajectories of Morisawa et al. (paper 001 III-A).

Along one horizontal axis and on interval j (local time tau = t - t_j, 0 <= tau <= T_j)
the ZMP is a polynomial and the CoM its closed-form LIPM solution:

    p_j(tau) = sum_i a_i tau^i                                          # eq. 1, paper 001
    c_j(tau) = V_j cosh(w tau) + W_j sinh(w tau) + sum_i A_i tau^i      # eq. 2, paper 001

with w = sqrt(g / z_c) and p = c - c''/w^2, which gives A from a (and back):
A_n = a_n, A_{n-1} = a_{n-1}, A_i = a_i + (i+1)(i+2) A_{i+2} / w^2.

The window solver builds the constraints of III-A as one linear system:
initial CoM position and velocity, CoM position and velocity connected at every
interval boundary, terminal CoM position (the last ZMP knot) and velocity (0).
ZMP position and velocity are prescribed at both ends of every interval (the
knots, zero velocity inside the window, the current ZMP state at its start), so
the middle intervals are cubics fully set by their knots; the first and the last
interval carry one more coefficient each (4th order, after Morisawa and
jrl-walkgen's compact form) to absorb the two conditions left: that extra term of
the first interval is the "ZMP deviation" of III-B, the one the time shift
minimises and the preview control of III-C corrects.

The unknowns are written U_j = V_j + W_j and S_j = V_j - W_j (the divergent and
convergent parts of the CoM motion: c + c'/w = U e^{w tau} + ..., c - c'/w =
S e^{-w tau} + ...) and each connection row is scaled by e^{-w T_j}; every matrix
entry is then in [0, 1] whatever the durations, and the sparse QR that casadi
generates for it is well conditioned. V and W are stored, as in eq. 2.

Everything here works on casadi SX scalars and on floats alike.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca

DEG = 4          # highest ZMP degree stored per interval (5 coefficients)
NCOEF = DEG + 1


# -- polynomials as coefficient lists [c0, c1, ...] -------------------------------------------

def poly_eval(c: Sequence, t):
    """Horner evaluation of sum_i c[i] t^i."""
    r = c[-1]
    for ci in reversed(c[:-1]):
        r = r * t + ci
    return r


def poly_der(c: Sequence) -> list:
    return [i * c[i] for i in range(1, len(c))] or [0 * c[0]]


def com_from_zmp(a: Sequence, w2) -> list:
    """CoM polynomial coefficients A of the particular solution for ZMP coefficients a (LIPM)."""
    n = len(a)
    A = [None] * n
    for i in reversed(range(n)):
        A[i] = a[i] + ((i + 1) * (i + 2) * A[i + 2] / w2 if i + 2 < n else 0)
    return A


def zmp_from_com(A: Sequence, w2) -> list:
    """ZMP coefficients a = A - A''/w^2 (the inverse of :func:`com_from_zmp`)."""
    n = len(A)
    return [A[i] - ((i + 1) * (i + 2) * A[i + 2] / w2 if i + 2 < n else 0) for i in range(n)]


def cubic_transition(k0, k1, T) -> list:
    """ZMP going from k0 to k1 over T with zero velocity at both ends: k0 + (k1-k0)(3s^2 - 2s^3)."""
    d = k1 - k0
    return [k0, 0 * d, 3 * d / T**2, -2 * d / T**3, 0 * d]


def hermite_to_rest(e0, e1, T) -> list:
    """The cubic h with h(0)=e0, h'(0)=e1, h(T)=h'(T)=0 (carries the current ZMP state into a window)."""
    return [e0, e1, -3 * e0 / T**2 - 2 * e1 / T, 2 * e0 / T**3 + e1 / T**2, 0 * e0]


def bump(T) -> list:
    """tau^2 (T - tau)^2: the 4th-order term that leaves ZMP position and velocity at both ends unchanged."""
    return [0 * T, 0 * T, T**2, -2 * T, 1 + 0 * T]


def _add(p, q, s=1):
    return [pi + s * qi for pi, qi in zip(p, q)]


def _scale(p, s):
    return [s * pi for pi in p]


def dcm_parts(A: Sequence, w, tau):
    """(Xi, Z) = (Pi + Pi'/w, Pi - Pi'/w) at tau for the CoM particular polynomial Pi with coefficients A."""
    P = poly_eval(A, tau)
    dP = poly_eval(poly_der(A), tau)
    return P + dP / w, P - dP / w


# -- the window -----------------------------------------------------------------------------

def window_base(T: Sequence, K: Sequence, p0, dp0) -> list[list]:
    """Reference ZMP polynomials of a window plus the current-state Hermite term on the first interval.

    ``K`` holds m+1 knots: the ideal ZMP at the start of each interval and at the end.
    """
    m = len(T)
    base = [cubic_transition(K[j], K[j + 1], T[j]) for j in range(m)]
    base[0] = _add(base[0], hermite_to_rest(p0 - K[0], dp0, T[0]))
    return base


def window_system(T: Sequence, K: Sequence, c0, dc0, p0, dp0, w):
    """The linear system M z = b of one window along one axis (casadi SX or floats in, lists out).

    z = [U_1..U_m, S_1..S_m, alpha_first, alpha_last]. Returns (M rows as lists, b list, base polys).
    """
    m = len(T)
    n = 2 * m + 2
    w2 = w * w
    base = window_base(T, K, p0, dp0)
    basis = {0: bump(T[0]), m - 1: bump(T[m - 1])}
    col_alpha = {0: 2 * m, m - 1: 2 * m + 1}
    zero = 0 * w

    def parts(j, tau):
        """(Xi, Z) of the base polynomial and {alpha column: (dXi, dZ)} of interval j at tau."""
        xb, zb = dcm_parts(com_from_zmp(base[j], w2), w, tau)
        extra = {}
        if j in basis:
            xa, za = dcm_parts(com_from_zmp(basis[j], w2), w, tau)
            extra[col_alpha[j]] = (xa, za)
        return xb, zb, extra

    rows, rhs = [], []

    def row():
        return [zero] * n

    xi0 = c0 + dc0 / w
    zeta0 = c0 - dc0 / w
    xb, zb, ex = parts(0, zero)
    r = row(); r[0] = 1 + zero
    for col, (xa, _) in ex.items():
        r[col] = r[col] + xa
    rows.append(r); rhs.append(xi0 - xb)
    r = row(); r[m] = 1 + zero
    for col, (_, za) in ex.items():
        r[col] = r[col] + za
    rows.append(r); rhs.append(zeta0 - zb)

    for j in range(m - 1):
        e = ca.exp(-w * T[j]) if isinstance(w, (ca.SX, ca.MX)) else _exp(-w * T[j])
        xe, ze, exe = parts(j, T[j])
        xs, zs, exs = parts(j + 1, zero)
        # divergent part: U_j e^{wT} + Xi_j(T) = U_{j+1} + Xi_{j+1}(0), scaled by e^{-wT}
        r = row(); r[j] = 1 + zero; r[j + 1] = -e
        for col, (xa, _) in exe.items():
            r[col] = r[col] + e * xa
        for col, (xa, _) in exs.items():
            r[col] = r[col] - e * xa
        rows.append(r); rhs.append(-e * (xe - xs))
        # convergent part: S_j e^{-wT} + Z_j(T) = S_{j+1} + Z_{j+1}(0)
        r = row(); r[m + j] = e; r[m + j + 1] = -1 + zero
        for col, (_, za) in exe.items():
            r[col] = r[col] + za
        for col, (_, za) in exs.items():
            r[col] = r[col] - za
        rows.append(r); rhs.append(-(ze - zs))

    j = m - 1
    e = ca.exp(-w * T[j]) if isinstance(w, (ca.SX, ca.MX)) else _exp(-w * T[j])
    xe, ze, exe = parts(j, T[j])
    kf = K[m]
    # terminal: c(T) = kf and c'(T) = 0, i.e. xi(T) = zeta(T) = kf
    r = row(); r[j] = 1 + zero
    for col, (xa, _) in exe.items():
        r[col] = r[col] + e * xa
    rows.append(r); rhs.append(-e * (xe - kf))
    r = row(); r[m + j] = e
    for col, (_, za) in exe.items():
        r[col] = r[col] + za
    rows.append(r); rhs.append(kf - ze)
    return rows, rhs, base, basis


def _exp(x):
    import math
    return math.exp(x)


def build_window_solver(m: int, name: str) -> ca.Function:
    """casadi Function solving the window of ``m`` intervals for both axes at once.

    Inputs: T[m] durations [s], Kx[m+1], Ky[m+1] ZMP knots [m], s0[8] = the current
    (c, c', p, p') along x then y [m, m/s, m, m/s], w [1/s].
    Outputs: A[5m x 2] CoM polynomial coefficients (interval-major), V[m x 2], W[m x 2],
    dev[5 x 2] the first interval's deviation from the ideal ZMP, alpha_last[1 x 2].
    """
    T = ca.SX.sym("T", m)
    Kx = ca.SX.sym("Kx", m + 1)
    Ky = ca.SX.sym("Ky", m + 1)
    s0 = ca.SX.sym("s0", 8)
    w = ca.SX.sym("w")
    Tl = [T[j] for j in range(m)]
    outs = {"A": [], "V": [], "W": [], "dev": [], "alast": []}
    Ms, bs, bases, basis = [], [], [], None
    for axis, K in enumerate((Kx, Ky)):
        Kl = [K[j] for j in range(m + 1)]
        c0, dc0, p0, dp0 = (s0[4 * axis + k] for k in range(4))
        rows, rhs, base, basis = window_system(Tl, Kl, c0, dc0, p0, dp0, w)
        Ms.append(rows); bs.append(rhs); bases.append(base)
    # the matrix does not depend on the axis: one factorisation, two right-hand sides
    M = ca.vertcat(*[ca.horzcat(*r) for r in Ms[0]])
    B = ca.horzcat(ca.vertcat(*bs[0]), ca.vertcat(*bs[1]))
    Z = ca.solve(M, B)
    w2 = w * w
    for axis in range(2):
        z = Z[:, axis]
        a_first, a_last = z[2 * m], z[2 * m + 1]
        A_all, V_all, W_all = [], [], []
        for j in range(m):
            a = bases[axis][j]
            if j == 0:
                a = _add(a, _scale(basis[0], a_first))
            if j == m - 1:
                a = _add(a, _scale(basis[m - 1], a_last))
            A_all += com_from_zmp(a, w2)
            U, S = z[j], z[m + j]
            V_all.append((U + S) / 2)
            W_all.append((U - S) / 2)
        # first-interval deviation from the ideal (cubic) ZMP: Hermite term + alpha bump
        K0 = (Kx, Ky)[axis][0]
        dev = _add(hermite_to_rest(s0[4 * axis + 2] - K0, s0[4 * axis + 3], Tl[0]),
                   _scale(bump(Tl[0]), a_first))
        if m == 1:
            dev = _add(dev, _scale(bump(Tl[0]), a_last))
        outs["A"].append(ca.vertcat(*A_all))
        outs["V"].append(ca.vertcat(*V_all))
        outs["W"].append(ca.vertcat(*W_all))
        outs["dev"].append(ca.vertcat(*dev))
        outs["alast"].append(a_last)
    return ca.Function(
        name, [T, Kx, Ky, s0, w],
        [ca.horzcat(*outs["A"]), ca.horzcat(*outs["V"]), ca.horzcat(*outs["W"]),
         ca.horzcat(*outs["dev"]), ca.horzcat(*outs["alast"])],
        ["T", "Kx", "Ky", "s0", "w"], ["A", "V", "W", "dev", "alpha_last"])


def required_dcm_at_end_of_first(T: Sequence, K: Sequence, w):
    """DCM xi = c + c'/w needed at the end of the first interval for the ideal ZMP of the others.

    Backward recursion xi(0) = e^{-wT}(xi(T) - Xi(T)) + Xi(0) from the terminal
    xi = K[m] (the last interval's extra term taken as zero). Used for the time shift.
    """
    m = len(T)
    w2 = w * w
    xi = K[m]
    for j in reversed(range(1, m)):
        A = com_from_zmp(cubic_transition(K[j], K[j + 1], T[j]), w2)
        x0, _ = dcm_parts(A, w, 0 * w)
        xT, _ = dcm_parts(A, w, T[j])
        xi = ca.exp(-w * T[j]) * (xi - xT) + x0
    return xi
