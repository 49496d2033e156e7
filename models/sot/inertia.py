"""Solves with the joint-space inertia M(q) that exploit the kinematic tree.

Featherstone's L^T D L factorization (Rigid Body Dynamics Algorithms, 6.5):
M[i, j] is structurally zero unless one of the two velocity indices is an
ancestor of the other, and processing the indices from the leaves up keeps
that pattern (no fill-in). A solve is then two sweeps along the ancestor
chains, so ``M^-1 B`` costs about ``nnz(L)`` per column instead of the
``n^3`` of a dense inverse -- what the inertia-weighted pseudo-inverse of
paper 000 (eq. 12-14) needs in :mod:`cosot.models.sot.hierarchy`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from ..robot.tree import FREE_FLYER, Tree


def velocity_parents(tree: Tree) -> list[int]:
    """For each velocity index, the index of its parent in the tree (-1 for the root).

    The six free-flyer indices form a chain (the 6x6 base block is dense); a
    revolute joint's parent is the last index of its parent joint.
    """
    parents = [-1] * tree.nv
    last = {0: -1}   # joint id -> its last velocity index
    for j in tree.joints:
        width = 6 if j.kind == FREE_FLYER else 1
        parents[j.idx_v] = last[j.parent]
        for k in range(1, width):
            parents[j.idx_v + k] = j.idx_v + k - 1
        last[j.index] = j.idx_v + width - 1
    return parents


def _chain(parents: list[int], i: int) -> list[int]:
    out = []
    i = parents[i]
    while i != -1:
        out.append(i)
        i = parents[i]
    return out


@dataclass(frozen=True)
class TreeFactor:
    """M = L^T D L with L unit lower triangular (entries below the diagonal on ancestor pairs)."""

    parents: list[int]
    lower: dict[tuple[int, int], cs.SX]
    """(i, j) -> L[i, j] for j an ancestor of i"""
    diag: list[cs.SX]

    def solve(self, b: cs.SX) -> cs.SX:
        """``M^-1 b`` for a matrix or vector b with nv rows."""
        n = len(self.parents)
        rows = [b[i, :] for i in range(n)]
        # L^T z = b, leaves first
        for i in reversed(range(n)):
            for j in _chain(self.parents, i):
                rows[j] = rows[j] - self.lower[i, j] * rows[i]
        rows = [rows[i] / self.diag[i] for i in range(n)]
        # L x = z, root first
        for i in range(n):
            for j in _chain(self.parents, i):
                rows[i] = rows[i] - self.lower[i, j] * rows[j]
        return cs.vertcat(*rows)


def factor(mass: cs.SX, parents: list[int]) -> TreeFactor:
    """L^T D L factorization of the joint-space inertia ``mass`` [nv x nv] (symmetric positive definite)."""
    n = len(parents)
    work = {(i, j): mass[i, j] for i in range(n) for j in [i, *_chain(parents, i)]}
    diag: list[cs.SX] = [cs.SX(0)] * n
    for k in reversed(range(n)):
        diag[k] = work[k, k]
        ancestors = _chain(parents, k)
        for i in ancestors:
            ratio = work[k, i] / diag[k]
            # update the (ancestor) rows of i with the contribution of k
            for j in [i, *_chain(parents, i)]:
                work[i, j] = work[i, j] - ratio * work[k, j]
            work[k, i] = ratio
    lower = {(i, j): work[i, j] for i in range(n) for j in _chain(parents, i)}
    return TreeFactor(parents, lower, diag)
