"""The feet of the ``pg`` kernel: swing-foot trajectories, foot poses and the support phase.

Paper 001 gives no equation for them: the pattern generator of III "provides the
CoM reference trajectory and the feet trajectories" (VI-A). Slot 2i+1 of the
window (:mod:`.window`) is single support on F_i+1 with the other foot swinging
from F_i to F_i+2; as polynomials in s = (t - t_start) / T in [0, 1]:

* x, y, theta: minimum jerk 10 s^3 - 15 s^4 + 6 s^5 (:data:`MINJERK`);
* z: the lift 64 s^3 (1 - s)^3, 1 at s = 1/2 and flat to 2nd order at both ends
  (:data:`LIFT`), times the step height.

The swing of slot 1 is stored in the state (``sw``, 25 coefficients) because an
on-line modification (III-B, :mod:`.modification`) replaces it by quintics
(:func:`hermite5`) from the foot's current state to the new landing; the swings of
slots 3 and 5 are always the nominal ones.
"""

from __future__ import annotations

import casadi as ca

from .. import lipm
from ..pose import yaw_quaternion
from .context import Context, select

MINJERK = [0, 0, 0, 10, -15, 6]
LIFT = [0, 0, 0, 64, -192, 192, -64]          # 64 s^3 (1-s)^3: 1 at s = 1/2, flat to 2nd order at both ends


def hermite5(q0, v0, a0, q1):
    """Quintic in s from (q0, q0', q0'') at s=0 to (q1, 0, 0) at s=1 (derivatives in s)."""
    d0 = q1 - q0 - v0 - a0 / 2
    d1 = -v0 - a0
    d2 = -a0
    return [q0, v0, a0 / 2, 10 * d0 - 4 * d1 + d2 / 2, -15 * d0 + 7 * d1 - d2, 6 * d0 - 3 * d1 + d2 / 2]


def nominal_swing(f0, f2, height):
    """x, y, theta minimum-jerk from f0 to f2, z lift of the given apex: 25 coefficients."""
    coeffs = []
    for k in range(3):
        d = f2[k] - f0[k]
        coeffs += [f0[k] + 0 * d] + [c * d for c in MINJERK[1:]]
    coeffs += [c * height for c in LIFT]
    return coeffs


def swing_eval(sw, s, T):
    """(pos, vel, acc) of x, y, theta, z for swing coefficients ``sw`` at s (T the duration [s])."""
    out = []
    for k, n in ((0, 6), (6, 6), (12, 6), (18, 7)):
        c = [sw[k + i] for i in range(n)]
        d1 = lipm.poly_der(c)
        d2 = lipm.poly_der(d1)
        out.append((lipm.poly_eval(c, s), lipm.poly_eval(d1, s) / T, lipm.poly_eval(d2, s) / (T * T)))
    return out


def feet(ctx: Context, onehot):
    """(left, right) foot (x, y, theta, z above ground) and the support phase at ctx.t."""
    F = [ctx.F(i) for i in range(5)]
    t = ctx.t
    sw_t0, sw_T = ctx.S["sw_t"][0], ctx.S["sw_t"][1]
    s1 = ca.fmin(ca.fmax((t - sw_t0) / ca.fmax(sw_T, ctx.tick), 0), 1)
    swing1 = [q for q, _, _ in swing_eval([ctx.S["sw"][i] for i in range(25)], s1, ca.fmax(sw_T, ctx.tick))]

    def nominal(slot, fa, fb):
        T = ca.fmax(ctx.tb(slot + 1) - ctx.tb(slot), ctx.tick)
        s = ca.fmin(ca.fmax((t - ctx.tb(slot)) / T, 0), 1)
        mj = lipm.poly_eval(MINJERK, s)
        return [fa[k] + (fb[k] - fa[k]) * mj for k in range(3)] + [ctx.step_h * lipm.poly_eval(LIFT, s)]

    ground = lambda f: [f[0], f[1], f[2], 0 * f[0]]
    swing3 = nominal(3, F[1], F[3])
    swing5 = nominal(5, F[2], F[4])
    even_by_slot = [ground(F[0]), swing1, ground(F[2]), ground(F[2]), ground(F[2]), swing5, ground(F[4]), ground(F[4])]
    odd_by_slot = [ground(F[1]), ground(F[1]), ground(F[1]), swing3, ground(F[3]), ground(F[3]), ground(F[3]),
                   ground(F[3])]
    even = [select(onehot, [v[k] for v in even_by_slot]) for k in range(4)]
    odd = [select(onehot, [v[k] for v in odd_by_slot]) for k in range(4)]
    side = ctx.S["side"][0] > 0.5
    left = [ca.if_else(side, e, o) for e, o in zip(even, odd)]
    right = [ca.if_else(side, o, e) for e, o in zip(even, odd)]
    odd_supports = onehot[1] + onehot[5]        # slots 1, 5: the odd foot is on the ground alone
    even_supports = onehot[3]
    left_code = ca.if_else(side, 2, 1)          # odd supports: left support (1) if odd is left
    phase = odd_supports * left_code + even_supports * (3 - left_code)
    return left, right, phase


def pose7(f, z):
    q = yaw_quaternion(f[2])
    return [f[0], f[1], z] + q
