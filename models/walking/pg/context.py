"""The symbolic tick of the ``pg`` kernel: one (t, x, p) seen through the state and parameter layouts.

Every branch of the kernel (start, step boundary, modification, preview update,
output) reads the same quantities: the gait timings and the LIPM's
w = sqrt(g / z_c) of eq. 2 (paper 001 III-A), the window's slot boundaries
t_j of eq. 1-2, its footprints, and which slot holds t. :class:`Context` gives
them names; it computes nothing the branches would not (the expressions are the
same casadi nodes as when each branch read them itself).
"""

from __future__ import annotations

import casadi as ca

from .declaration import EPS_T, NSLOT, PARAM, STATE


def select(onehot, values):
    """sum_k onehot[k] * values[k] (values finite)."""
    out = onehot[0] * values[0]
    for o, v in zip(onehot[1:], values[1:]):
        out = out + o * v
    return out


class Context:
    """Symbolic views of one (t, x, p) with the quantities every branch needs.

    ``S`` and ``P`` are the state and parameter vectors split by field
    (:data:`STATE`, :data:`PARAM`); ``tss``, ``tds``, ``tinit``, ``tfin`` the single,
    double, initial and final double support times; ``zc``, ``g`` and
    ``w = sqrt(g / z_c)`` the LIPM; ``tick``, ``step_h`` (swing apex) and
    ``width`` (lateral distance of a step on the spot).
    """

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
