"""The walking pattern generator entity ``pg`` (paper 001 III, paper 000 III-B.8).

What it computes, per 5 ms tick:

* CoM and ZMP along x and y in closed form (Morisawa, :mod:`lipm`) on a window
  of seven slots: ``0`` the initial double support (only after a start from
  standing, else empty), ``1`` single support of the current step, ``2`` double
  support, ``3`` single support, ``4`` double support, ``5`` single support,
  ``6`` the final double support ending at rest between the last two feet. That
  is three steps with the robot stopping at the third (III-A).
* the feet: five footprints F0..F4 of the window; slot 2i is double support on
  (F_i, F_i+1), slot 2i+1 single support on F_i+1 with the other foot swinging
  from F_i to F_i+2. Even footprints are one foot, odd ones the other.
* the orthogonal ZMP correction of III-C (:mod:`preview`): the deviation of the
  first interval's polynomial ZMP from the ideal one goes through Kajita's preview
  controller; its CoM/ZMP output is added to the polynomial ones.

When the window changes (each a short-circuit casadi branch, run only on its tick):

* start: standing and a footprint in the queue -> a 7-slot window from rest;
* step boundary: slot 3 begins -> the window slides by one step: slot 3 becomes
  slot 1, and the next footprint is taken from the queue (or a step on the spot
  when it is empty: V-A). The pg then reports ``step_begin`` = 1 on that tick:
  the footprint it takes is the one that follows the two already planned, and it
  must be given relative to its own support foot, the foot that supports now;
* on-line modification (III-B): a rising edge of ``modify_request`` in slot 1 with
  at least half the single-support time left moves the landing of the swinging
  foot (relative to the support foot), shifts the end of the single support by
  the time shift that cancels the mismatch of the divergent CoM component on the
  axis with the largest mismatch, and reconnects from the current CoM/ZMP state
  with the first interval's ZMP of 4th order. Later or misplaced requests are
  refused (``modification_status``).

Footprint requests: a rising edge of ``step_request`` pushes ``next_footprint``
into a queue of NQ footprints at any tick; ``step_request`` held high at a step
boundary pushes it too (so a pulse on ``step_begin``, or a held command, both
work). ``stop_request`` held high at a step boundary stops extending the window:
the robot walks the two planned steps and stops.

``support_phase``: 0 double support (and standing), 1 single support on the left
foot, 2 single support on the right foot. ``modification_status``: 0 no request
yet, 1 the last one was accepted, -1 refused (less than half the single support
left), -2 refused (not in the first single support of a window: double support,
standing, or stopping).

The step function assumes h == ``tick`` (the preview gains are for that tick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import lipm
from .layout import Layout
from .pose import compose, yaw_quaternion, quaternion_yaw
from .preview import NMOMENTS, moment_weights, preview_gains
from .spec import EntityDescription, Kernel, parameter, port

NSLOT = 7
NQ = 16              # footprint queue capacity (structural)
NPREVIEW = 320       # preview horizon in ticks (structural): 1.6 s at 5 ms
NTABLE = NMOMENTS * (NPREVIEW + 1)
EPS_T = 1e-7         # [s] tolerance on slot boundaries

# Talos, example-robot-data 6.0.0, talos_reduced.urdf + srdf half_sitting (pinocchio 4.1 centerOfMass):
# CoM 0.8767 m above the soles; soles at y = +-0.085 m; right gripper pose in each sole frame.
TALOS_COM_HEIGHT = 0.8767
TALOS_FEET_Y = 0.085

STATE = Layout([
    ("tb", NSLOT + 1, "slot boundaries [s]: slot j spans [tb[j], tb[j+1]); tb[7] is the end of the plan"),
    ("A", 2 * NSLOT * lipm.NCOEF, "CoM polynomial coefficients A_i per axis (x, y) and slot [m/s^i]"),
    ("V", 2 * NSLOT, "cosh coefficient V per axis and slot [m] (eq. 2)"),
    ("W", 2 * NSLOT, "sinh coefficient W per axis and slot [m] (eq. 2)"),
    ("K", 2 * (NSLOT + 1), "ideal ZMP knots per axis: value at the start of each slot and at the end [m]"),
    ("dev_t", 2, "start time and duration of the first interval of the window [s]"),
    ("dev", 2 * lipm.NCOEF, "polynomial ZMP minus ideal ZMP on the first interval, per axis [m/s^i]"),
    ("F", 15, "footprints F0..F4 (x, y, theta) of the window in the world frame [m, m, rad]"),
    ("r", 9, "F2, F3, F4 relative to F1, F2, F3 [m, m, rad]"),
    ("side", 1, "1 if the even footprints (F0, F2, F4) are the left foot"),
    ("sw_t", 2, "start time and duration of the swing of slot 1 [s]"),
    ("sw", 25, "swing of slot 1: x, y, theta (degree 5) and z (degree 6) polynomials in s in [0, 1]"),
    ("queue", 3 * NQ, "footprint queue, each relative to its support foot [m, m, rad]"),
    ("nq", 1, "number of footprints in the queue"),
    ("stopping", 1, "1 once a stop was requested: the window is no longer extended"),
    ("prev_step_request", 1, "step_request at the previous tick (edge detection)"),
    ("prev_modify_request", 1, "modify_request at the previous tick (edge detection)"),
    ("mod_status", 1, "status of the last modification request"),
    ("time_shift", 1, "time shift applied to the current single support [s]"),
    ("corr", 14, "preview correction per axis: c, c', c'' [m, m/s, m/s^2], their change over the last "
             "tick, and the jerk [m/s^3]"),
])

INPUTS = (
    port("next_footprint", 3, "", "next footprint (x [m], y [m], theta [rad]) relative to its support foot"),
    port("step_request", 1, "1", "1: take next_footprint (rising edge at any tick, or held at a step boundary)"),
    port("modify_request", 1, "1", "rising edge: move the landing of the swinging foot to modified_footprint"),
    port("modified_footprint", 3, "", "new landing (x [m], y [m], theta [rad]) relative to the support foot"),
    port("stop_request", 1, "1", "1 at a step boundary: finish the planned steps and stop"),
)

OUTPUTS = (
    port("com", 3, "m", "CoM reference in the world frame"),
    port("com_vel", 3, "m/s", "CoM velocity reference"),
    port("com_acc", 3, "m/s2", "CoM acceleration reference"),
    port("zmp_ref", 2, "m", "ZMP reference on the ground (polynomial ZMP + orthogonal correction)"),
    port("zmp_ideal", 2, "m", "ideal ZMP: foot centres joined by cubics, without the window's deviation"),
    port("left_foot_ref", 7, "", "left sole pose: position [m] then unit quaternion (w, x, y, z)", (0, 0, 0, 1, 0, 0, 0)),
    port("right_foot_ref", 7, "", "right sole pose: position [m] then unit quaternion (w, x, y, z)", (0, 0, 0, 1, 0, 0, 0)),
    port("support_phase", 1, "1", "0 double support or standing, 1 left foot support, 2 right foot support"),
    port("step_begin", 1, "1", "1 on the tick a step boundary takes the next footprint"),
    port("time_shift", 1, "s", "time shift applied to the current single support by the last modification"),
    port("modification_status", 1, "1", "0 none, 1 accepted, -1 refused too late, -2 refused not in single support"),
    port("walking", 1, "1", "1 while a plan runs, 0 standing"),
    port("queue_size", 1, "1", "footprints waiting in the queue"),
)


def _default_parameters():
    g = preview_gains(TALOS_COM_HEIGHT, 9.81, 0.005, NPREVIEW)
    return (
        parameter("single_support_time", 1, "s", "single support duration", 0.78, 0.05, 10.0),
        parameter("double_support_time", 1, "s", "double support duration between steps", 0.1, 0.005, 5.0),
        parameter("initial_double_support_time", 1, "s", "double support before the first step from rest", 0.8, 0.05, 10.0),
        parameter("final_double_support_time", 1, "s", "double support ending at rest after the last step", 1.2, 0.05, 20.0),
        parameter("com_height", 1, "m", "constant CoM height z_c above the ground (LIPM)", TALOS_COM_HEIGHT, 0.1, 5.0),
        parameter("gravity", 1, "m/s2", "gravity g", 9.81, 0.1, 100.0),
        parameter("step_height", 1, "m", "swing foot apex height", 0.05, 0.0, 0.5),
        parameter("step_width", 1, "m", "lateral distance of a step on the spot", 2 * TALOS_FEET_Y, 0.0, 1.0),
        parameter("left_foot_initial", 7, "", "initial left sole pose (position [m], quaternion w, x, y, z)",
                  (0.0, TALOS_FEET_Y, 0.0, 1.0, 0.0, 0.0, 0.0), -100.0, 100.0),
        parameter("right_foot_initial", 7, "", "initial right sole pose (position [m], quaternion w, x, y, z)",
                  (0.0, -TALOS_FEET_Y, 0.0, 1.0, 0.0, 0.0, 0.0), -100.0, 100.0),
        parameter("sole_size", 2, "m", "sole length and width (the support polygon; not used by the trajectories)",
                  (0.2, 0.11), 0.0, 1.0),
        parameter("tick", 1, "s", "control period; the step size h must equal it", 0.005, 1e-4, 0.1),
        parameter("preview_correction", 1, "1", "1: add the orthogonal ZMP correction by preview control (III-C)",
                  1.0, 0.0, 1.0),
        parameter("preview_gain_integral", 1, "", "Kajita preview control G_i (from preview_gains)", g.gain_integral),
        parameter("preview_gain_state", 3, "", "Kajita preview control G_x on (c, c', c'')", g.gain_state),
        parameter("preview_moments", NTABLE, "", "moments M_l(n) of the preview gains, l = 0..4, n = 0..N",
                  g.moments.ravel()),
        parameter("time_shift_min", 1, "s", "lowest time shift of a modification", -0.2, -5.0, 0.0),
        parameter("time_shift_max", 1, "s", "highest time shift of a modification", 0.4, 0.0, 5.0),
        parameter("initial_footprints", 3 * NQ, "", "footprints queued at start (relative, x y theta each)",
                  0.0, -10.0, 10.0),
        parameter("initial_footprint_count", 1, "1", "how many of initial_footprints are queued", 0.0, 0.0, NQ),
    )


PARAMETERS = _default_parameters()
PARAM = Layout([(p.name, p.size, p.description) for p in PARAMETERS])
U = Layout([(p.name, p.size, p.description) for p in INPUTS])
Y = Layout([(p.name, p.size, p.description) for p in OUTPUTS])
TIMES = ("single_support_time", "double_support_time", "initial_double_support_time", "final_double_support_time")


# ---------------------------------------------------------------------------------------------
# symbolic helpers

def _sel(onehot, values):
    """sum_k onehot[k] * values[k] (values finite)."""
    out = onehot[0] * values[0]
    for o, v in zip(onehot[1:], values[1:]):
        out = out + o * v
    return out


class _Ctx:
    """Symbolic views of one (t, x, p) with the quantities every branch needs."""

    def __init__(self, t, x, p):
        self.t = t
        self.S = STATE.view(x)
        self.P = PARAM.view(p)
        P = self.P
        self.tss = P["single_support_time"][0]
        self.tds = P["double_support_time"][0]
        self.tinit = P["initial_double_support_time"][0]
        self.tfin = P["final_double_support_time"][0]
        self.zc = P["com_height"][0]
        self.g = P["gravity"][0]
        self.w = ca.sqrt(self.g / self.zc)
        self.tick = P["tick"][0]
        self.step_h = P["step_height"][0]
        self.width = P["step_width"][0]

    # -- window data --------------------------------------------------------------------------
    def tb(self, k):
        return self.S["tb"][k]

    def F(self, i):
        return [self.S["F"][3 * i + k] for k in range(3)]

    def r(self, i):          # relative step of F_i, i in 2..4
        return [self.S["r"][3 * (i - 2) + k] for k in range(3)]

    def coeffs(self, field, axis, slot, n):
        base = (axis * NSLOT + slot) * n
        return [self.S[field][base + i] for i in range(n)]

    def K(self, axis, k):
        return self.S["K"][axis * (NSLOT + 1) + k]

    def onehot(self):
        """[slot 0..6, standing] indicator of the slot that holds t."""
        ge = [1] + [self.t >= self.tb(k) - EPS_T for k in range(1, NSLOT + 1)] + [0]
        return [ge[k] - ge[k + 1] for k in range(NSLOT + 1)]

    def walking(self):
        return self.t < self.tb(NSLOT) - EPS_T

    def at_boundary(self):
        """The tick where slot 3 begins and the window should slide."""
        return ca.logic_and(ca.logic_and(self.walking(), self.S["stopping"][0] < 0.5),
                            self.t >= self.tb(3) - self.tick / 2)


def _com_state(ctx: _Ctx):
    """Polynomial CoM (c, c', c'') and ZMP (p, p') along x, y at ctx.t, and the ideal ZMP."""
    oh = ctx.onehot()
    slot_oh, standing = oh[:NSLOT], oh[NSLOT]
    t0 = _sel(slot_oh, [ctx.tb(k) for k in range(NSLOT)])
    T = _sel(slot_oh, [ctx.tb(k + 1) - ctx.tb(k) for k in range(NSLOT)])
    # clamped: a tick a hair before a boundary, or standing, must not blow up cosh/sinh
    tau = ca.fmin(ca.fmax(ctx.t - t0, 0), ca.fmax(T, ctx.tick))
    w, w2 = ctx.w, ctx.w * ctx.w
    e = ca.exp(w * tau)
    ch, sh = (e + 1 / e) / 2, (e - 1 / e) / 2
    s = ca.fmin(ca.fmax(tau / ca.fmax(T, ctx.tick), 0), 1)
    sigma = 3 * s * s - 2 * s * s * s
    out = {"c": [], "dc": [], "ddc": [], "p": [], "dp": [], "pi": []}
    for axis in range(2):
        A = [_sel(slot_oh, [ctx.coeffs("A", axis, k, lipm.NCOEF)[i] for k in range(NSLOT)])
             for i in range(lipm.NCOEF)]
        V = _sel(slot_oh, [ctx.S["V"][axis * NSLOT + k] for k in range(NSLOT)])
        W = _sel(slot_oh, [ctx.S["W"][axis * NSLOT + k] for k in range(NSLOT)])
        a = lipm.zmp_from_com(A, w2)
        dA = lipm.poly_der(A)
        c = V * ch + W * sh + lipm.poly_eval(A, tau)
        dc = w * (V * sh + W * ch) + lipm.poly_eval(dA, tau)
        ddc = w2 * (V * ch + W * sh) + lipm.poly_eval(lipm.poly_der(dA), tau)
        p = lipm.poly_eval(a, tau)
        dp = lipm.poly_eval(lipm.poly_der(a), tau)
        k0 = _sel(slot_oh, [ctx.K(axis, k) for k in range(NSLOT)])
        k1 = _sel(slot_oh, [ctx.K(axis, k + 1) for k in range(NSLOT)])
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


# swing trajectories, as polynomials in s in [0, 1] -------------------------------------------

_MINJERK = [0, 0, 0, 10, -15, 6]
_LIFT = [0, 0, 0, 64, -192, 192, -64]          # 64 s^3 (1-s)^3: 1 at s = 1/2, flat to 2nd order at both ends


def _hermite5(q0, v0, a0, q1):
    """Quintic in s from (q0, q0', q0'') at s=0 to (q1, 0, 0) at s=1 (derivatives in s)."""
    d0 = q1 - q0 - v0 - a0 / 2
    d1 = -v0 - a0
    d2 = -a0
    return [q0, v0, a0 / 2, 10 * d0 - 4 * d1 + d2 / 2, -15 * d0 + 7 * d1 - d2, 6 * d0 - 3 * d1 + d2 / 2]


def _nominal_swing(f0, f2, height):
    """x, y, theta minimum-jerk from f0 to f2, z lift of the given apex: 25 coefficients."""
    coeffs = []
    for k in range(3):
        d = f2[k] - f0[k]
        coeffs += [f0[k] + 0 * d] + [c * d for c in _MINJERK[1:]]
    coeffs += [c * height for c in _LIFT]
    return coeffs


def _swing_eval(sw, s, T):
    """(pos, vel, acc) of x, y, theta, z for swing coefficients ``sw`` at s (T the duration [s])."""
    out = []
    for k, n in ((0, 6), (6, 6), (12, 6), (18, 7)):
        c = [sw[k + i] for i in range(n)]
        d1 = lipm.poly_der(c)
        d2 = lipm.poly_der(d1)
        out.append((lipm.poly_eval(c, s), lipm.poly_eval(d1, s) / T, lipm.poly_eval(d2, s) / (T * T)))
    return out


def _feet(ctx: _Ctx, onehot):
    """(left, right) foot (x, y, theta, z above ground) and the support phase at ctx.t."""
    F = [ctx.F(i) for i in range(5)]
    t = ctx.t
    sw_t0, sw_T = ctx.S["sw_t"][0], ctx.S["sw_t"][1]
    s1 = ca.fmin(ca.fmax((t - sw_t0) / ca.fmax(sw_T, ctx.tick), 0), 1)
    swing1 = [q for q, _, _ in _swing_eval([ctx.S["sw"][i] for i in range(25)], s1, ca.fmax(sw_T, ctx.tick))]

    def nominal(slot, fa, fb):
        T = ca.fmax(ctx.tb(slot + 1) - ctx.tb(slot), ctx.tick)
        s = ca.fmin(ca.fmax((t - ctx.tb(slot)) / T, 0), 1)
        mj = lipm.poly_eval(_MINJERK, s)
        return [fa[k] + (fb[k] - fa[k]) * mj for k in range(3)] + [ctx.step_h * lipm.poly_eval(_LIFT, s)]

    ground = lambda f: [f[0], f[1], f[2], 0 * f[0]]
    swing3 = nominal(3, F[1], F[3])
    swing5 = nominal(5, F[2], F[4])
    even_by_slot = [ground(F[0]), swing1, ground(F[2]), ground(F[2]), ground(F[2]), swing5, ground(F[4]), ground(F[4])]
    odd_by_slot = [ground(F[1]), ground(F[1]), ground(F[1]), swing3, ground(F[3]), ground(F[3]), ground(F[3]),
                   ground(F[3])]
    even = [_sel(onehot, [v[k] for v in even_by_slot]) for k in range(4)]
    odd = [_sel(onehot, [v[k] for v in odd_by_slot]) for k in range(4)]
    side = ctx.S["side"][0] > 0.5
    left = [ca.if_else(side, e, o) for e, o in zip(even, odd)]
    right = [ca.if_else(side, o, e) for e, o in zip(even, odd)]
    odd_supports = onehot[1] + onehot[5]        # slots 1, 5: the odd foot is on the ground alone
    even_supports = onehot[3]
    left_code = ca.if_else(side, 2, 1)          # odd supports: left support (1) if odd is left
    phase = odd_supports * left_code + even_supports * (3 - left_code)
    return left, right, phase


def _pose7(f, z):
    q = yaw_quaternion(f[2])
    return [f[0], f[1], z] + q


# ---------------------------------------------------------------------------------------------
# the branches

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


def _window(ctx: _Ctx, t0, T, F, s0, first_slot, correct=True):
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
    solver = _SOLVERS[m]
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


def _s0(ctx: _Ctx):
    st = _com_state(ctx)
    return [v for axis in range(2) for v in (st["c"][axis], st["dc"][axis], st["p"][axis], st["dp"][axis])], st


def _start(t, x, p):
    ctx = _Ctx(t, x, p)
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
    s0, _ = _s0(ctx)
    T = [ctx.tinit, ctx.tss, ctx.tds, ctx.tss, ctx.tds, ctx.tss, ctx.tfin]
    fields = _window(ctx, t, T, Fn, s0, first_slot=0, correct=False)
    tb = fields["tb"]
    fields.update(
        r=ra + rb + rc, side=ca.if_else(swing_left, 1, 0),
        sw_t=[tb[1], ctx.tss], sw=_nominal_swing(f0, f2, ctx.step_h),
        queue=ca.vertcat(*q), nq=n, stopping=0, time_shift=0,
    )
    return STATE.pack(S, **fields)


def _boundary(t, x, p):
    ctx = _Ctx(t, x, p)
    S = ctx.S
    side_old = S["side"][0] > 0.5
    # the new footprint is the old odd foot's, placed relative to F4 (the old even foot)
    rn, q, n = _pop(S, _spot(ca.logic_not(side_old), ctx.width))
    F = [ctx.F(i) for i in range(5)]
    Fn = F[1:] + [compose(F[4], rn)]
    s0, _ = _s0(ctx)
    T = [ctx.tss, ctx.tds, ctx.tss, ctx.tds, ctx.tss, ctx.tfin]
    fields = _window(ctx, t, T, Fn, s0, first_slot=1)
    fields.update(
        r=ctx.r(3) + ctx.r(4) + rn, side=1 - S["side"][0],
        sw_t=[t, ctx.tss], sw=_nominal_swing(Fn[0], Fn[2], ctx.step_h),
        queue=ca.vertcat(*q), nq=n, time_shift=0,
    )
    return STATE.pack(S, **fields)


def _modify(t, x, u, p):
    ctx = _Ctx(t, x, p)
    S = ctx.S
    Uv = U.view(u)
    mfp = [Uv["modified_footprint"][k] for k in range(3)]
    F = [ctx.F(i) for i in range(5)]
    f2 = compose(F[1], mfp)
    f3 = compose(f2, ctx.r(3))
    f4 = compose(f3, ctx.r(4))
    Fn = [F[0], F[1], f2, f3, f4]
    s0, st = _s0(ctx)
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
    fields = _window(ctx, t, T, Fn, s0, first_slot=1)
    # the swing goes on from its current state to the new landing
    sw_t0, sw_T = S["sw_t"][0], ca.fmax(S["sw_t"][1], ctx.tick)
    s_now = ca.fmin(ca.fmax((t - sw_t0) / sw_T, 0), 1)
    cur = _swing_eval([S["sw"][i] for i in range(25)], s_now, sw_T)
    sw = []
    for k in range(3):
        q0, v0, a0 = cur[k]
        sw += _hermite5(q0, v0 * T1, a0 * T1 * T1, f2[k])
    qz, vz, az = cur[3]
    zq = _hermite5(qz, vz * T1, az * T1 * T1, 0) + [0]
    lift = ca.if_else(s_now < 0.5, ca.fmax(0, ctx.step_h - lipm.poly_eval(zq, 0.5)), 0)
    sw += [zq[i] + lift * _LIFT[i] for i in range(7)]
    fields.update(
        r=mfp + ctx.r(3) + ctx.r(4), sw_t=[t, T1], sw=sw, time_shift=shift, mod_status=1,
    )
    return STATE.pack(S, **fields)


def _push(t, x, u, p):
    """Queue the footprint of a step request; remember the request for edge detection."""
    ctx = _Ctx(t, x, p)
    S, Uv = ctx.S, U.view(u)
    sr = Uv["step_request"][0] > 0.5
    edge = ca.logic_and(sr, S["prev_step_request"][0] < 0.5)
    held = ca.logic_and(ca.logic_and(sr, ctx.at_boundary()), Uv["stop_request"][0] < 0.5)
    n = S["nq"][0]
    do = ca.logic_and(ca.logic_or(edge, held), n < NQ - 0.5)
    fp = [Uv["next_footprint"][k] for k in range(3)]
    q = [ca.if_else(ca.logic_and(do, ca.fabs(n - i // 3) < 0.5), fp[i % 3], S["queue"][i]) for i in range(3 * NQ)]
    return STATE.pack(S, queue=q, nq=ca.if_else(do, n + 1, n), prev_step_request=ca.if_else(sr, 1, 0))


def _conditions(t, x, u, p):
    """(start, step boundary, stop at this boundary) flags."""
    ctx = _Ctx(t, x, p)
    S, Uv = ctx.S, U.view(u)
    stop = Uv["stop_request"][0] > 0.5
    start = ca.logic_and(ca.logic_and(ca.logic_not(ctx.walking()), S["nq"][0] > 0.5), ca.logic_not(stop))
    at_b = ctx.at_boundary()
    boundary = ca.logic_and(at_b, ca.logic_not(stop))
    stop_now = ca.logic_and(at_b, stop)
    return start, boundary, stop_now


def _mod_conditions(t, x, u, p):
    ctx = _Ctx(t, x, p)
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


def _preview_indices(t, x, p):
    """Table indices of M_l(hi) and M_l(lo-1) for the first interval's deviation seen from t and t - h."""
    ctx = _Ctx(t, x, p)
    t_dev, T_dev = ctx.S["dev_t"][0], ctx.S["dev_t"][1]
    idx = []
    for tau0 in (t - t_dev, t - t_dev - ctx.tick):
        lo, hi = _preview_range(tau0, T_dev, ctx.tick)
        for l in range(NMOMENTS):
            idx += [l * (NPREVIEW + 1) + hi, l * (NPREVIEW + 1) + lo - 1]
    return ca.vertcat(*idx)


def _preview_range(tau0, T, h):
    """Preview indices j in [lo, hi] (1..N) whose times tau0 + j h fall in [0, T)."""
    lo = ca.fmin(ca.fmax(ca.ceil(-tau0 / h - 1e-6), 1), NPREVIEW + 1)
    hi = ca.fmin(ca.fmax(ca.ceil((T - tau0) / h - 1e-6) - 1, 0), NPREVIEW)
    return lo, hi


def _tail(t, x, u, p, table_values, status, stop_now):
    """Preview correction update (incremental form, :mod:`preview`), status and edge memories."""
    ctx = _Ctx(t, x, p)
    S, Uv = ctx.S, U.view(u)
    on = ctx.P["preview_correction"][0]
    h = ctx.tick
    t_dev, T_dev = S["dev_t"][0], S["dev_t"][1]
    A3 = [[1, h, h * h / 2], [0, 1, h], [0, 0, 1]]
    B3 = [h ** 3 / 6, h * h / 2, h]
    gi = ctx.P["preview_gain_integral"][0]
    gx = [ctx.P["preview_gain_state"][k] for k in range(3)]
    corr = []
    for axis in range(2):
        # the correction's reference: minus the deviation of the polynomial ZMP from the ideal one
        q = [-on * S["dev"][axis * lipm.NCOEF + i] for i in range(lipm.NCOEF)]
        sums = []
        for k, tau0 in enumerate((t - t_dev, t - t_dev - h)):
            lo, hi = _preview_range(tau0, T_dev, h)
            wts = moment_weights(q, tau0)
            base = k * 2 * NMOMENTS
            s = 0
            for l in range(NMOMENTS):
                s = s + wts[l] * (table_values[base + 2 * l] - table_values[base + 2 * l + 1])
            sums.append(ca.if_else(hi >= lo, s, 0))
        tau0 = t - t_dev
        inside = ca.logic_and(tau0 >= -1e-9, tau0 < T_dev - 1e-9)
        r_now = ca.if_else(inside, lipm.poly_eval(q, tau0), 0)
        xc = [S["corr"][7 * axis + k] for k in range(3)]
        dx = [S["corr"][7 * axis + 3 + k] for k in range(3)]
        jerk = S["corr"][7 * axis + 6]
        err = xc[0] - ctx.zc / ctx.g * xc[2] - r_now
        jerk = jerk - gi * err - sum(gx[k] * dx[k] for k in range(3)) - (sums[0] - sums[1])
        xn = [sum(A3[i][k] * xc[k] for k in range(3)) + B3[i] * jerk for i in range(3)]
        corr += xn + [xn[k] - xc[k] for k in range(3)] + [jerk]
    stopping = ca.if_else(stop_now, 1, S["stopping"][0])
    mr = Uv["modify_request"][0] > 0.5
    return STATE.pack(S, corr=corr, mod_status=status, stopping=stopping,
                      prev_modify_request=ca.if_else(mr, 1, 0))


def _output(t, x, u, p):
    ctx = _Ctx(t, x, p)
    S = ctx.S
    st = _com_state(ctx)
    left, right, phase = _feet(ctx, st["onehot"])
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
         + _pose7(left[:3], zl + left[3]) + _pose7(right[:3], zr + right[3])
         + [phase, ca.if_else(step_begin, 1, 0), S["time_shift"][0], S["mod_status"][0],
            ca.if_else(walking, 1, 0), S["nq"][0]])
    return ca.vertcat(*y)


def _init(p):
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


# ---------------------------------------------------------------------------------------------
# building the kernel

_SOLVERS = {}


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


def build_functions(prefix: str = "pg") -> PatternGeneratorFunctions:
    """Build the casadi Functions of the pattern generator (C names ``<prefix>_init`` ...)."""
    _SOLVERS[6] = lipm.build_window_solver(6, f"{prefix}_window6")
    _SOLVERS[7] = lipm.build_window_solver(7, f"{prefix}_window7")
    nx, nu, np_ = STATE.size, U.size, PARAM.size
    txp = [("t", 1), ("x", nx), ("p", np_)]
    txup = [("t", 1), ("x", nx), ("u", nu), ("p", np_)]
    start = _sx_function(f"{prefix}_start", _start, txp)
    boundary = _sx_function(f"{prefix}_boundary", _boundary, txp)
    modify = _sx_function(f"{prefix}_modify", _modify, txup)
    push = _sx_function(f"{prefix}_push", _push, txup)
    cond = _sx_function(f"{prefix}_conditions", _conditions, txup)
    mcond = _sx_function(f"{prefix}_mod_conditions", _mod_conditions, txup)
    pidx = _sx_function(f"{prefix}_preview_indices", _preview_indices, txp)
    tail = _sx_function(f"{prefix}_tail", _tail, txup + [("v", 4 * NMOMENTS), ("status", 1), ("stop_now", 1)])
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
    return PatternGeneratorFunctions(init, step, output, start, boundary, modify, _SOLVERS[6], _SOLVERS[7])


# ---------------------------------------------------------------------------------------------
# parameters and the entity description

def pg_parameter_values(**overrides) -> dict[str, np.ndarray]:
    """Every parameter's value (name -> array), with the preview gains recomputed from z_c, g and tick.

    Durations must be whole numbers of ticks (the window's boundaries then fall on
    ticks); a ValueError says which one is not.
    """
    known = {prm.name: prm for prm in PARAMETERS}
    for name in overrides:
        if name not in known:
            raise ValueError(f"pg: no parameter named '{name}'; known: {', '.join(known)}")
    values = {name: np.asarray(prm.start, float) for name, prm in known.items()}
    for name, v in overrides.items():
        v = np.atleast_1d(np.asarray(v, float)).ravel()
        if name == "initial_footprints" and v.size <= 3 * NQ:
            if v.size % 3:
                raise ValueError("pg: initial_footprints needs (x, y, theta) triples")
            values["initial_footprint_count"] = np.array([v.size // 3], float)   # a full queue too
            v = np.concatenate([v, np.zeros(3 * NQ - v.size)])
        if v.size == 1 and known[name].size > 1:
            v = np.full(known[name].size, v[0])
        if v.size != known[name].size:
            raise ValueError(f"pg: parameter '{name}' needs {known[name].size} values, got {v.size}")
        values[name] = v
    tick = float(values["tick"][0])
    for name in TIMES:
        n = float(values[name][0]) / tick
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"pg: {name} = {values[name][0]} s is not a whole number of ticks "
                             f"({tick} s); choose a multiple of the tick")
    for name, prm in known.items():
        v = values[name]
        if np.any(v < prm.min) or np.any(v > prm.max):
            raise ValueError(f"pg: parameter '{name}' = {v if v.size < 8 else '...'} is outside "
                             f"[{prm.min}, {prm.max}]")
    gains_given = {"preview_gain_integral", "preview_gain_state", "preview_moments"} & set(overrides)
    if not gains_given:
        g = preview_gains(float(values["com_height"][0]), float(values["gravity"][0]), tick, NPREVIEW)
        values["preview_gain_integral"] = np.array([g.gain_integral])
        values["preview_gain_state"] = g.gain_state
        values["preview_moments"] = g.moments.ravel()
    return values


def pg_parameter_vector(**overrides) -> np.ndarray:
    values = pg_parameter_values(**overrides)
    return np.concatenate([values[prm.name] for prm in PARAMETERS])


_CACHE: dict[str, PatternGeneratorFunctions] = {}


def pattern_generator_entity(prefix: str = "pg") -> EntityDescription:
    """The ``pg`` entity: ports, parameters, state size and kernel."""
    if prefix not in _CACHE:
        _CACHE[prefix] = build_functions(prefix)
    f = _CACHE[prefix]
    return EntityDescription(
        name=prefix,
        description="Walking pattern generator after Morisawa (paper 001 III): analytical CoM/ZMP on a "
                    "three-step window, on-line footprint modification with time shift, orthogonal ZMP "
                    "correction by preview control, swing-foot trajectories.",
        inputs=INPUTS, outputs=OUTPUTS, parameters=PARAMETERS, state_size=STATE.size,
        kernel=Kernel(f.init, f.step, f.output),
        extra={"functions": f, "state_layout": STATE},
    )
