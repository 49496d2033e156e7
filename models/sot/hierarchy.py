"""The prioritized resolution of paper 000, eq. 8-9 (Siciliano and Slotine), over casadi SX.

The recursion, level i = 1..p with Jacobian J_i [m_i x nv] and desired task rate
de*_i [m_i] (eq. 3, 4):

    dq_i = dq_{i-1} + P_{i-1} J_i^T (J_i P_{i-1} J_i^T + mu^2 I)^-1 (de*_i - J_i dq_{i-1})      (eq. 8)
    P_i  = P_{i-1} - P_{i-1} J_i^T (J_i P_{i-1} J_i^T + mu_P^2 I)^-1 J_i P_{i-1}                 (eq. 9)

with dq_0 = 0 and P_0 = I. For an exact projector P (symmetric, idempotent),
``P J^T (J P J^T)^-1 = (J P)^+`` whenever J P has full row rank, so with
``mu = mu_P = 0`` these are eq. 8-9 verbatim. The two dampings:

* ``damping`` mu [same unit as J's singular values, mixed] regularizes each
  level's own solution: the damped pseudo-inverse (J P)^T ((J P)(J P)^T + mu^2 I)^-1.
  It bounds |dq| by |de* - J dq| / (2 mu) when the level is singular or in
  conflict with a higher one, and it never disturbs the higher levels: the
  correction lies in the range of P_{i-1}.
* ``projector_damping`` mu_P regularizes eq. 9. The recursion then gives exactly
  the damped projector of the augmented Jacobian, P_i = I - J^T (J J^T + mu_P^2 I)^-1 J
  with J = (J_1; ...; J_i) (block matrix inversion), so P_i stays symmetric with
  eigenvalues in (0, 1] and never blows up; a lower level leaks into a higher one
  by about (mu_P / sigma)^2 relative, sigma the smallest singular value of the
  higher levels (and (mu_P / mu)^2 where they conflict). mu_P = 0 gives exact
  priority but needs every level but the last to have full row rank: two
  conflicting levels, or a joint-limit task with some rows inactive (zero rows),
  then divide by zero. Keep mu_P above the rounding of J J^T (1e-7 or more).

How it is computed (the structure the generated C keeps): P is never formed.
The recursion on the m_i x m_i blocks ``J_i P_{j-1} J_j^T`` is the block
Cholesky factorization of the regularized Gram matrix ``J J^T + mu_P^2 I`` of
all the stacked rows: ``C_ij = (J_i J_j^T - sum_{l<j} C_il C_jl^T) L_jj^-T``,
``Z_i = J_i P_{i-1} J_i^T = J_i J_i^T - sum_j C_ij C_ij^T`` and
``L_ii L_ii^T = Z_i + mu_P^2 I``. Writing each level's correction as
``P_{i-1} J_i^T y_i = U_i w_i`` with ``w_i = L_ii^T y_i`` and ``U = J^T L^-T``,
``J_i dq_{i-1} = sum_{j<i} C_ij w_j`` and finally ``dq = J^T (L^-T w)``: a few
small solves per level plus one sweep over the sparse Jacobians, O(K^2 + K nnz(J))
for K stacked rows, instead of the O(K nv^2) of explicit projectors.

Two variants:

* A last level whose Jacobian is a constant selection S of velocity indices
  (the posture task, 32 rows) minimizes |S dq - r|^2 + mu^2 |dq|^2 with the rows
  above as the penalty (1 + mu^2) |J dq|^2 / mu_P^2 -- the constraint J dq = 0
  of the exact projector, softened like the projectors; for mu_P -> 0 it is eq. 8
  with the exact P. Woodbury twice turns its 32 x 32 system into a u x u one
  (u = 6, the free flyer's columns), using the factor the levels above built.
* A level marked ``weighting="inertia"`` uses the pseudo-inverse weighted by the
  joint-space inertia M(q) (paper 000 eq. 12-14): ``N J^T (J N J^T + mu^2 I)^-1``
  with ``N = P M^-1 P`` (the correction stays in the range of P, so the priority
  is kept; on the top level N = M^-1 and this is eq. 12 with W = M). The
  projector for the levels below stays the Euclidean one.

Activations: a level with activation 0 has its rows (Jacobian and rate) zeroed;
its diagonal blocks get +1 on the diagonal so that every division stays finite,
and all its contributions are exact zeros: the result equals the stack without it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as cs

from . import linalg as la
from .inertia import TreeFactor

IDENTITY = "identity"
INERTIA = "inertia"
WEIGHTINGS = (IDENTITY, INERTIA)


@dataclass(frozen=True)
class Level:
    """One priority level: the stacked rows of one task."""

    jacobian: cs.SX
    """J [m x nv], rows with respect to the velocity v (pinocchio's convention)"""
    rate: cs.SX
    """desired task rate de* [m] (eq. 3: -lambda e, plus any feed-forward)"""
    active: cs.SX | float = 1.0
    """1.0: in the stack, 0.0: dropped (any value > 0.5 counts as 1)"""
    weighting: str = IDENTITY
    selection: tuple[int, ...] | None = None
    """velocity indices, when J is the constant selection of those rows of I (posture)"""
    damping: cs.SX | float | None = None
    """this level's own damping mu_i, instead of the stack's"""

    def __post_init__(self) -> None:
        if self.weighting not in WEIGHTINGS:
            raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {self.weighting!r}")
        if self.jacobian.size1() != self.rate.size1():
            raise ValueError(f"a level has {self.jacobian.size1()} Jacobian rows but a rate of size "
                             f"{self.rate.size1()}")

    @property
    def size(self) -> int:
        return self.jacobian.size1()


@dataclass(frozen=True)
class Solution:
    dq: cs.SX
    """joint velocity [nv] realizing the stack"""
    schur: tuple[cs.SX | None, ...]
    """per level, Z_i = J_i P_{i-1} J_i^T (its smallest eigenvalue says how feasible level i is);
    None for a last selection level (not formed)"""


class _Block:
    """The quantities of one level of the block Cholesky factorization."""

    def __init__(self, jac: cs.SX, rate: cs.SX, flag: cs.SX, level: Level):
        self.level = level
        self.jac = jac
        self.rate = rate
        self.flag = flag
        self.m = jac.size1()
        self.cross: list[cs.SX] = []      # C_ij, j < i
        self.low: cs.SX | None = None      # L_ii
        self.inv_diag: list[cs.SX] = []
        self.w = cs.SX(self.m, 1)
        self.grams: list[cs.SX] = []      # J_i J_j^T, j < i
        self.schur: cs.SX | None = None    # Z_i = J_i P_{i-1} J_i^T
        self.a_last: cs.SX | None = None   # the last level's coefficient (no factor needed)
        self.gram_self: cs.SX | None = None


def _flag(active) -> cs.SX:
    if isinstance(active, (int, float)):
        return cs.SX(1.0 if active > 0.5 else 0.0)
    return cs.if_else(active > 0.5, 1.0, 0.0)


def solve(levels: Sequence[Level], damping, projector_damping, inertia: TreeFactor | None = None) -> Solution:
    """dq of the stack ``levels`` (highest priority first); see the module docstring.

    :param damping: mu [SX or float], damping of each level's own solution (a level's own
        ``Level.damping`` replaces it for that level).
    :param projector_damping: mu_P [SX or float], damping of the projectors.
    :param inertia: the factorized joint-space inertia, needed by ``weighting="inertia"`` levels.
    """
    if not levels:
        raise ValueError("the stack is empty: give at least one level")
    nv = levels[0].jacobian.size2()
    for lv in levels:
        if lv.jacobian.size2() != nv:
            raise ValueError(f"a level's Jacobian has {lv.jacobian.size2()} columns, the first one {nv}")
        if lv.weighting == INERTIA and inertia is None:
            raise ValueError("a level uses the inertia-weighted pseudo-inverse: pass inertia=factor(M)")
    mu2_all = damping * damping
    muP2 = projector_damping * projector_damping

    last = levels[-1]
    selection_last = last.selection is not None and last.weighting == IDENTITY and len(levels) > 1
    regular = list(levels[:-1]) if selection_last else list(levels)

    blocks: list[_Block] = []
    explicit = cs.SX(nv, 1)            # d: the corrections of inertia-weighted levels, as velocities
    for idx, lv in enumerate(regular):
        mu2 = mu2_all if lv.damping is None else lv.damping * lv.damping
        flag = _flag(lv.active)
        blk = _Block(flag * lv.jacobian, flag * lv.rate, flag, lv)
        off = 1 - flag                 # keeps a dropped level's blocks invertible
        # block row i of the Cholesky factor of J J^T + mu_P^2 I
        for j, prev in enumerate(blocks):
            acc = la.gram(blk.jac, prev.jac)
            blk.grams.append(acc)
            for k in range(j):
                acc = acc - cs.mtimes(blk.cross[k], prev.cross[k].T)
            blk.cross.append(la.forward(prev.low, prev.inv_diag, acc.T).T)
        blk.gram_self = la.gram(blk.jac)
        schur = blk.gram_self
        for c in blk.cross:
            schur = schur - la.gram(c)
        blk.schur = schur
        is_last = idx == len(regular) - 1 and not selection_last
        if not is_last:
            blk.low, blk.inv_diag = la.cholesky(la.add_diagonal(schur, muP2 + off))
        # the level's own rate, minus what the levels above already produce on it
        residual = blk.rate - cs.mtimes(blk.jac, explicit)
        for c, prev in zip(blk.cross, blocks):
            residual = residual - cs.mtimes(c, prev.w)
        if lv.weighting == IDENTITY:
            y = la.spd_solve(la.add_diagonal(schur, mu2 + off), residual)
            if is_last:
                blk.a_last = y                 # a_p = L_pp^-T w_p = y_p: no factor needed
            else:
                blk.w = cs.mtimes(blk.low.T, y)
        else:
            correction = _weighted_correction(blk, blocks, inertia, mu2 + off, residual)
            explicit = explicit + correction
            if is_last:
                blk.a_last = cs.SX(blk.m, 1)
        blocks.append(blk)

    dq = _back_substitute(blocks, nv) + explicit
    schurs = [b.schur for b in blocks]
    if selection_last:
        flag = _flag(last.active)
        residual = flag * (last.rate - dq[list(last.selection)])
        mu2 = mu2_all if last.damping is None else last.damping * last.damping
        dq = dq + _selection_step(blocks, last.selection, residual, flag, nv, mu2)
        schurs.append(None)
    return Solution(dq, tuple(schurs))


def _back_substitute(blocks: list[_Block], nv: int) -> cs.SX:
    """dq = J^T a with L^T a = w (block back-substitution)."""
    coeffs: list[cs.SX | None] = [None] * len(blocks)
    for i in reversed(range(len(blocks))):
        blk = blocks[i]
        if blk.a_last is not None:
            coeffs[i] = blk.a_last
            continue
        acc = blk.w
        for q in range(i + 1, len(blocks)):
            acc = acc - cs.mtimes(blocks[q].cross[i].T, coeffs[q])
        coeffs[i] = la.backward(blk.low, blk.inv_diag, acc)
    dq = cs.SX(nv, 1)
    for blk, a in zip(blocks, coeffs):
        dq = dq + cs.mtimes(blk.jac.T, a)
    return dq


def _apply_gram_inverse(blocks: list[_Block], b: cs.SX) -> cs.SX:
    """(J J^T + Delta)^-1 b = L^-T L^-1 b over the stacked rows of ``blocks`` (b: K x c)."""
    return _backward_blocks(blocks, _forward_blocks(blocks, b))


def _project(blocks: list[_Block], vec: cs.SX) -> cs.SX:
    """P vec with P = I - J^T (J J^T + Delta)^-1 J over the rows of ``blocks``."""
    if not blocks:
        return vec
    jac = cs.vertcat(*[b.jac for b in blocks])
    return vec - cs.mtimes(jac.T, _apply_gram_inverse(blocks, cs.mtimes(jac, vec)))


def _weighted_correction(blk: _Block, above: list[_Block], inertia: TreeFactor, diag, residual) -> cs.SX:
    """N J^T (J N J^T + mu^2 I)^-1 r with N = P M^-1 P (eq. 12 restricted to the null space above)."""
    # P J^T = J^T - J_<^T L^-T C^T
    pjt = blk.jac.T
    if above:
        jac_above = cs.vertcat(*[b.jac for b in above])
        cross = cs.horzcat(*blk.cross)                       # m x K
        coeff = _backward_blocks(above, cross.T)             # L^-T C^T
        pjt = pjt - cs.mtimes(jac_above.T, coeff)
    minv_pjt = inertia.solve(pjt)                            # M^-1 P J^T
    n_jt = _project(above, minv_pjt)                         # P M^-1 P J^T
    weighted = la.gram(pjt.T, minv_pjt.T)                    # J P M^-1 P J^T (symmetric)
    return cs.mtimes(n_jt, la.spd_solve(la.add_diagonal(weighted, diag), residual))


def _backward_blocks(blocks: list[_Block], b: cs.SX) -> cs.SX:
    """L^-T b over the stacked rows of ``blocks``."""
    sizes = [blk.m for blk in blocks]
    parts, off = [], 0
    for s in sizes:
        parts.append(b[off:off + s, :])
        off += s
    x: list[cs.SX | None] = [None] * len(blocks)
    for i in reversed(range(len(blocks))):
        acc = parts[i]
        for q in range(i + 1, len(blocks)):
            acc = acc - cs.mtimes(blocks[q].cross[i].T, x[q])
        x[i] = la.backward(blocks[i].low, blocks[i].inv_diag, acc)
    return cs.vertcat(*x)


def _selection_step(blocks: list[_Block], selection: tuple[int, ...], residual: cs.SX, flag: cs.SX,
                    nv: int, mu2) -> cs.SX:
    """The last level when J = S selects velocity indices (posture), r its residual.

    dq minimizes |S dq - r|^2 + mu^2 |dq|^2 + c |J dq|^2_{Delta^-1} (c = 1 + mu^2, J the K
    stacked rows above, Delta their projector regularization): for mu_P -> 0 the penalty is
    the constraint J dq = 0 and dq = P S^T (S P S^T + mu^2 I)^-1 r, eq. 8 with the exact P.
    Woodbury twice on the normal equations, with F = J J^T + Delta = L L^T (the factor the
    levels above built) and W = L^-1 J_u (J_u: the K x u unselected columns, u = 6 for the
    posture), leaves a u x u system:

        g = L^-1 J_s r,  t = (mu^2 I + W^T W)^-1 W^T g,  nu = L^-T (g - W t),
        dq_s = (r - J_s^T nu) / c,  dq_u = -t.
    """
    sel = list(selection)
    chosen = set(sel)
    unsel = [k for k in range(nv) if k not in chosen]
    c = 1 + mu2
    step = cs.SX(nv, 1)
    if not blocks:
        step[sel] = residual / c
        return step
    jac = cs.vertcat(*[b.jac for b in blocks])
    j_sel, j_uns = jac[:, sel], jac[:, unsel]
    w = _forward_blocks(blocks, j_uns)
    g = _forward_blocks(blocks, cs.mtimes(j_sel, residual))
    t = la.spd_solve(la.add_diagonal(la.gram(w.T), mu2 + (1 - flag)), cs.mtimes(w.T, g))
    nu = _backward_blocks(blocks, g - cs.mtimes(w, t))
    step[sel] = (residual - cs.mtimes(j_sel.T, nu)) / c
    step[unsel] = -t
    return step


def _forward_blocks(blocks: list[_Block], b: cs.SX) -> cs.SX:
    """L^-1 b over the stacked rows of ``blocks`` (b: K x c)."""
    parts, off = [], 0
    for blk in blocks:
        parts.append(b[off:off + blk.m, :])
        off += blk.m
    z: list[cs.SX] = []
    for i, blk in enumerate(blocks):
        acc = parts[i]
        for j in range(i):
            acc = acc - cs.mtimes(blk.cross[j], z[j])
        z.append(la.forward(blk.low, blk.inv_diag, acc))
    return cs.vertcat(*z)
