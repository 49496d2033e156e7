"""The prioritized torque hierarchy of paper 003, section III (eq. 21-38), over casadi SX.

Levels k = 1..K, in priority order, each with its generalized Jacobian J_k [m_k x n] (eq. 29, with the
support folded in: :mod:`cosot.models.wbc.dynamics`), its drift d_k (so that ẍ_k = J_k A⁻¹ Γ + d_k), a
reference acceleration ẍ_ref(k) and a 0/1 activation per row. With A⁻¹ the inverse joint-space inertia:

    N_prev(k)   = I − Σ_{i<k} J̄_{i|prev(i)} J_{i|prev(i)}                                 (eq. 27, 33)
    J_{k|prev}  = J_k N_prev(k)                                                            (eq. 30)
    Λ_{k|prev}  = (J_{k|prev} A⁻¹ J_{k|prev}ᵀ)⁻¹                                           (eq. 31)
    J̄_{k|prev}  = A⁻¹ J_{k|prev}ᵀ Λ_{k|prev}                                               (eq. 33)
    Γ_{k|prev}  = J_{k|prev}ᵀ (Λ_{k|prev} (ẍ_ref(k) − ẍ_{k|bias}) + μ_{k|prev} + p_{k|prev})   (eq. 36)
    Γ           = Σ_k Γ_{k|prev(k)}  (+ the lowest, torque-level term below)                 (eq. 28)

with the two bias terms that couple the levels:

* ẍ_{k|bias} = J_k A⁻¹ Σ_{i<k} Γ_{i|prev(i)}: the acceleration the higher levels' torques give task k
  (eq. 25, 36: "induced by the coupling of higher priority task objectives");
* μ_{k|prev} + p_{k|prev} = −Λ_{k|prev} d_k: the Coriolis/centrifugal and gravity forces of the extended
  space (eq. 34; d_k holds both, J̇ν − J_sys M⁻¹(b_sys + g_sys)).

Then ẍ_k = ẍ_ref(k) for every feasible level: ẍ_k = J_k A⁻¹ Γ + d_k, the lower levels give nothing
(J_i A⁻¹ N_prev(k)ᵀ = 0 for i < k, eq. 32), the level's own torque gives Λ⁻¹ F (N_prev A⁻¹ N_prevᵀ =
N_prev A⁻¹), the higher ones ẍ_{k|bias}.

Task feasibility (IV-A, eq. 37-38). For an operational level (m <= 3: the CoM and hand tasks),
Λ_{k|prev}⁻¹ = U Σ Uᵀ is diagonalized (cyclic Jacobi, unrolled; exact to rounding for 3 x 3). Its smallest
eigenvalue is the feasibility measure; the eigen-directions whose eigenvalue is below the level's
threshold ε are the uncontrollable ones U_n, the others U_r, and Λ_{k|prev} is replaced by
U_r Σ_r⁻¹ U_rᵀ (eq. 38) both in the control law and in J̄_{k|prev}: the level controls
U_rᵀ ẍ_k = U_rᵀ ẍ_ref(k) and leaves U_n alone (its torque stays bounded by 1/ε). When every eigenvalue is
above ε this is Λ itself, so the switch to eq. 38 is the moment the smallest one drops below ε, and the
level reports itself infeasible. A truncated level is exactly the level of the reduced task U_rᵀ x, so
the projectors below stay exact. In the level's own force F, a direction's weight 1/σ is ramped in
(smoothstep) between σ = ε and 2ε instead of jumping from 0 to 1/ε, so that the torque stays continuous
when a direction rejoins U_r with its error grown during the infeasible interval (paper 003 switches
hard; with 1/ε = 200 kg and 10 cm of error that jump is hundreds of N m). Above 2ε it is eq. 36 exactly,
below ε eq. 38 exactly.

The joint-limit level (eq. 40, 42) is the top one: its rows select the violating joints,
J_sys = S_violating S_q (eq. 42), s slots filled at run time (:mod:`cosot.models.wbc.controller`); its
Λ⁻¹ is a block of the joint-space A⁻¹ (with support, of J_q A⁻¹ J_qᵀ), never singular, inverted by
Cholesky.

An inactive row (activation 0) has its Jacobian, drift and reference zeroed and +1 on its diagonal of
Λ⁻¹, so it contributes exact zeros: the hierarchy equals the one without it. This is how the joint-limit
level selects its violating joints at run time (S_violating of eq. 42).

The lowest level is a torque, not a task: Γ_low projected into the null space of every level above,
Γ = … + N_Kᵀ Γ_low (eq. 19, 26), N_Kᵀ Γ_low = Γ_low − Σ_i J_{i|prev}ᵀ Λ_i J_{i|prev} A⁻¹ Γ_low.

How it is computed: N_prev is never formed. With G_k = J_k A⁻¹ (one m_k x n product per level),
J_k J̄_{i|prev} = G_k J_{i|prev}ᵀ Λ_i, so J_{k|prev} = J_k − Σ_{i<k} (Λ_i J_{i|prev} G_kᵀ)ᵀ J_{i|prev}, and
Λ_{k|prev}⁻¹ = J_{k|prev} G_kᵀ (N_prev is an exact projector with N_prev A⁻¹ = A⁻¹ N_prevᵀ):
everything else is m_i x m_k blocks. :func:`explicit` forms N_prev and J̄ for the tests. (The JLC
level's inverse is exact and a truncated level is the exact level of U_rᵀ x, so the projector stays exact.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as cs

from ..sot import linalg as la

JACOBI_SWEEPS = 6
"""Cyclic Jacobi sweeps for a 3 x 3 symmetric matrix: convergence is quadratic, 4 reach rounding."""


@dataclass(frozen=True)
class Level:
    """One level."""

    name: str
    jac: cs.SX
    """J_k [m x n] (generalized, with the support)"""
    drift: cs.SX
    """d_k [m]"""
    acc_ref: cs.SX
    """ẍ_ref(k) [m]"""
    active: list
    """per row, 0/1"""
    robust: bool = True
    """eq. 37-38 (m <= 3); else Cholesky"""
    threshold: cs.SX | float = 0.0
    """ε of eq. 38"""
    weighted: cs.SX | None = None
    """J_k A⁻¹ when the caller has it (unmasked); None: computed here"""


@dataclass
class Solved:
    """An operational level."""

    name: str
    jac: cs.SX
    """J_k, activation applied"""
    drift: cs.SX
    extended: cs.SX
    """J_{k|prev(k)}"""
    inertia_inv: cs.SX
    """Λ_{k|prev}⁻¹ (inactive: I)"""
    inertia: cs.SX
    """Λ_{k|prev} (U_r Σ_r⁻¹ U_rᵀ, eq. 38): in J̄_{k|prev} and the projectors"""
    bias: cs.SX
    """ẍ_{k|bias}"""
    mu_p: cs.SX
    """μ_{k|prev} + p_{k|prev} = −Λ d_k (with the force's ramped Λ)"""
    force: cs.SX
    torque: cs.SX
    eigenvalues: list = field(default_factory=list)
    eigenvectors: cs.SX | None = None
    feasibility: cs.SX | None = None
    infeasible: cs.SX | None = None


def jacobi_eigh(a: cs.SX, sweeps: int = JACOBI_SWEEPS) -> tuple[list[cs.SX], cs.SX]:
    """Eigenvalues (list) and eigenvectors (columns) of a small symmetric SX matrix, cyclic Jacobi unrolled.

    A rotation whose pivot is already zero (relative to the diagonal) is the identity; both branches of the
    select stay finite."""
    m = a.size1()
    w = [[a[i, j] for j in range(m)] for i in range(m)]
    vec = [[cs.SX(1.0 if i == j else 0.0) for j in range(m)] for i in range(m)]
    for _ in range(sweeps):
        for p in range(m - 1):
            for q in range(p + 1, m):
                apq, app, aqq = w[p][q], w[p][p], w[q][q]
                live = cs.fabs(apq) > 1e-300 + 1e-18 * (cs.fabs(app) + cs.fabs(aqq))
                safe = cs.if_else(live, apq, 1.0)
                tau = (aqq - app) / (2 * safe)
                sgn = cs.if_else(tau >= 0, 1.0, -1.0)
                t = cs.if_else(live, sgn / (cs.fabs(tau) + cs.sqrt(1 + tau * tau)), 0.0)
                c = 1 / cs.sqrt(1 + t * t)
                s = t * c
                new = [row[:] for row in w]
                new[p][p] = app - t * apq
                new[q][q] = aqq + t * apq
                new[p][q] = new[q][p] = cs.SX(0.0)
                for r in range(m):
                    if r in (p, q):
                        continue
                    arp, arq = w[r][p], w[r][q]
                    new[r][p] = new[p][r] = c * arp - s * arq
                    new[r][q] = new[q][r] = s * arp + c * arq
                w = new
                for r in range(m):
                    vrp, vrq = vec[r][p], vec[r][q]
                    vec[r][p] = c * vrp - s * vrq
                    vec[r][q] = s * vrp + c * vrq
    values = [w[i][i] for i in range(m)]
    return values, cs.vertcat(*[cs.horzcat(*row) for row in vec])


def _mask_rows(mat: cs.SX, active: list) -> cs.SX:
    return cs.vertcat(*[active[i] * mat[i, :] for i in range(mat.size1())])


def _times(inv_inertia, x: cs.SX) -> cs.SX:
    """A⁻¹ x, with A⁻¹ given as a matrix or as a function x -> A⁻¹ x."""
    return inv_inertia(x) if callable(inv_inertia) else cs.mtimes(inv_inertia, x)


def solve(levels: list[Level], inv_inertia, n: int | None = None) -> list[Solved]:
    """The hierarchy of the module docstring; each level's quantities, the torques included. ``inv_inertia``:
    A⁻¹ [n x n], or a function x -> A⁻¹ x with the joint count ``n``."""
    n = inv_inertia.size1() if n is None else n
    done: list[Solved] = []
    total = cs.SX(n, 1)
    for lv in levels:
        m = lv.jac.size1()
        jac, drift, ref = (_mask_rows(lv.jac, lv.active), _mask_rows(lv.drift, lv.active),
                           _mask_rows(lv.acc_ref, lv.active))
        g = (_mask_rows(lv.weighted, lv.active) if lv.weighted is not None
             else _times(inv_inertia, jac.T).T)                       # J_k A⁻¹ (A⁻¹ symmetric)
        ext = jac
        for s in done:                                                # J_k N_prev(k) = J_k − Σ (G_k J̄_i) J_i
            ext = ext - cs.mtimes(cs.mtimes(cs.mtimes(g, s.extended.T), s.inertia), s.extended)
        lam_inv = cs.mtimes(ext, g.T)                                 # Λ_{k|prev}⁻¹ = J_{k|prev} A⁻¹ J_kᵀ (eq. 31)
        lam_inv = 0.5 * (lam_inv + lam_inv.T)
        lam_inv = la.add_diagonal(lam_inv, [1 - a for a in lv.active])
        bias = cs.mtimes(g, total)                                    # ẍ_{k|bias}
        values, vectors, feas, infeasible = [], None, None, None
        if lv.robust:
            values, vectors = jacobi_eigh(lam_inv)
            lam, lam_force = cs.SX(m, m), cs.SX(m, m)
            for i in range(m):
                inv_value = 1 / cs.fmax(values[i], 1e-300)
                keep = cs.if_else(values[i] >= lv.threshold, inv_value, 0.0)
                ramp = cs.fmin(cs.fmax((values[i] - lv.threshold) / cs.fmax(lv.threshold, 1e-300), 0.0), 1.0)
                outer = cs.mtimes(vectors[:, i], vectors[:, i].T)
                lam = lam + keep * outer
                lam_force = lam_force + ramp * ramp * (3 - 2 * ramp) * inv_value * outer
            feas = values[0]
            for val in values[1:]:
                feas = cs.fmin(feas, val)
            infeasible = cs.if_else(feas < lv.threshold, 1.0, 0.0)
        else:
            low, inv_diag = la.cholesky(lam_inv)
            lam = la.backward(low, inv_diag, la.forward(low, inv_diag, cs.SX.eye(m)))
            lam_force = lam
        mu_p = -cs.mtimes(lam_force, drift)
        force = cs.mtimes(lam_force, ref - bias) + mu_p
        torque = cs.mtimes(ext.T, force)
        total = total + torque
        done.append(Solved(lv.name, jac, drift, ext, lam_inv, lam, bias, mu_p, force, torque, values, vectors,
                           feas, infeasible))
    return done


def project_lowest(solved: list, inv_inertia: cs.SX, torque: cs.SX) -> cs.SX:
    """N_Kᵀ Γ_low: a torque in the null space of every level (eq. 19, 26)."""
    acc = _times(inv_inertia, torque)
    out = torque
    for s in solved:
        out = out - cs.mtimes(s.extended.T, cs.mtimes(s.inertia, cs.mtimes(s.extended, acc)))
    return out


def torque_scale(fixed: cs.SX, scaled: cs.SX, limit: cs.SX) -> cs.SX:
    """The largest s in [0, 1] with |fixed_j + s scaled_j| <= max(limit_j, |fixed_j|) for every joint j: the
    share of the ``scaled`` levels' torque the effort limits leave once the ``fixed`` torque is applied. A joint
    whose fixed torque alone passes its limit does not make it worse (s at most keeps its torque)."""
    s = cs.SX(1.0)
    for j in range(fixed.numel()):
        size = cs.fabs(scaled[j])
        room = cs.fmax(limit[j], cs.fabs(fixed[j])) - cs.sign(scaled[j]) * fixed[j]
        s = cs.fmin(s, cs.if_else(size > 1e-12, cs.fmin(cs.fmax(room / cs.fmax(size, 1e-300), 0.0), 1.0), 1.0))
    return s


def explicit(solved: list, inv_inertia: cs.SX) -> list[tuple[cs.SX, cs.SX]]:
    """For each level: (N_prev(k) [n x n], J̄_{k|prev} [n x m]), formed explicitly (eq. 33) for the tests."""
    n = inv_inertia.size1()
    null = cs.SX.eye(n)
    out = []
    for s in solved:
        inverse = cs.mtimes(cs.mtimes(inv_inertia, s.extended.T), s.inertia)
        out.append((null, inverse))
        null = null - cs.mtimes(inverse, s.extended)
    return out
