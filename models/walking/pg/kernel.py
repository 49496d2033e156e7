"""The ``pg`` kernel: the casadi Functions ``init``, ``step`` and ``output`` (paper 001 III, paper 000 III-B.8).

``step(t, h, x, u, p)`` chains, per 5 ms tick (it assumes h == ``tick``: the
preview gains are for that tick):

1. the footprint queue (:func:`.steps.push`);
2. start from standing (:func:`.steps.start`, III-A) if the conditions hold;
3. step boundary (:func:`.steps.boundary`) if slot 3 begins;
4. on-line modification with time shift (:func:`.modification.modify`, III-B)
   on an accepted request;
5. the orthogonal ZMP correction by preview control (:func:`.correction.tail`, III-C).

Steps 2-4 are short-circuit branches (``Function.conditional``), run only on their
tick. ``output`` evaluates the window's CoM/ZMP (eq. 1-2, :func:`.window.com_state`)
plus the correction, and the feet (:func:`.swing.feet`); ``init`` is the standing
state between the initial feet.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca

from ..pose import quaternion_yaw
from ..preview import NMOMENTS
from . import correction, modification, steps
from .context import Context
from .declaration import NQ, NSLOT, PARAM, STATE, U
from .swing import feet, pose7
from .window import build_solvers, com_state


def _output(t, x, u, p):
    """The output vector y (ports :data:`OUTPUTS` in order) at (t, x): CoM and ZMP with the correction, feet."""
    ctx = Context(t, x, p)
    S = ctx.S
    st = com_state(ctx)
    left, right, phase = feet(ctx, st["onehot"])
    zl = ctx.P["left_foot_initial"][2]
    zr = ctx.P["right_foot_initial"][2]
    ground = (zl + zr) / 2
    corr = S["corr"]
    com, vel, acc, zmp = [], [], [], []
    for axis in range(2):
        cc = [corr[7 * axis + k] for k in range(3)]
        com.append(st["c"][axis] + cc[0])
        vel.append(st["dc"][axis] + cc[1])
        acc.append(st["ddc"][axis] + cc[2])
        zmp.append(st["p"][axis] + cc[0] - ctx.zc / ctx.g * cc[2])
    com.append(ground + ctx.zc)
    vel.append(0)
    acc.append(0)
    walking = ctx.walking()
    step_begin = ca.logic_and(ctx.at_boundary(), ctx.t < ctx.tb(3) + ctx.tick / 2)
    y = (com + vel + acc + zmp + st["pi"]
         + pose7(left[:3], zl + left[3]) + pose7(right[:3], zr + right[3])
         + [phase, ca.if_else(step_begin, 1, 0), S["time_shift"][0], S["mod_status"][0],
            ca.if_else(walking, 1, 0), S["nq"][0]])
    return ca.vertcat(*y)


def _init(p):
    """The initial state: standing between the initial feet, the initial footprints queued."""
    P = PARAM.view(p)
    lf, rf = P["left_foot_initial"], P["right_foot_initial"]
    fl = [lf[0], lf[1], quaternion_yaw([lf[3 + k] for k in range(4)])]
    fr = [rf[0], rf[1], quaternion_yaw([rf[3 + k] for k in range(4)])]
    mid = [(fl[k] + fr[k]) / 2 for k in range(2)]
    zero = 0 * lf[0]
    n = ca.fmin(ca.fmax(ca.floor(P["initial_footprint_count"][0] + 0.5), 0), NQ)
    q = [ca.if_else(i // 3 < n, P["initial_footprints"][i], 0) for i in range(3 * NQ)]
    view = {name: ca.SX.zeros(size) if isinstance(lf, ca.SX) else ca.MX.zeros(size)
            for name, size, _ in STATE.fields}
    return STATE.pack(
        view,
        tb=[zero - 1] * (NSLOT + 1),
        K=[mid[0]] * (NSLOT + 1) + [mid[1]] * (NSLOT + 1),
        F=[0, 0, 0] * 3 + fr + fl,             # F3 right, F4 left: side = 1 (even is left)
        side=[1 + zero], queue=q, nq=[n],
    )


def _sx_function(name, fn, shapes, outs=None):
    args = [ca.SX.sym(a, n) for a, n in shapes]
    res = fn(*args)
    if not isinstance(res, (tuple, list)):
        res = [res]
    return ca.Function(name, args, list(res), [a for a, _ in shapes], outs or [f"o{i}" for i in range(len(res))])


@dataclass(frozen=True)
class PatternGeneratorFunctions:
    """The kernel Functions and the inner ones (exposed for tests and benchmarks)."""

    init: ca.Function
    step: ca.Function
    output: ca.Function
    start: ca.Function
    boundary: ca.Function
    modify: ca.Function
    solve6: ca.Function
    solve7: ca.Function


@functools.cache  # one casadi build per prefix and process
def build_functions(prefix: str = "pg") -> PatternGeneratorFunctions:
    """Build the casadi Functions of the pattern generator (C names ``<prefix>_init`` ...)."""
    solve6, solve7 = build_solvers(prefix)
    nx, nu, np_ = STATE.size, U.size, PARAM.size
    txp = [("t", 1), ("x", nx), ("p", np_)]
    txup = [("t", 1), ("x", nx), ("u", nu), ("p", np_)]
    start = _sx_function(f"{prefix}_start", steps.start, txp)
    boundary = _sx_function(f"{prefix}_boundary", steps.boundary, txp)
    modify = _sx_function(f"{prefix}_modify", modification.modify, txup)
    push = _sx_function(f"{prefix}_push", steps.push, txup)
    cond = _sx_function(f"{prefix}_conditions", steps.conditions, txup)
    mcond = _sx_function(f"{prefix}_mod_conditions", modification.conditions, txup)
    pidx = _sx_function(f"{prefix}_preview_indices", correction.preview_indices, txp)
    tail = _sx_function(f"{prefix}_tail", correction.tail, txup + [("v", 4 * NMOMENTS), ("status", 1), ("stop_now", 1)])
    output = _sx_function(f"{prefix}_output", _output, txup)
    init = _sx_function(f"{prefix}_init", _init, [("p", np_)])

    # Function.conditional evaluates only the branch taken, on the values it is given
    # (an MX if_else would rebuild each branch's whole input chain inside the branch).
    xs, ps, ts, us = ca.SX.sym("x", nx), ca.SX.sym("p", np_), ca.SX.sym("t"), ca.SX.sym("u", nu)
    keep3 = ca.Function(f"{prefix}_keep", [ts, xs, ps], [xs])
    keep4 = ca.Function(f"{prefix}_keep_u", [ts, xs, us, ps], [xs])
    if_start = ca.Function.conditional(f"{prefix}_if_start", [keep3], start)
    if_boundary = ca.Function.conditional(f"{prefix}_if_boundary", [keep3], boundary)
    if_modify = ca.Function.conditional(f"{prefix}_if_modify", [keep4], modify)

    t = ca.MX.sym("t")
    h = ca.MX.sym("h")
    x = ca.MX.sym("x", nx)
    u = ca.MX.sym("u", nu)
    p = ca.MX.sym("p", np_)
    x1 = push(t, x, u, p)
    c_start, _, _ = cond(t, x1, u, p)
    x2 = if_start(c_start, t, x1, p)
    _, c_bnd, stop_now = cond(t, x2, u, p)
    x3 = if_boundary(c_bnd, t, x2, p)
    accept, status = mcond(t, x3, u, p)
    x4 = if_modify(accept, t, x3, u, p)
    table = p[PARAM.slices["preview_moments"]]
    values = table[pidx(t, x4, p)]
    x5 = tail(t, x4, u, p, values, status, stop_now)
    step = ca.Function(f"{prefix}_step", [t, h, x, u, p], [x5], ["t", "h", "x", "u", "p"], ["x_next"])
    return PatternGeneratorFunctions(init, step, output, start, boundary, modify, solve6, solve7)
