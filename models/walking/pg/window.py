"""The Morisawa window of the ``pg`` kernel: the CoM/ZMP closed form on seven slots (paper 001 III-A).

A window is the three steps of III-A, the robot stopping at the third: seven
slots, ``0`` the initial double support (only after a start from standing, else
empty), ``1`` single support of the current step, ``2`` double support, ``3``
single support, ``4`` double support, ``5`` single support, ``6`` the final
double support ending at rest between the last two feet. Slot 2i is double
support on (F_i, F_i+1), slot 2i+1 single support on F_i+1.

* :func:`solve_window` solves a window (7 intervals from rest, 6 from the
  current state) with :func:`lipm.build_window_solver` and returns the state
  fields it defines: boundaries t_j, the A_i, V, W of eq. 2 per slot and axis,
  the ideal-ZMP knots, and the first interval's ZMP deviation (III-B) that the
  preview correction (:mod:`.correction`) takes;
* :func:`com_state` evaluates eq. 1-2 at t: the polynomial ZMP, the CoM
  (c, c', c'') and the ideal ZMP (knots joined by cubics).

The window solvers are built once per kernel (:func:`build_solvers`, C names
``<prefix>_window6`` and ``<prefix>_window7``) and looked up by window length.
"""

from __future__ import annotations

import casadi as ca

from .. import lipm
from .context import Context, select
from .declaration import NSLOT

SOLVERS: dict[int, ca.Function] = {}


def build_solvers(prefix: str) -> tuple[ca.Function, ca.Function]:
    """Build the 6- and 7-interval window solvers of the kernel ``prefix`` (and use them from now on)."""
    SOLVERS[6] = lipm.build_window_solver(6, f"{prefix}_window6")
    SOLVERS[7] = lipm.build_window_solver(7, f"{prefix}_window7")
    return SOLVERS[6], SOLVERS[7]


def com_state(ctx: Context):
    """Polynomial CoM (c, c', c'') and ZMP (p, p') along x, y at ctx.t, and the ideal ZMP."""
    oh = ctx.onehot()
    slot_oh, standing = oh[:NSLOT], oh[NSLOT]
    t0 = select(slot_oh, [ctx.tb(k) for k in range(NSLOT)])
    T = select(slot_oh, [ctx.tb(k + 1) - ctx.tb(k) for k in range(NSLOT)])
    # clamped: a tick a hair before a boundary, or standing, must not blow up cosh/sinh
    tau = ca.fmin(ca.fmax(ctx.t - t0, 0), ca.fmax(T, ctx.tick))
    w, w2 = ctx.w, ctx.w * ctx.w
    e = ca.exp(w * tau)
    ch, sh = (e + 1 / e) / 2, (e - 1 / e) / 2
    s = ca.fmin(ca.fmax(tau / ca.fmax(T, ctx.tick), 0), 1)
    sigma = 3 * s * s - 2 * s * s * s
    out = {"c": [], "dc": [], "ddc": [], "p": [], "dp": [], "pi": []}
    for axis in range(2):
        A = [select(slot_oh, [ctx.coeffs("A", axis, k, lipm.NCOEF)[i] for k in range(NSLOT)])
             for i in range(lipm.NCOEF)]
        V = select(slot_oh, [ctx.S["V"][axis * NSLOT + k] for k in range(NSLOT)])
        W = select(slot_oh, [ctx.S["W"][axis * NSLOT + k] for k in range(NSLOT)])
        a = lipm.zmp_from_com(A, w2)
        dA = lipm.poly_der(A)
        c = V * ch + W * sh + lipm.poly_eval(A, tau)
        dc = w * (V * sh + W * ch) + lipm.poly_eval(dA, tau)
        ddc = w2 * (V * ch + W * sh) + lipm.poly_eval(lipm.poly_der(dA), tau)
        p = lipm.poly_eval(a, tau)
        dp = lipm.poly_eval(lipm.poly_der(a), tau)
        k0 = select(slot_oh, [ctx.K(axis, k) for k in range(NSLOT)])
        k1 = select(slot_oh, [ctx.K(axis, k + 1) for k in range(NSLOT)])
        pi = k0 + (k1 - k0) * sigma
        kend = ctx.K(axis, NSLOT)
        out["c"].append(ca.if_else(standing, kend, c))
        out["dc"].append(ca.if_else(standing, 0, dc))
        out["ddc"].append(ca.if_else(standing, 0, ddc))
        out["p"].append(ca.if_else(standing, kend, p))
        out["dp"].append(ca.if_else(standing, 0, dp))
        out["pi"].append(ca.if_else(standing, kend, pi))
    out["onehot"] = oh
    return out


def solve_window(ctx: Context, t0, T, F, s0, first_slot, correct=True):
    """Solve a window starting at t0 and return the state fields it defines.

    ``T`` durations of the window's intervals (7 from slot 0, or 6 from slot 1),
    ``F`` its five footprints, ``s0`` the current (c, c', p, p') along x then y.
    ``correct``: whether the preview correction should cancel the first interval's
    deviation (not after a start: from rest that deviation is the push-off the
    ideal ZMP leaves out, not a fluctuation).
    """
    m = len(T)
    knots = []
    mid = [(F[3][k] + F[4][k]) / 2 for k in range(2)]
    for axis in range(2):
        K = [F[1][axis], F[1][axis], F[2][axis], F[2][axis], F[3][axis], F[3][axis], mid[axis]]
        if first_slot == 0:
            K = [s0[4 * axis + 2]] + K       # from rest: the ZMP starts where it stands
        knots.append(K)
    solver = SOLVERS[m]
    A, V, W, dev, _ = solver(ca.vertcat(*T), ca.vertcat(*knots[0]), ca.vertcat(*knots[1]),
                             ca.vertcat(*s0), ctx.w)
    pad = NSLOT - m
    tb = [t0] * (pad + 1)
    for Tj in T:
        tb.append(tb[-1] + Tj)
    A_f, V_f, W_f, K_f = [], [], [], []
    for axis in range(2):
        A_f += [0] * (lipm.NCOEF * pad) + [A[i, axis] for i in range(lipm.NCOEF * m)]
        V_f += [0] * pad + [V[j, axis] for j in range(m)]
        W_f += [0] * pad + [W[j, axis] for j in range(m)]
        K_f += [knots[axis][0]] * pad + knots[axis]
    dev_f = [dev[i, axis] for axis in range(2) for i in range(lipm.NCOEF)]
    return {
        "tb": tb, "A": A_f, "V": V_f, "W": W_f, "K": K_f,
        "dev_t": [tb[pad], T[0]], "dev": dev_f if correct else [0] * (2 * lipm.NCOEF),
        "F": [v for f in F for v in f],
    }


def current_state(ctx: Context):
    st = com_state(ctx)
    return [v for axis in range(2) for v in (st["c"][axis], st["dc"][axis], st["p"][axis], st["dp"][axis])], st
