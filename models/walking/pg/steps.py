"""The step plan of the ``pg`` kernel: the footprint queue, the start from standing and the step boundary.

The window of paper 001 III-A plans three steps, the robot stopping at the
third; it is extended one step at a time as the robot walks:

* footprint requests: a rising edge of ``step_request`` pushes ``next_footprint``
  (relative to its own support foot) into a queue of NQ footprints at any tick;
  ``step_request`` held high at a step boundary pushes it too (:func:`push`);
* start (:func:`start`): standing and a footprint in the queue -> a 7-slot window
  from rest, the first swing foot being the one on the side of the footprint's y;
* step boundary (:func:`boundary`): slot 3 begins -> the window slides by one
  step (slot 3 becomes slot 1) and the next footprint is taken from the queue,
  placed relative to the foot that supports now; with the queue empty it is a
  step on the spot (V-A: "if no step is provided the robot is simply stepping on
  the spot");
* ``stop_request`` held high at a step boundary stops extending the window: the
  robot walks the two planned steps and stops (:func:`conditions`).
"""

from __future__ import annotations

import casadi as ca

from ..pose import compose
from .context import Context
from .declaration import NQ, STATE, U
from .swing import nominal_swing
from .window import current_state, solve_window


def _spot(is_left, width):
    """Step on the spot: the foot of side ``is_left`` beside the other one."""
    return [0 * width, ca.if_else(is_left, width, -width), 0 * width]


def _pop(S, default):
    """(footprint, new queue, new count): the queue's head, or ``default`` when empty."""
    n = S["nq"][0]
    has = n >= 0.5
    head = [ca.if_else(has, S["queue"][k], default[k]) for k in range(3)]
    q = [ca.if_else(has, S["queue"][i + 3] if i + 3 < 3 * NQ else 0, S["queue"][i]) for i in range(3 * NQ)]
    return head, q, ca.if_else(has, n - 1, n)


def push(t, x, u, p):
    """Queue the footprint of a step request; remember the request for edge detection."""
    ctx = Context(t, x, p)
    S, Uv = ctx.S, U.view(u)
    sr = Uv["step_request"][0] > 0.5
    edge = ca.logic_and(sr, S["prev_step_request"][0] < 0.5)
    held = ca.logic_and(ca.logic_and(sr, ctx.at_boundary()), Uv["stop_request"][0] < 0.5)
    n = S["nq"][0]
    do = ca.logic_and(ca.logic_or(edge, held), n < NQ - 0.5)
    fp = [Uv["next_footprint"][k] for k in range(3)]
    q = [ca.if_else(ca.logic_and(do, ca.fabs(n - i // 3) < 0.5), fp[i % 3], S["queue"][i]) for i in range(3 * NQ)]
    return STATE.pack(S, queue=q, nq=ca.if_else(do, n + 1, n), prev_step_request=ca.if_else(sr, 1, 0))


def conditions(t, x, u, p):
    """(start, step boundary, stop at this boundary) flags."""
    ctx = Context(t, x, p)
    S, Uv = ctx.S, U.view(u)
    stop = Uv["stop_request"][0] > 0.5
    start = ca.logic_and(ca.logic_and(ca.logic_not(ctx.walking()), S["nq"][0] > 0.5), ca.logic_not(stop))
    at_b = ctx.at_boundary()
    boundary = ca.logic_and(at_b, ca.logic_not(stop))
    stop_now = ca.logic_and(at_b, stop)
    return start, boundary, stop_now


def start(t, x, p):
    """Start from standing: a 7-slot window from rest on the current feet and the queue's next three steps."""
    ctx = Context(t, x, p)
    S = ctx.S
    side_old = S["side"][0] > 0.5
    F = [ctx.F(i) for i in range(5)]
    left_now = [ca.if_else(side_old, F[4][k], F[3][k]) for k in range(3)]
    right_now = [ca.if_else(side_old, F[3][k], F[4][k]) for k in range(3)]
    ra, q, n = _pop(S, [0, 0, 0])
    S2 = dict(S, queue=ca.vertcat(*q), nq=n)
    swing_left = ra[1] >= 0                    # the first swing foot lands on the side of its y
    rb, q, n = _pop(S2, _spot(ca.logic_not(swing_left), ctx.width))
    S2 = dict(S2, queue=ca.vertcat(*q), nq=n)
    rc, q, n = _pop(S2, _spot(swing_left, ctx.width))
    f0 = [ca.if_else(swing_left, left_now[k], right_now[k]) for k in range(3)]
    f1 = [ca.if_else(swing_left, right_now[k], left_now[k]) for k in range(3)]
    f2 = compose(f1, ra)
    f3 = compose(f2, rb)
    f4 = compose(f3, rc)
    Fn = [f0, f1, f2, f3, f4]
    s0, _ = current_state(ctx)
    T = [ctx.tinit, ctx.tss, ctx.tds, ctx.tss, ctx.tds, ctx.tss, ctx.tfin]
    fields = solve_window(ctx, t, T, Fn, s0, first_slot=0, correct=False)
    tb = fields["tb"]
    fields.update(
        r=ra + rb + rc, side=ca.if_else(swing_left, 1, 0),
        sw_t=[tb[1], ctx.tss], sw=nominal_swing(f0, f2, ctx.step_h),
        queue=ca.vertcat(*q), nq=n, stopping=0, time_shift=0,
    )
    return STATE.pack(S, **fields)


def boundary(t, x, p):
    """Step boundary (slot 3 begins): the window slides by one step and takes the next footprint."""
    ctx = Context(t, x, p)
    S = ctx.S
    side_old = S["side"][0] > 0.5
    # the new footprint is the old odd foot's, placed relative to F4 (the old even foot)
    rn, q, n = _pop(S, _spot(ca.logic_not(side_old), ctx.width))
    F = [ctx.F(i) for i in range(5)]
    Fn = F[1:] + [compose(F[4], rn)]
    s0, _ = current_state(ctx)
    T = [ctx.tss, ctx.tds, ctx.tss, ctx.tds, ctx.tss, ctx.tfin]
    fields = solve_window(ctx, t, T, Fn, s0, first_slot=1)
    fields.update(
        r=ctx.r(3) + ctx.r(4) + rn, side=1 - S["side"][0],
        sw_t=[t, ctx.tss], sw=nominal_swing(Fn[0], Fn[2], ctx.step_h),
        queue=ca.vertcat(*q), nq=n, time_shift=0,
    )
    return STATE.pack(S, **fields)
