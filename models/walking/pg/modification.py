"""On-line modification of the ``pg`` kernel: a new landing for the swinging foot, and the time shift (paper 001 III-B).

A rising edge of ``modify_request`` in slot 1 (the first single support of the
window) with at least half the single-support time left is accepted
(:func:`conditions`); later or misplaced requests are refused and only change
``modification_status``: 0 no request yet, 1 the last one was accepted, -1
refused (less than half the single support left), -2 refused (not in the first
single support of a window: double support, standing, or stopping).

An accepted request (:func:`modify`) moves the landing F2 of the swinging foot
(``modified_footprint``, relative to the support foot F1; F3, F4 keep their
relative steps), shifts the end of the single support by the time shift that
cancels the mismatch of the divergent CoM component xi = c + c'/w on the axis
with the largest mismatch (rounded to the tick, clamped to
[``time_shift_min``, ``time_shift_max``]), and re-solves the window from the
current CoM/ZMP state: its first interval's 4th-order ZMP is the deviation of
III-B that the preview correction (:mod:`.correction`, III-C) cancels. The swing
goes on from the foot's current position, velocity and acceleration to the new
landing.
"""

from __future__ import annotations

import casadi as ca

from .. import lipm
from ..pose import compose
from .context import Context
from .declaration import STATE, U
from .swing import LIFT, hermite5, swing_eval
from .window import current_state, solve_window


def conditions(t, x, u, p):
    """(accept, status): whether a modification request is taken on this tick, and ``modification_status``."""
    ctx = Context(t, x, p)
    S, Uv = ctx.S, U.view(u)
    mr = Uv["modify_request"][0] > 0.5
    edge = ca.logic_and(mr, S["prev_modify_request"][0] < 0.5)
    oh = ctx.onehot()
    in_first_ss = ca.logic_and(oh[1] > 0.5, ctx.walking())
    early = ctx.tb(2) - t >= ctx.tss / 2 - 1e-9
    accept = ca.logic_and(ca.logic_and(edge, in_first_ss), early)
    code = ca.if_else(in_first_ss, ca.if_else(early, 1, -1), -2)
    status = ca.if_else(edge, code, S["mod_status"][0])
    return accept, status


def modify(t, x, u, p):
    """Move the swinging foot's landing, shift the end of the single support and reconnect the window."""
    ctx = Context(t, x, p)
    S = ctx.S
    Uv = U.view(u)
    mfp = [Uv["modified_footprint"][k] for k in range(3)]
    F = [ctx.F(i) for i in range(5)]
    f2 = compose(F[1], mfp)
    f3 = compose(f2, ctx.r(3))
    f4 = compose(f3, ctx.r(4))
    Fn = [F[0], F[1], f2, f3, f4]
    s0, st = current_state(ctx)
    t_rem = ctx.tb(2) - t
    w = ctx.w
    # time shift (III-B): wait until the divergent component xi = c + c'/w, which moves as
    # e^{w t} away from the support foot, reaches what the new footprints need at the end of
    # the single support; xi_need does not depend on the single support's length.
    T_rest = [ctx.tds, ctx.tss, ctx.tds, ctx.tss, ctx.tfin]
    mid = [(f3[k] + f4[k]) / 2 for k in range(2)]
    shifts, mismatches = [], []
    for axis in range(2):
        K = [F[1][axis], F[1][axis], f2[axis], f2[axis], f3[axis], f3[axis], mid[axis]]
        xi_need = lipm.required_dcm_at_end_of_first([t_rem] + T_rest, K, w)
        d_now = st["c"][axis] + st["dc"][axis] / w - K[0]
        d_need = xi_need - K[0]
        ok = ca.logic_and(d_now * d_need > 0, ca.fabs(d_now) > 1e-6)
        t_first = ca.log(ca.fmax(d_need / ca.if_else(ok, d_now, 1), 1e-12)) / w
        shifts.append(ca.if_else(ok, t_first - t_rem, 0))
        mismatches.append(ca.fabs(d_need * ca.exp(-w * t_rem) - d_now))
    shift = ca.if_else(mismatches[0] >= mismatches[1], shifts[0], shifts[1])
    shift = ctx.tick * ca.floor(shift / ctx.tick + 0.5)
    shift = ca.fmin(ca.fmax(shift, ctx.P["time_shift_min"][0]), ctx.P["time_shift_max"][0])
    shift = ca.fmax(shift, ctx.tick - t_rem)
    T1 = t_rem + shift
    T = [T1] + T_rest
    fields = solve_window(ctx, t, T, Fn, s0, first_slot=1)
    # the swing goes on from its current state to the new landing
    sw_t0, sw_T = S["sw_t"][0], ca.fmax(S["sw_t"][1], ctx.tick)
    s_now = ca.fmin(ca.fmax((t - sw_t0) / sw_T, 0), 1)
    cur = swing_eval([S["sw"][i] for i in range(25)], s_now, sw_T)
    sw = []
    for k in range(3):
        q0, v0, a0 = cur[k]
        sw += hermite5(q0, v0 * T1, a0 * T1 * T1, f2[k])
    qz, vz, az = cur[3]
    zq = hermite5(qz, vz * T1, az * T1 * T1, 0) + [0]
    lift = ca.if_else(s_now < 0.5, ca.fmax(0, ctx.step_h - lipm.poly_eval(zq, 0.5)), 0)
    sw += [zq[i] + lift * LIFT[i] for i in range(7)]
    fields.update(
        r=mfp + ctx.r(3) + ctx.r(4), sw_t=[t, T1], sw=sw, time_shift=shift, mod_status=1,
    )
    return STATE.pack(S, **fields)
