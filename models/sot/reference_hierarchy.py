"""Plain numpy implementation of the hierarchy (paper 000 eq. 8-9, 12-14): the test reference.

Everything is written the obvious way, with explicit nv x nv projectors; it
shares no code with :mod:`cosot.models.sot.hierarchy`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class NumpyLevel:
    jacobian: np.ndarray
    """J [m x nv]"""
    rate: np.ndarray
    """de* [m]"""
    active: bool = True
    weighting: str = "identity"
    """"identity" or "inertia" (uses the ``inertia`` matrix given to :func:`solve`)"""
    selection: tuple[int, ...] | None = None
    """velocity indices when J selects them (posture); matters for the last level only"""
    damping: float | None = None
    """this level's own mu, instead of the stack's"""


def damped_pinv(a: np.ndarray, damping: float) -> np.ndarray:
    """A^T (A A^T + mu^2 I)^-1, the damped (Levenberg-Marquardt) pseudo-inverse; the
    Moore-Penrose pseudo-inverse of a full-row-rank A for mu = 0."""
    m = a.shape[0]
    return a.T @ np.linalg.solve(a @ a.T + damping ** 2 * np.eye(m), np.eye(m))


def weighted_pinv(jac: np.ndarray, weight: np.ndarray, damping: float = 0.0) -> np.ndarray:
    """W^-1 J^T (J W^-1 J^T + mu^2 I)^-1 (paper 000 eq. 12 for mu = 0)."""
    winv_jt = np.linalg.solve(weight, jac.T)
    return winv_jt @ np.linalg.inv(jac @ winv_jt + damping ** 2 * np.eye(jac.shape[0]))


def solve(levels: Sequence[NumpyLevel], damping: float = 0.0, projector_damping: float = 0.0,
          inertia: np.ndarray | None = None) -> np.ndarray:
    """dq of a stack by the recursion of eq. 8-9 with explicit projectors.

    dq_i = dq_{i-1} + N J_i^T (J_i N J_i^T + mu^2 I)^-1 (de*_i - J_i dq_{i-1}),
    with N = P_{i-1} (identity weighting) or P_{i-1} M^-1 P_{i-1} (inertia), and
    P_i = P_{i-1} - P_{i-1} J_i^T (J_i P_{i-1} J_i^T + mu_P^2 I)^-1 J_i P_{i-1}.
    Inactive levels are skipped.

    A last level that selects velocity indices (posture) solves
    min |S dq - r|^2 + mu^2 |dq|^2 + (1 + mu^2) |J dq|^2 / mu_P^2 over the rows J of
    the active levels above (the soft form of the constraint J dq = 0 that the exact
    projector expresses), by SVD; for mu_P = 0 it is the recursion's last step with the
    exact projector P = Z Z^T, Z an orthonormal basis of the null space (SVD) -- the
    explicit P of the recursion loses digits there, as S P S^T + mu^2 I has condition 1/mu^2.
    The soft problem's penalty rows weigh 1/mu_P: expect about 1e-16 / mu_P relative accuracy.
    """
    nv = levels[0].jacobian.shape[1]
    dq = np.zeros(nv)
    proj = np.eye(nv)
    above = []
    stack_damping = damping
    for idx, lv in enumerate(levels):
        if not lv.active:
            continue
        damping = stack_damping if lv.damping is None else lv.damping
        last = idx == len(levels) - 1
        if last and lv.selection is not None and above:
            jac = np.vstack(above)
            sel = np.zeros((len(lv.selection), nv))
            sel[np.arange(len(lv.selection)), list(lv.selection)] = 1.0
            residual = lv.rate - sel @ dq
            if projector_damping > 0:
                # the least-squares problem itself (SVD), not its normal equations
                stacked = np.vstack([sel, damping * np.eye(nv),
                                     np.sqrt(1 + damping ** 2) / projector_damping * jac])
                target = np.concatenate([residual, np.zeros(nv + jac.shape[0])])
                return dq + np.linalg.lstsq(stacked, target, rcond=None)[0]
            # P = Z Z^T with Z an orthonormal basis of the null space of the rows above (SVD):
            # P S^T (S P S^T + mu^2 I)^-1 r = Z (A^T A + mu^2 I)^-1 A^T r, A = S Z
            _, sing, vt = np.linalg.svd(jac)
            rank = int(np.sum(sing > sing[0] * 1e-12))
            basis = vt[rank:].T
            a = sel @ basis
            return dq + basis @ np.linalg.solve(a.T @ a + damping ** 2 * np.eye(a.shape[1]), a.T @ residual)
        above.append(lv.jacobian)
        jac, m = lv.jacobian, lv.jacobian.shape[0]
        if lv.weighting == "inertia":
            metric = proj @ np.linalg.solve(inertia, proj)
        else:
            metric = proj
        njt = metric @ jac.T
        dq = dq + njt @ np.linalg.solve(jac @ njt + damping ** 2 * np.eye(m), lv.rate - jac @ dq)
        pjt = proj @ jac.T
        proj = proj - pjt @ np.linalg.solve(jac @ pjt + projector_damping ** 2 * np.eye(m), pjt.T)
    return dq


def solve_textbook(levels: Sequence[NumpyLevel], rcond: float = 1e-10) -> np.ndarray:
    """Eq. 8-9 verbatim with Moore-Penrose pseudo-inverses (SVD, numpy.linalg.pinv):
    dq_i = dq_{i-1} + (J_i P_{i-1})^+ (de*_i - J_i dq_{i-1}),  P_i = P_{i-1} - (J_i P_{i-1})^+ J_i P_{i-1}."""
    nv = levels[0].jacobian.shape[1]
    dq = np.zeros(nv)
    proj = np.eye(nv)
    for lv in levels:
        if not lv.active:
            continue
        a = lv.jacobian @ proj
        a_pinv = np.linalg.pinv(a, rcond=rcond)
        dq = dq + a_pinv @ (lv.rate - lv.jacobian @ dq)
        proj = proj - a_pinv @ a
    return dq
