"""The orthogonal ZMP correction of the ``pg`` kernel, by preview control (paper 001 III-C, Fig. 3).

The deviation of the first interval's polynomial ZMP from the ideal one
(ZMP_poly - ZMP_ref, stored by :func:`.window.solve_window` as a polynomial on a
known interval) goes, with the opposite sign, through Kajita's preview controller
in its incremental form (:mod:`preview`); the controller's cart-table state
(c, c', c'') is the correction added to the polynomial CoM, and
c - (z_c/g) c'' to the polynomial ZMP (ZMP_final = ZMP_poly + ZMP_corr).

The preview sums over the horizon are written with the moments M_l(n) of the
preview gains (parameter ``preview_moments``): :func:`preview_indices` gives the
table entries this tick needs (the kernel reads them from the parameter vector),
:func:`tail` updates the correction with them. ``tail`` is the step's last stage,
so it also stores the modification status, the stop flag and the
``modify_request`` memory for edge detection.
"""

from __future__ import annotations

import casadi as ca

from .. import lipm
from ..preview import NMOMENTS, moment_weights
from .context import Context
from .declaration import NPREVIEW, STATE, U


def preview_indices(t, x, p):
    """Table indices of M_l(hi) and M_l(lo-1) for the first interval's deviation seen from t and t - h."""
    ctx = Context(t, x, p)
    t_dev, T_dev = ctx.S["dev_t"][0], ctx.S["dev_t"][1]
    idx = []
    for tau0 in (t - t_dev, t - t_dev - ctx.tick):
        lo, hi = preview_range(tau0, T_dev, ctx.tick)
        for l in range(NMOMENTS):
            idx += [l * (NPREVIEW + 1) + hi, l * (NPREVIEW + 1) + lo - 1]
    return ca.vertcat(*idx)


def preview_range(tau0, T, h):
    """Preview indices j in [lo, hi] (1..N) whose times tau0 + j h fall in [0, T)."""
    lo = ca.fmin(ca.fmax(ca.ceil(-tau0 / h - 1e-6), 1), NPREVIEW + 1)
    hi = ca.fmin(ca.fmax(ca.ceil((T - tau0) / h - 1e-6) - 1, 0), NPREVIEW)
    return lo, hi


def tail(t, x, u, p, table_values, status, stop_now):
    """Preview correction update (incremental form, :mod:`preview`), status and edge memories."""
    ctx = Context(t, x, p)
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
            lo, hi = preview_range(tau0, T_dev, h)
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
