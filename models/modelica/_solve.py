"""Solve the residual system F(w, x, u, p, t) = 0 for w = (der(x), z) symbolically.

The equations are sorted into block lower triangular form (Dulmage-Mendelsohn,
casadi ``Sparsity.btf``) over their structural incidence in w.  Each block is
solved after the blocks before it have been substituted, and must be linear in
its own unknowns: the block's Jacobian A = dF/dw_block may depend on x, u, p,
t and earlier unknowns but not on w_block, and no relation or kink (``abs``,
``min``, ``max``, ``sign``, if-conditions) may involve w_block.  Then
w_block = -A^-1 F(w_block = 0), exactly.  A model linear in w as a whole
passes trivially; an explicit chain such as ``z1 = sin(x); z2 = z1^2`` passes
block by block; an implicit nonlinear system (``y^3 + y = x``) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from ._ir import Problem


@dataclass
class Row:
    """One scalar residual equation with its source line."""

    residual: ca.SX
    file: str
    line: int
    switches: list = field(default_factory=list)


class SolveError(Exception):
    def __init__(self, problems: list[Problem]):
        super().__init__(str(problems[0]))
        self.problems = problems


def _names(expr) -> set[str]:
    return {s.name() for s in ca.symvar(expr)}


def _max_matching(incidence: list[set[int]], n: int) -> list[int | None]:
    """Row matched to each column (None when unmatched), by augmenting paths."""
    col_of_row: list[int | None] = [None] * len(incidence)
    row_of_col: list[int | None] = [None] * n

    def augment(row: int, seen: set[int]) -> bool:
        for col in incidence[row]:
            if col in seen:
                continue
            seen.add(col)
            if row_of_col[col] is None or augment(row_of_col[col], seen):
                row_of_col[col], col_of_row[row] = row, col
                return True
        return False

    for row in range(len(incidence)):
        augment(row, set())
    return row_of_col


def solve(rows: list[Row], unknowns: list[ca.SX], names: list[str]) -> list[ca.SX]:
    """Expressions for ``unknowns`` (scalar SX symbols) in terms of everything else."""
    n = len(unknowns)
    if not n:
        return []
    column = {u.name(): j for j, u in enumerate(unknowns)}
    incidence = []
    for row in rows:
        found = _names(ca.vertcat(row.residual, *row.switches))
        incidence.append({column[s] for s in found if s in column})
    row_of_col = _max_matching(incidence, n)
    unmatched = [names[j] for j in range(n) if row_of_col[j] is None]
    if unmatched:
        first = rows[0]
        raise SolveError([Problem(
            first.file, first.line,
            "the equations do not determine " + ", ".join(unmatched[:8])
            + (" ..." if len(unmatched) > 8 else ""),
            "the system is structurally singular: a missing equation or a "
            "higher-index DAE, which cosot does not reduce")])

    triplet_rows = [i for i, cols in enumerate(incidence) for _ in cols]
    triplet_cols = [j for cols in incidence for j in cols]
    sparsity = ca.Sparsity.triplet(n, n, triplet_rows, triplet_cols)
    _, rowperm, colperm, rowblock, colblock, _, _ = sparsity.btf()

    solution: list[ca.SX | None] = [None] * n
    known_syms: list[ca.SX] = []
    known_vals: list[ca.SX] = []
    for k in range(len(rowblock) - 1):
        block_rows = [rows[i] for i in rowperm[rowblock[k]:rowblock[k + 1]]]
        block_cols = list(colperm[colblock[k]:colblock[k + 1]])
        residual = ca.vertcat(*[r.residual for r in block_rows])
        switches = ca.vertcat(ca.SX(0, 1), *[s for r in block_rows for s in r.switches])
        if known_syms:
            old, new = ca.vertcat(*known_syms), ca.vertcat(*known_vals)
            residual = ca.substitute(residual, old, new)
            switches = ca.substitute(switches, old, new)
        w = ca.vertcat(*[unknowns[j] for j in block_cols])
        own = {names[j] for j in block_cols}
        own_syms = {unknowns[j].name() for j in block_cols}
        pending = {s for s in _names(residual) if s in column} - own_syms
        if pending:
            raise RuntimeError(f"block ordering failed: {sorted(pending)} not yet solved")
        jac = ca.jacobian(residual, w)
        if (_names(switches) | _names(jac)) & own_syms:
            r = block_rows[0]
            raise SolveError([Problem(
                r.file, r.line,
                "equation is nonlinear in " + ", ".join(sorted(own)),
                "cosot solves der() and algebraic variables only from equations linear in "
                "them; make the equation explicit or give the variable a der() equation")])
        rhs = -ca.substitute(residual, w, ca.SX.zeros(w.shape))
        if len(block_cols) == 1:
            if jac.nnz() == 0 or (jac.is_constant() and float(jac) == 0.0):
                r = block_rows[0]
                raise SolveError([Problem(r.file, r.line,
                                          f"equation does not determine {names[block_cols[0]]}",
                                          "the coefficient of the unknown is zero")])
            values = [rhs / jac]
        else:
            block_solution = ca.solve(jac, rhs)
            values = [block_solution[i] for i in range(len(block_cols))]
        for j, value in zip(block_cols, values):
            solution[j] = value
            known_syms.append(unknowns[j])
            known_vals.append(value)
    return solution
