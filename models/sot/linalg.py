"""Small dense linear algebra on casadi SX, written out so that generated C holds
only the arithmetic needed (no pivoting, no loops, structural zeros kept).

Matrices are SX; the helpers work on any size but are meant for the m x m
blocks of the hierarchy (m <= 6 for frames) and the K x K systems of one solve.
"""

from __future__ import annotations

import casadi as cs


def gram(a: cs.SX, b: cs.SX | None = None) -> cs.SX:
    """``a b^T``; for ``b is None`` the symmetric ``a a^T``, each off-diagonal entry computed once."""
    if b is not None:
        return cs.mtimes(a, b.T)
    m = a.size1()
    out = cs.SX(m, m)
    rows = [a[i, :] for i in range(m)]
    for i in range(m):
        for j in range(i + 1):
            prod = cs.mtimes(rows[i], rows[j].T)
            if not prod.is_zero():
                out[i, j] = prod
                if i != j:
                    out[j, i] = prod
    return out


def cholesky(a: cs.SX) -> tuple[cs.SX, list[cs.SX]]:
    """Lower-triangular ``L`` with ``L L^T = a`` (a symmetric positive definite), and the
    reciprocals of its diagonal (reused by the triangular solves)."""
    m = a.size1()
    low = cs.SX(m, m)
    inv_diag: list[cs.SX] = []
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            if not low[j, k].is_zero():
                s = s - low[j, k] * low[j, k]
        d = cs.sqrt(s)
        low[j, j] = d
        inv_diag.append(1 / d)
        for i in range(j + 1, m):
            acc = a[i, j]
            for k in range(j):
                if not (low[i, k].is_zero() or low[j, k].is_zero()):
                    acc = acc - low[i, k] * low[j, k]
            if not acc.is_zero():
                low[i, j] = acc * inv_diag[j]
    return low, inv_diag


def lower_inverse(low: cs.SX, inv_diag: list[cs.SX]) -> cs.SX:
    """``L^-1`` of a lower-triangular L (forward substitution on the identity)."""
    m = low.size1()
    inv = cs.SX(m, m)
    for j in range(m):
        inv[j, j] = inv_diag[j]
        for i in range(j + 1, m):
            acc = cs.SX(0)
            for k in range(j, i):
                if not (low[i, k].is_zero() or inv[k, j].is_zero()):
                    acc = acc - low[i, k] * inv[k, j]
            if not acc.is_zero():
                inv[i, j] = acc * inv_diag[i]
    return inv


def forward(low: cs.SX, inv_diag: list[cs.SX], b: cs.SX) -> cs.SX:
    """Solve ``L x = b`` (b a matrix or vector)."""
    m = low.size1()
    rows = []
    for i in range(m):
        acc = b[i, :]
        for k in range(i):
            if not low[i, k].is_zero():
                acc = acc - low[i, k] * rows[k]
        rows.append(acc * inv_diag[i])
    return cs.vertcat(*rows) if rows else cs.SX(0, b.size2())


def backward(low: cs.SX, inv_diag: list[cs.SX], b: cs.SX) -> cs.SX:
    """Solve ``L^T x = b``."""
    m = low.size1()
    rows: list[cs.SX | None] = [None] * m
    for i in reversed(range(m)):
        acc = b[i, :]
        for k in range(i + 1, m):
            if not low[k, i].is_zero():
                acc = acc - low[k, i] * rows[k]
        rows[i] = acc * inv_diag[i]
    return cs.vertcat(*rows) if rows else cs.SX(0, b.size2())


def spd_solve(a: cs.SX, b: cs.SX) -> cs.SX:
    """``a^-1 b`` for a symmetric positive definite a, by Cholesky."""
    low, inv_diag = cholesky(a)
    return backward(low, inv_diag, forward(low, inv_diag, b))


def add_diagonal(a: cs.SX, diag) -> cs.SX:
    """``a + diag(d)`` for a scalar or a list of per-row SX values."""
    m = a.size1()
    out = cs.SX(a)
    for i in range(m):
        out[i, i] = a[i, i] + (diag[i] if isinstance(diag, (list, tuple)) else diag)
    return out
