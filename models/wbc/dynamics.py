"""The free-floating (and supported) robot as the prioritized controller sees it: paper 003, section II.

Everything is an SX expression of the measured state (q [nq], v [nv]: pinocchio's convention, the base
twist v[0:6] in the base frame) built once on a :class:`~cosot.models.robot.symbolic.SymbolicRobot`.

The robot (eq. 1, 5): A_sys ν̇ + b_sys + g_sys = S_qᵀ Γ, with ν = (ẋ_base, q̇), A_sys = M(q) the CRBA's
mass matrix (rotor armature included, as in the plant's MJCF), S_q = [0 I] (eq. 2) and h = b_sys + g_sys
the RNEA's nonlinear effects. The quantities the hierarchy needs:

* ``inv_inertia`` = A⁻¹ = S_q A_sys⁻¹ S_qᵀ [n x n]: the inverse of the joint-space inertia A of eq. 6 (the
  Schur complement of A_bb), which is exactly the joint block of M⁻¹. It is computed from Featherstone's
  tree factorization M = Lᵀ D L (:mod:`cosot.models.sot.inertia`): M⁻¹ = L⁻¹ D⁻¹ L⁻ᵀ, where L⁻¹ keeps the
  ancestor sparsity, so an entry costs one product per common ancestor.
* ``drift_solve`` u = M⁻¹ h [nv] (h with the plant's viscous joint damping d q̇, which the MJCF has): with it, the joint dynamics of eq. 4 read q̈ = A⁻¹ Γ − S_q u (b + g of
  eq. 7-8 is A S_q u). Gravity g_sys is linear in the gravity vector and, for a floating root, is M times
  the base's free-fall acceleration, so M⁻¹ g_sys = (−R_baseᵀ g⃗, 0, 0) exactly: one RNEA pass without
  gravity, and gravity switched on or off at run time.
* ``sbar`` S̄_q = [−A_bb⁻¹ A_br; I] [nv x n] (eq. 14; :mod:`cosot.models.robot.free_floating`).
* for a task x with system Jacobian J_sys = ∂ẋ/∂ν (eq. 9-10), the *generalized Jacobian* J = J_sys S̄_q
  (eq. 13-14, 29) and the *drift* d = J̇_sys ν − J_sys u, so that, exactly and whatever the spatial
  momentum (eq. 12 need not hold):

      ẍ = J A⁻¹ Γ + d.                                                          (from eq. 1, 3, 14)

  (ẍ = J_sys ν̇ + J̇_sys ν and ν̇ = M⁻¹(S_qᵀ Γ − h) = S̄_q A⁻¹ Γ − u, since M⁻¹ S_qᵀ = S̄_q A⁻¹ by eq. 3.)
  J̇_sys ν is the classical acceleration of the task at ν̇ = 0, by forward-mode differentiation of J_sys ν
  along the configuration's time derivative.

Support (the feet in contact). The paper's robot floats. Standing, the soles in contact are a *constraint*
(the constrained-base formulation of Sentis and Khatib's later work, not a supported base with extra
unactuated wrenches): the ground supplies whatever reaction F_s keeps their accelerations at
ẍ_s = J_s ν̇ + J̇_s ν = a_s (a_s = 0, or a damping of the contact's velocity), and eliminating F_s gives

    ν̇ = M⁻¹ N_sᵀ (S_qᵀ Γ − h) + M⁻¹ J_sᵀ Λ_s (a_s − J̇_s ν),
    Λ_s = (J_s M⁻¹ J_sᵀ)⁻¹,  N_s = I − M⁻¹ J_sᵀ Λ_s J_s   (system-level, dynamically consistent).

So a task's generalized Jacobian becomes J = J_sys N_s S̄_q and its drift
d = J̇_sys ν − J_sys u + J_sys M⁻¹ J_sᵀ c_s with c_s = Λ_s (a_s − J̇_s ν + J_s u), and again
ẍ = J A⁻¹ Γ + d: the hierarchy above is the same code with or without support. The metric stays
A⁻¹ (the constrained one, S_q M⁻¹ N_sᵀ S_qᵀ, is singular in double support: its null space is the
feet's internal forces). Each sole is 6 rows, zeroed by its activation; its Λ_s block then gets +1 on the
diagonal, so an inactive sole drops out exactly.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as cs
import numpy as np

from ..robot import spatial as sp
from ..robot.symbolic import SymbolicRobot
from ..sot import linalg as la
from ..sot.inertia import TreeFactor, _chain, factor, velocity_parents


def configuration_rate(robot: SymbolicRobot, v: cs.SX) -> cs.SX:
    """dq/dt [nq] of the configuration q for the velocity v (pinocchio's free flyer: base position rate
    R v_lin, quaternion (x, y, z, w) rate ½ q ⊗ (ω, 0), then the joint rates)."""
    q = robot.q
    quat = q[3:7]
    rot = robot.world_poses[1][0]
    w = v[3:6]
    x, y, z, s = quat[0], quat[1], quat[2], quat[3]
    # ½ (s, x, y, z) ⊗ (0, w) in (x, y, z, w) order
    dquat = 0.5 * cs.vertcat(s * w[0] + y * w[2] - z * w[1],
                             s * w[1] + z * w[0] - x * w[2],
                             s * w[2] + x * w[1] - y * w[0],
                             -(x * w[0] + y * w[1] + z * w[2]))
    return cs.vertcat(cs.mtimes(rot, v[0:3]), dquat, v[6:])


def inverse_of_tree_factor(fac: TreeFactor) -> dict[tuple[int, int], cs.SX]:
    """(i, k) -> (L⁻¹)[i, k] for k an ancestor of i or i itself (unit diagonal), from M = Lᵀ D L."""
    inv: dict[tuple[int, int], cs.SX] = {}
    for i in range(len(fac.parents)):
        inv[i, i] = cs.SX(1.0)
        # L X = I row by row: X_i = e_i - sum_{j in anc(i)} L_ij X_j
        for j in _chain(fac.parents, i):
            lij = fac.lower[i, j]
            for k in [j, *_chain(fac.parents, j)]:
                inv[i, k] = inv.get((i, k), cs.SX(0.0)) - lij * inv[j, k]
    return inv


@dataclass(frozen=True)
class Task:
    """One task's free-floating model: x, J_sys [m x nv], J = J_sys S̄_q [m x n] and d [m] without support."""

    position: cs.SX
    jac_sys: cs.SX
    jac: cs.SX
    drift: cs.SX
    rate: cs.SX
    """ẋ = J_sys ν"""


class Dynamics:
    """Paper 003's free-floating quantities at the symbolic state (robot.q, robot.v).

    :param robot: a SymbolicRobot with a free-flyer root, built with zero gravity (gravity comes in
        through ``gravity_on``, see the module docstring).
    :param gravity_on: SX scalar, 1 for the model's gravity, 0 for none.
    :param gravity_vector: the world gravity [m/s2] (3) that ``gravity_on`` switches on.
    :param joint_damping: SX [n], viscous joint damping [N m s/rad] of the plant (its torque −d q̇ is part
        of h); None: none.
    """

    def __init__(self, robot: SymbolicRobot, gravity_on: cs.SX, gravity_vector, joint_damping: cs.SX | None = None):
        if not robot.tree.root_is_free_flyer:
            raise ValueError("the whole-body controller of paper 003 needs a free-floating root joint")
        if np.any(robot.gravity != 0.0):
            raise ValueError("build the SymbolicRobot with gravity=(0, 0, 0): gravity is added by Dynamics")
        self.robot = robot
        self.nv = robot.nv
        self.n = robot.nv - 6
        self.q, self.v = robot.q, robot.v
        self.gravity_on = gravity_on
        self.gravity_vector = np.asarray(gravity_vector, float)
        self.parents = velocity_parents(robot.tree)
        self.joint_damping = joint_damping

    @functools.cached_property
    def mass(self) -> cs.SX:
        return self.robot.mass_matrix()

    @functools.cached_property
    def factor(self) -> TreeFactor:
        return factor(self.mass, self.parents)

    @functools.cached_property
    def _linv(self) -> dict[tuple[int, int], cs.SX]:
        return inverse_of_tree_factor(self.factor)

    @functools.cached_property
    def inv_inertia(self) -> cs.SX:
        """A⁻¹ = S_q M⁻¹ S_qᵀ [n x n] (eq. 3-6), symmetric."""
        n, fac, linv = self.n, self.factor, self._linv
        inv_d = [1 / d for d in fac.diag]
        support = {i: {k for (a, k) in linv if a == i} for i in range(self.nv)}
        out = cs.SX(n, n)
        for a in range(n):
            for b in range(a + 1):
                i, j = 6 + a, 6 + b
                acc = cs.SX(0.0)
                for k in sorted(support[i] & support[j]):
                    acc = acc + linv[i, k] * inv_d[k] * linv[j, k]
                out[a, b] = acc
                if a != b:
                    out[b, a] = acc
        return out

    def inv_inertia_times(self, x: cs.SX) -> cs.SX:
        """A⁻¹ x [n x k] for x [n x k], by the tree factorization (M⁻¹ (0, x), joint rows) without forming A⁻¹:
        about 2 nnz(L) + nv operations per column instead of n² for the product with an explicit A⁻¹."""
        return self.factor.solve(cs.vertcat(cs.SX(6, x.size2()), x))[6:, :]

    @functools.cached_property
    def _velocity_effects(self) -> cs.SX:
        """b_sys (RNEA without gravity at zero acceleration) plus the joints' viscous damping."""
        h0 = self.robot.rnea(self.v, cs.SX(self.nv, 1))
        if self.joint_damping is None:
            return h0
        return h0 + cs.vertcat(cs.SX(6, 1), self.joint_damping * self.v[6:])

    @functools.cached_property
    def nonlinear_effects(self) -> cs.SX:
        """h = b_sys + g_sys [nv] (eq. 1) with gravity switched by ``gravity_on`` (and the joint damping)."""
        return self._velocity_effects + self.gravity_on * cs.mtimes(self.mass, self._free_fall)

    @functools.cached_property
    def _free_fall(self) -> cs.SX:
        """(−R_baseᵀ g⃗, 0, 0): M⁻¹ g_sys, the base's upward acceleration that cancels gravity."""
        rot = self.robot.world_poses[1][0]
        up = -cs.mtimes(rot.T, sp.const(self.gravity_vector))
        return cs.vertcat(up, cs.SX(self.nv - 3, 1))

    @functools.cached_property
    def drift_solve(self) -> cs.SX:
        """u = M⁻¹ h [nv]."""
        return self.factor.solve(self._velocity_effects) + self.gravity_on * self._free_fall

    @functools.cached_property
    def base_inertia_inv(self) -> cs.SX:
        """A_bb⁻¹ [6 x 6] (eq. 5)."""
        low, inv_diag = la.cholesky(self.mass[0:6, 0:6])
        return la.backward(low, inv_diag, la.forward(low, inv_diag, cs.SX.eye(6)))

    @functools.cached_property
    def sbar(self) -> cs.SX:
        return self.robot.selection_bar()

    @functools.cached_property
    def qdot(self) -> cs.SX:
        return configuration_rate(self.robot, self.v)

    def generalize(self, jac_sys: cs.SX) -> cs.SX:
        """J_sys S̄_q [m x n] (eq. 14, 29)."""
        top = self.sbar[0:6, :]
        return jac_sys[:, 6:] + cs.mtimes(jac_sys[:, 0:6], top)

    def task(self, position: cs.SX, jac_sys: cs.SX) -> Task:
        """The model of a task x(q) with Jacobian J_sys [m x nv] (ẋ = J_sys ν)."""
        rate = cs.mtimes(jac_sys, self.v)
        classical = cs.jtimes(rate, self.q, self.qdot)     # J̇_sys ν: the acceleration at ν̇ = 0
        drift = classical - cs.mtimes(jac_sys, self.drift_solve)
        return Task(position, jac_sys, self.generalize(jac_sys), drift, rate)

    def frame_task(self, key: str) -> Task:
        """The position of a frame's origin (3 rows, world axes)."""
        return self.task(self.robot.frame_placement(key)[0], self.robot.frame_jacobian(key)[0:3, :])

    def frame_6d(self, key: str) -> Task:
        """A frame's twist (linear then angular, world axes): 6 rows; ``position`` is its origin."""
        return self.task(self.robot.frame_placement(key)[0], self.robot.frame_jacobian(key))

    def com_task(self) -> Task:
        return self.task(self.robot.com(), self.robot.com_jacobian())

    def joint_task(self) -> Task:
        """The joint positions themselves (n rows): J_sys = S_q, J = I, d = −S_q u."""
        jac_sys = cs.horzcat(cs.SX(self.n, 6), cs.SX.eye(self.n))
        return Task(self.q[7:], jac_sys, cs.SX.eye(self.n), -self.drift_solve[6:], self.v[6:])


@dataclass(frozen=True)
class Support:
    """The contact constraint of the soles (module docstring): what it changes in every task."""

    solved: cs.SX
    """B = M⁻¹ J_sᵀ [nv x 6k] (inactive soles' columns zero)"""
    generalized: cs.SX
    """J_s S̄_q [6k x n]"""
    correction: cs.SX
    """c_s = Λ_s (a_s − J̇_s ν + J_s u) [6k]"""
    inertia_inv: cs.SX
    """Λ_s⁻¹ as factorized (active rows J_s M⁻¹ J_sᵀ, +1 on the diagonal of inactive ones)"""
    factor: tuple
    """its Cholesky factor (L, 1/diag)"""
    jac: cs.SX
    """J_s [6k x nv] (inactive soles' rows zero)"""

    def solve(self, b: cs.SX) -> cs.SX:
        """Λ_s b."""
        low, inv_diag = self.factor
        return la.backward(low, inv_diag, la.forward(low, inv_diag, b))

    def apply(self, task: Task) -> Task:
        """The task under the support: J = J_sys N_s S̄_q = J_sys S̄_q − (J_sys B Λ_s) J_s S̄_q and
        d = d_free + J_sys B c_s."""
        coupling = cs.mtimes(task.jac_sys, self.solved)          # J_sys M⁻¹ J_sᵀ [m x 6k]
        weighted = self.solve(coupling.T).T                       # J_sys M⁻¹ J_sᵀ Λ_s
        return Task(task.position, task.jac_sys, task.jac - cs.mtimes(weighted, self.generalized),
                    task.drift + cs.mtimes(coupling, self.correction), task.rate)


def support(dyn: Dynamics, soles: list[Task], active: list[cs.SX], acc_ref: list[cs.SX]) -> Support:
    """The support of the soles (6D tasks from :meth:`Dynamics.frame_6d`), each on when its activation is 1;
    ``acc_ref`` the contact acceleration a_s each keeps (6 each)."""
    rows_j, rows_classical, masks, refs = [], [], [], []
    for sole, on, ref in zip(soles, active, acc_ref):
        rows_j.append(on * sole.jac_sys)
        # the sole's classical acceleration J̇_s ν = its free drift + J_s u
        rows_classical.append(on * (sole.drift + cs.mtimes(sole.jac_sys, dyn.drift_solve)))
        masks += [on] * 6
        refs.append(on * ref)
    js = cs.vertcat(*rows_j)
    solved = dyn.factor.solve(js.T)                                # M⁻¹ J_sᵀ
    gram = la.add_diagonal(cs.mtimes(js, solved), [1 - m for m in masks])
    fac = la.cholesky(gram)
    rhs = cs.vertcat(*refs) - cs.vertcat(*rows_classical) + cs.mtimes(js, dyn.drift_solve)
    partial = Support(solved, dyn.generalize(js), cs.SX(), gram, fac, js)
    return Support(solved, partial.generalized, partial.solve(rhs), gram, fac, js)


INTERNAL_LENGTH = 0.1
"""ℓ [m] of :func:`internal_torque`: a sole's moment weighs as much as its force at this lever arm."""


def contact_forces(sup: Support, dyn: Dynamics, tau: cs.SX) -> cs.SX:
    """F_s [6k], the soles' wrenches (linear then angular, world axes) the constraint takes for the torque Γ:
    F_s = Λ_s (a_s − J̇_s ν + J_s M⁻¹ (h − S_qᵀ Γ)) = c_s − Λ_s J_s S̄_q A⁻¹ Γ (M⁻¹ S_qᵀ = S̄_q A⁻¹)."""
    return sup.correction - sup.solve(cs.mtimes(sup.generalized, dyn.inv_inertia_times(tau)))


def internal_torque(sup: Support, forces: cs.SX, active: list) -> cs.SX:
    """ΔΓ = J_{s,q}ᵀ F_int [n]: the torque that removes the internal part F_int of the soles' wrenches F_s and
    changes nothing else. W = J_{s,b}ᵀ [6 x 6k] maps the wrenches onto the base; the part of F_s that W
    sees is kept as the distribution of least Σ |f|² + |m|²/ℓ², F_min = D Wᵀ (W D Wᵀ)⁻¹ W F_s with
    D = diag(1, 1, 1, ℓ², ℓ², ℓ²) per sole, and F_int = F_s − F_min (W F_int = 0). Adding ΔΓ to Γ leaves the
    accelerations as they are (S_qᵀ ΔΓ = J_sᵀ F_int, the ground takes it back) and makes the soles' wrenches
    F_min: with one sole (or none) F_int = 0."""
    js = sup.jac
    w = js[:, 0:6].T
    weight = [1.0] * 3 + [INTERNAL_LENGTH ** 2] * 3
    d = cs.diag(cs.vertcat(*(weight * (js.size1() // 6))))
    wd = cs.mtimes(w, d)
    any_on = active[0]
    for on in active[1:]:
        any_on = cs.fmax(any_on, on)
    gram = la.add_diagonal(cs.mtimes(wd, w.T), 1 - any_on)
    kept = cs.mtimes(wd.T, la.spd_solve(gram, cs.mtimes(w, forces)))
    return cs.mtimes(js[:, 6:].T, forces - kept)
