"""The prioritized hierarchy (paper 000 eq. 8-9, 12-14) on random matrices, against numpy.

The casadi solver (:mod:`cosot.models.sot.hierarchy`: block Cholesky in task
space) against the obvious numpy recursion with explicit projectors and
against eq. 8-9 verbatim with SVD pseudo-inverses; exact drop-out of inactive
levels; the damping near singularities and in conflicts; the inertia-weighted
pseudo-inverse (eq. 12) and the apparent dynamics it gives (eq. 14), with
Talos' joint-space inertia; the tree factorization of the inertia.
"""

from __future__ import annotations

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from cosot.models.robot import symbolic, talos
from cosot.models.sot import hierarchy, inertia
from cosot.models.sot import reference_hierarchy as rh
from cosot.models.sot.reference import random_configurations

NV = 38
# column supports like the walking stack's: feet (free flyer + a leg), CoM (all), waist (free flyer),
# hands (free flyer + torso + an arm)
SUPPORTS = [list(range(12)), list(range(6)) + list(range(12, 18)), list(range(NV)), list(range(6)),
            list(range(6)) + [18, 19] + list(range(22, 29)), list(range(6)) + [18, 19] + list(range(29, 36))]
SIZES = [6, 6, 3, 3, 6, 6]
POSTURE = tuple(range(6, NV))


def _sparse_symbol(name, support, rows):
    pattern = np.zeros((rows, NV))
    pattern[:, support] = 1.0
    return cs.SX.sym(name, cs.sparsify(cs.DM(pattern)).sparsity())


class Stack:
    """A casadi Function of the hierarchy for symbolic Jacobians with the walking stack's sparsity."""

    def __init__(self, posture: bool = True, weighted: tuple[int, ...] = ()):
        self.jacs = [_sparse_symbol(f"J{i}", s, m) for i, (s, m) in enumerate(zip(SUPPORTS, SIZES))]
        self.rates = [cs.SX.sym(f"r{i}", m) for i, m in enumerate(SIZES)]
        self.posture = posture
        n = len(SIZES) + posture
        self.active = cs.SX.sym("active", n)
        self.mu, self.mu_p = cs.SX.sym("mu"), cs.SX.sym("mu_p")
        # a symbolic inertia with Talos' tree sparsity (pairs of a velocity index and its ancestors)
        self.inertia = cs.SX.sym("M", symbolic.talos().mass_matrix().sparsity())
        levels = [hierarchy.Level(j, r, self.active[i], "inertia" if i in weighted else "identity")
                  for i, (j, r) in enumerate(zip(self.jacs, self.rates))]
        self.rate_p = cs.SX.sym("rp", NV - 6)
        if posture:
            sel = cs.SX(NV - 6, NV)
            for k, c in enumerate(POSTURE):
                sel[k, c] = 1.0
            levels.append(hierarchy.Level(sel, self.rate_p, self.active[n - 1], selection=POSTURE))
        factor = inertia.factor(self.inertia, inertia.velocity_parents(symbolic.talos().tree)) if weighted else None
        sol = hierarchy.solve(levels, self.mu, self.mu_p, factor)
        args = [*self.jacs, *self.rates, self.rate_p, self.active, self.mu, self.mu_p, self.inertia]
        self.fn = cs.Function("h", args, [sol.dq])
        self.n = n

    def __call__(self, jacs, rates, rate_p, active, mu, mu_p, mass=None):
        mass = np.eye(NV) if mass is None else mass
        pattern = self.inertia.sparsity()
        mass_nz = cs.DM(pattern, np.asarray(mass)[np.array(pattern.get_triplet()[0]),
                                                  np.array(pattern.get_triplet()[1])])
        return np.array(self.fn(*[cs.sparsify(cs.DM(j)) for j in jacs], *rates, rate_p, active, mu, mu_p,
                                mass_nz)).ravel()


def _random_problem(rng, scale_last: float = 1.0):
    jacs = []
    for s, m in zip(SUPPORTS, SIZES):
        j = np.zeros((m, NV))
        j[:, s] = rng.normal(size=(m, len(s)))
        jacs.append(j)
    rates = [rng.normal(size=m) for m in SIZES]
    return jacs, rates, rng.normal(size=NV - 6)


def _numpy_levels(jacs, rates, rate_p, active, posture=True, weighted=()):
    levels = [rh.NumpyLevel(j, r, bool(a), "inertia" if i in weighted else "identity")
              for i, (j, r, a) in enumerate(zip(jacs, rates, active))]
    if posture:
        sel = np.eye(NV)[6:]
        levels.append(rh.NumpyLevel(sel, rate_p, bool(active[-1]), selection=POSTURE))
    return levels


@pytest.fixture(scope="module")
def stack():
    return Stack()


@pytest.fixture(scope="module")
def stack_no_posture():
    return Stack(posture=False)


def test_matches_the_numpy_recursion_and_eq_8_9_verbatim(stack, stack_no_posture):
    rng = np.random.default_rng(0)
    worst = {"recursion": 0.0, "textbook": 0.0, "posture": 0.0}
    for trial in range(30):
        jacs, rates, rate_p = _random_problem(rng)
        active = np.ones(7)
        active[rng.integers(0, 7, size=rng.integers(0, 3))] = 0.0
        for mu, mu_p in [(0.0, 0.0), (1e-2, 0.0), (1e-2, 1e-5), (0.1, 0.1)]:
            if mu == 0.0:
                got = stack_no_posture(jacs, rates, rate_p, active[:6], mu, mu_p)
                ref = rh.solve(_numpy_levels(jacs, rates, rate_p, active[:6], posture=False), mu, mu_p)
                verbatim = rh.solve_textbook(_numpy_levels(jacs, rates, rate_p, active[:6], posture=False))
                worst["textbook"] = max(worst["textbook"], np.abs(got - verbatim).max() / np.abs(verbatim).max())
                key = "recursion"
            else:
                got = stack(jacs, rates, rate_p, active, mu, mu_p)
                ref = rh.solve(_numpy_levels(jacs, rates, rate_p, active), mu, mu_p)
                key = "posture"
            worst[key] = max(worst[key], np.abs(got - ref).max() / max(1.0, np.abs(ref).max()))
    print("relative differences to numpy:", {k: f"{v:.1e}" for k, v in worst.items()})
    assert max(worst.values()) < 1e-9


def test_inactive_levels_drop_out_exactly(stack):
    """An activation of 0 gives the same dq as the stack built without that level."""
    rng = np.random.default_rng(1)
    for drop in range(6):
        jacs, rates, rate_p = _random_problem(rng)
        active = np.ones(7)
        active[drop] = 0.0
        got = stack(jacs, rates, rate_p, active, 1e-2, 1e-5)
        # the same stack with that level's Jacobian replaced by garbage: nothing of it may leak
        jacs_garbage = [j if i != drop else 1e6 * rng.normal(size=j.shape) * (j != 0) for i, j in enumerate(jacs)]
        rates_garbage = [r if i != drop else 1e6 * rng.normal(size=r.shape) for i, r in enumerate(rates)]
        again = stack(jacs_garbage, rates_garbage, rate_p, active, 1e-2, 1e-5)
        ref = rh.solve(_numpy_levels(jacs, rates, rate_p, active), 1e-2, 1e-5)
        assert np.array_equal(got, again)
        np.testing.assert_allclose(got, ref, atol=1e-9 * max(1.0, np.abs(ref).max()))
    # all inactive: no motion
    assert not stack(jacs, rates, rate_p, np.zeros(7), 1e-2, 1e-5).any()


def test_damping_bounds_dq_near_a_singularity(stack_no_posture):
    """A level whose two rows become parallel: undamped |dq| grows as 1/sigma, damped it
    stays below |r| / (2 mu); the damping also caps what the level gets to sigma^2 / (sigma^2 + mu^2)."""
    rng = np.random.default_rng(2)
    jacs, rates, rate_p = _random_problem(rng)
    active = np.zeros(6)
    active[0] = 1.0
    base = jacs[0].copy()
    rows = []
    for sigma in (1e-1, 1e-2, 1e-3, 1e-4, 1e-6):
        jac = base.copy()
        jac[1] = jac[0] + sigma * rng.normal(size=NV) * (base[0] != 0)
        jacs[0] = jac
        r = rates[0]
        undamped = stack_no_posture(jacs, rates, rate_p, active, 0.0, 0.0)
        for mu in (1e-3, 1e-2, 1e-1):
            damped = stack_no_posture(jacs, rates, rate_p, active, mu, 1e-5)
            assert np.isfinite(damped).all()
            assert np.linalg.norm(damped) <= np.linalg.norm(r) / (2 * mu) * (1 + 1e-9)
            rows.append((sigma, mu, np.linalg.norm(undamped), np.linalg.norm(damped),
                         np.linalg.norm(jac @ damped - r) / np.linalg.norm(r)))
    print("\n sigma_min    mu     |dq| undamped  |dq| damped  task residual")
    for row in rows:
        print(f" {row[0]:8.0e} {row[1]:6.0e} {row[2]:14.3e} {row[3]:12.3e} {row[4]:12.2e}")
    assert rows[-1][2] > 1e4 * rows[0][2] / 10    # undamped blows up as 1/sigma


def test_conflicting_levels_stay_bounded_and_keep_priority(stack_no_posture):
    """Level 2 asks the opposite of level 1 on the same rows: dq stays finite and the higher
    level keeps what it gets alone, up to a leak of about (mu_P / mu)^2."""
    rng = np.random.default_rng(3)
    jacs, rates, rate_p = _random_problem(rng)
    jacs[1] = jacs[0].copy()
    rates[1] = -rates[0]
    active = np.array([1, 1, 0, 0, 0, 0.0])
    alone = stack_no_posture(jacs, rates, rate_p, np.array([1, 0, 0, 0, 0, 0.0]), 1e-2, 1e-5)
    print()
    for mu_p in (1e-6, 1e-5, 1e-4, 1e-3):
        both = stack_no_posture(jacs, rates, rate_p, active, 1e-2, mu_p)
        assert np.isfinite(both).all()
        leak = np.abs(jacs[0] @ (both - alone)).max() / np.abs(rates[0]).max()
        print(f" conflict, mu = 1e-2, mu_P = {mu_p:.0e}: level 1 disturbed by {leak:.1e} of its rate")
        assert leak < 3 * (mu_p / 1e-2) ** 2 + 1e-12
        assert np.linalg.norm(both) < 1e3 * np.linalg.norm(alone)


# --- the inertia-weighted pseudo-inverse (eq. 12-14) ----------------------------------------------

@pytest.fixture(scope="module")
def talos_inertia():
    robot = symbolic.talos()
    mass = cs.Function("M", [robot.q], [robot.mass_matrix()])
    hand = cs.Function("J", [robot.q], [cs.densify(robot.frame_jacobian("right_hand"))])
    q = random_configurations(talos.model(), 1, seed=4)[0]
    return np.array(mass(q)), np.array(hand(q)), q


def test_tree_factorization_solves_with_the_mass_matrix(talos_inertia):
    mass_num, _, q = talos_inertia
    robot = symbolic.talos()
    parents = inertia.velocity_parents(robot.tree)
    assert parents[:6] == [-1, 0, 1, 2, 3, 4]
    b = cs.SX.sym("b", NV, 3)
    fac = inertia.factor(robot.mass_matrix(), parents)
    solve = cs.Function("s", [robot.q, b], [fac.solve(b)])
    rhs = np.random.default_rng(5).normal(size=(NV, 3))
    full = pin.crba(talos.model(), talos.model().createData(), q)
    full = np.triu(full) + np.triu(full, 1).T
    np.testing.assert_allclose(mass_num, full, atol=1e-12)
    np.testing.assert_allclose(np.array(solve(q, rhs)), np.linalg.solve(full, rhs), rtol=1e-10, atol=1e-12)


def test_weighted_pseudo_inverse_is_eq_12_and_minimizes_the_kinetic_norm(talos_inertia):
    mass, jac, _ = talos_inertia
    stack = Stack(posture=False, weighted=(4,))
    rng = np.random.default_rng(6)
    jacs, rates, rate_p = _random_problem(rng)
    jacs[4] = np.zeros((6, NV))
    jacs[4][:, SUPPORTS[4]] = jac[:, SUPPORTS[4]]           # the right hand's Jacobian (on level 5's support)
    active = np.array([0, 0, 0, 0, 1, 0.0])
    dq = stack(jacs, rates, rate_p, active, 0.0, 0.0, mass)
    jsharp = rh.weighted_pinv(jacs[4], mass)
    np.testing.assert_allclose(dq, jsharp @ rates[4], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(jacs[4] @ jsharp, np.eye(6), atol=1e-10)         # a generalized inverse
    # eq. 12 is the solution of least kinetic-energy norm dq^T A dq among those with J dq = de*
    null = np.linalg.svd(jacs[4])[2][6:].T
    for _ in range(20):
        other = dq + null @ rng.normal(size=null.shape[1]) * 1e-2
        assert other @ mass @ other > dq @ mass @ dq


def test_weighted_task_gives_the_apparent_dynamics_of_eq_14(talos_inertia):
    """With W = A and the virtual mass M = Lambda = (J A^-1 J^T)^-1, eq. 13 becomes
    A qdd = J^T f - B_q qd with B_q = J^T B J (eq. 14)."""
    mass, jac, _ = talos_inertia
    stack = Stack(posture=False, weighted=(4,))
    rng = np.random.default_rng(7)
    jacs, rates, rate_p = _random_problem(rng)
    jacs[4] = np.zeros((6, NV))
    jacs[4][:, SUPPORTS[4]] = jac[:, SUPPORTS[4]]
    j = jacs[4]
    active = np.array([0, 0, 0, 0, 1, 0.0])
    lam = np.linalg.inv(j @ np.linalg.solve(mass, j.T))            # apparent inertia of the hand
    b = rng.normal(size=(6, 6))
    damping_b = b @ b.T + np.eye(6)
    f = rng.normal(size=6) * 10.0                                   # wrench at the hand [N, N m]
    r_dot = rng.normal(size=6) * 0.1                                # hand twist (admittance state)
    r_ddot = np.linalg.solve(lam, f - damping_b @ r_dot)           # eq. 11 with M = Lambda
    qd = stack(jacs, [*rates[:4], r_dot, rates[5]], rate_p, active, 0.0, 0.0, mass)
    qdd = stack(jacs, [*rates[:4], r_ddot, rates[5]], rate_p, active, 0.0, 0.0, mass)   # eq. 13 (J-dot neglected)
    np.testing.assert_allclose(j @ qd, r_dot, atol=1e-12)
    lhs = mass @ qdd
    rhs = j.T @ f - (j.T @ damping_b @ j) @ qd
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * np.abs(rhs).max())


def test_a_weighted_lower_level_keeps_the_priority_of_the_higher_ones(talos_inertia):
    mass, _, _ = talos_inertia
    stack = Stack(posture=True, weighted=(4, 5))
    rng = np.random.default_rng(8)
    worst, worst_ref = 0.0, 0.0
    for _ in range(10):
        jacs, rates, rate_p = _random_problem(rng)
        full = stack(jacs, rates, rate_p, np.ones(7), 1e-2, 0.0, mass)
        upper = stack(jacs, rates, rate_p, np.array([1, 1, 1, 1, 0, 0, 0.0]), 1e-2, 0.0, mass)
        for i in range(4):
            worst = max(worst, np.abs(jacs[i] @ (full - upper)).max())
        ref = rh.solve(_numpy_levels(jacs, rates, rate_p, np.ones(7), weighted=(4, 5)), 1e-2, 0.0, mass)
        worst_ref = max(worst_ref, np.abs(full - ref).max() / max(1.0, np.abs(ref).max()))
    assert worst < 1e-9 and worst_ref < 1e-9


def test_rejects_malformed_stacks():
    j = cs.SX.sym("J", 2, 5)
    with pytest.raises(ValueError, match="empty"):
        hierarchy.solve([], 0.0, 0.0)
    with pytest.raises(ValueError, match="rate of size"):
        hierarchy.Level(j, cs.SX.sym("r", 3))
    with pytest.raises(ValueError, match="inertia"):
        hierarchy.solve([hierarchy.Level(j, cs.SX.sym("r", 2), weighting="inertia")], 0.0, 0.0)
    with pytest.raises(ValueError, match="weighting"):
        hierarchy.Level(j, cs.SX.sym("r", 2), weighting="kinetic")
