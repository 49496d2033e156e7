"""Turn one rumoca DAE into casadi expressions: symbols, parameters, equations.

Parameter semantics (those of an FMI ``calculatedParameter``): a tunable Real
parameter whose binding (or start value, when it has no binding) folds to
numbers is *free* and becomes a symbol in p; a parameter whose binding refers
to other tunable parameters is *calculated* and substituted by its binding
expression; ``final`` parameters, constants and Integer/Boolean parameters
are fixed at translation time.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ._arrays import arr, const
from ._expr import Evaluator
from ._ir import Ir, ModelicaSubsetError, Problem, Unsupported, element_names, kind_of
from ._solve import Row, SolveError, solve


@dataclass
class VarInfo:
    """One variable with its attribute expressions (elements are SX in p or numbers)."""

    var_id: int
    name: str
    size: int
    unit: str
    description: str
    start: list
    min: list | None
    max: list | None


@dataclass
class Translation:
    t: ca.SX
    x: ca.SX
    u: ca.SX
    p: ca.SX
    xdot: ca.SX
    y: ca.SX
    x0: ca.SX
    p_default: list[float]
    states: list[VarInfo]
    inputs: list[VarInfo]
    outputs: list[VarInfo]
    parameters: list[VarInfo]


def _sx(value) -> ca.SX:
    return value if isinstance(value, ca.SX) else ca.SX(float(value))


class Builder:
    def __init__(self, ir: Ir):
        self.ir = ir
        self.t = ca.SX.sym("time")
        self.ev = Evaluator(ir, self._resolve)
        self.symbols: dict[tuple[str, int], np.ndarray] = {}
        self.params: dict[int, np.ndarray] = {}
        self.free: list[int] = []
        self._defaults: dict[int, list[float]] = {}
        self._resolving: set[int] = set()
        roles = [v["role"] for v in ir.variables]
        self.state_ids = [i for i, r in enumerate(roles) if r == "state"]
        self.alg_ids = [i for i, r in enumerate(roles) if r in ("algebraic", "output")]
        self.input_ids = [i for i, r in enumerate(roles) if r == "input"]
        self.param_ids = [i for i, r in enumerate(roles) if r in ("parameter", "constant")]
        self.output_ids = [i for i, v in enumerate(ir.variables)
                           if v["attributes"].get("causality") == "output"
                           and roles[i] in ("state", "algebraic", "output")]
        for kind, ids, fmt in (("state", self.state_ids, "{}"),
                               ("derivative", self.state_ids, "der({})"),
                               ("algebraic", self.alg_ids, "{}"),
                               ("input", self.input_ids, "{}")):
            for var_id in ids:
                self.symbols[(kind, var_id)] = self._new_symbols(var_id, fmt)

    def _new_symbols(self, var_id: int, fmt: str) -> np.ndarray:
        dims = self.ir.dims(var_id)
        names = element_names(self.ir.variables[var_id]["name"], dims)
        out = np.empty(len(names), dtype=object)
        for i, name in enumerate(names):
            out[i] = ca.SX.sym(fmt.format(name))
        return out.reshape(dims)

    def _flat(self, kind: str, ids: list[int]) -> list[ca.SX]:
        return [s for var_id in ids for s in self.symbols[(kind, var_id)].flat]

    # -- coordinates -----------------------------------------------------------------
    def _resolve(self, kind: str, var_id: int | None) -> np.ndarray:
        if kind == "time":
            return arr(self.t)
        if kind == "parameter":
            return self.parameter(var_id)
        if (kind, var_id) not in self.symbols:
            name = self.ir.variables[var_id]["name"]
            raise Unsupported(f"reference to '{name}' as {kind} is not supported",
                              "only continuous Real variables can appear in equations")
        return self.symbols[(kind, var_id)]

    def _attribute(self, var_id: int, key: str) -> np.ndarray | None:
        """An attribute expression evaluated outside any for-loop, shaped like the variable."""
        expr_id = self.ir.variables[var_id]["attributes"].get(key)
        if expr_id is None:
            return None
        env, switches = self.ev.env, self.ev.switches
        self.ev.env, self.ev.switches = {}, []
        dims = self.ir.dims(var_id)
        try:
            value = self.ev.value(expr_id)
            if value.shape != dims:
                value = np.broadcast_to(value, dims).copy()
        except Unsupported as err:
            var = self.ir.variables[var_id]
            raise ModelicaSubsetError([self.ir.problem(
                var.get("declaration"), f"{key} of '{var['name']}': {err.what}", err.hint)])
        except ValueError:
            var = self.ir.variables[var_id]
            raise ModelicaSubsetError([self.ir.problem(
                var.get("declaration"), f"{key} of '{var['name']}' does not match its size "
                f"{dims}", "use 'each' or an array of the right size")])
        finally:
            self.ev.env, self.ev.switches = env, switches
        return value

    def parameter(self, var_id: int) -> np.ndarray:
        if var_id in self.params:
            return self.params[var_id]
        var = self.ir.variables[var_id]
        if var_id in self._resolving:
            raise ModelicaSubsetError([self.ir.problem(
                var.get("declaration"), f"the binding of parameter '{var['name']}' refers to "
                "itself", "break the cycle between the parameter bindings")])
        self._resolving.add(var_id)
        attrs = var["attributes"]
        value = self._attribute(var_id, "binding" if attrs.get("binding") is not None
                                else "start")
        if value is None:
            value = np.zeros(self.ir.dims(var_id), dtype=object)
        numeric = all(const(v) is not None for v in value.flat)
        real = self.ir.scalar_type(var_id) == "real"
        if real and numeric and var["role"] == "parameter" and attrs.get("is_tunable"):
            self.free.append(var_id)
            self.symbols[("parameter", var_id)] = self._new_symbols(var_id, "{}")
            self.params[var_id] = self.symbols[("parameter", var_id)]
            self._defaults[var_id] = [float(const(v)) for v in value.flat]
        elif numeric or real:
            self.params[var_id] = value
        else:
            raise ModelicaSubsetError([self.ir.problem(
                var.get("declaration"), f"{self.ir.scalar_type(var_id).capitalize()} parameter "
                f"'{var['name']}' depends on a tunable parameter", "bind it to a constant "
                "expression; only Real parameters can be tuned")])
        self._resolving.discard(var_id)
        return self.params[var_id]

    # -- equations -------------------------------------------------------------------
    def rows(self) -> list[Row]:
        rows, problems = [], []
        for op in self.ir.storage["continuous_equation_operations"]:
            kind, payload = kind_of(op)
            prov = payload.get("provenance")
            try:
                if kind == "residual":
                    rows += self._residual_rows(payload["residual"], prov, {}, None)
                elif kind == "structured":
                    rows += self._structured_rows(payload, prov)
                else:
                    raise Unsupported(f"equation form '{kind}' is not supported",
                                      "write plain equations or for-loops")
            except Unsupported as err:
                problems.append(self.ir.problem(prov, err.what, err.hint))
            except ModelicaSubsetError as err:
                problems.extend(err.problems)
        if problems:
            raise ModelicaSubsetError(problems)
        return rows

    def _residual_rows(self, body: int, prov, env, expected) -> list[Row]:
        file, line = self.ir.where_equation(prov, body)
        self.ev.env, self.ev.switches = env, []
        try:
            value = self.ev.value(body)
        except Unsupported as err:
            raise ModelicaSubsetError([Problem(file, line, err.what, err.hint)])
        if expected is not None and value.size != expected:
            raise RuntimeError(f"{file}:{line}: rumoca structured equation yields {value.size} "
                               f"scalars for a domain of {expected}")
        switches = list(self.ev.switches)
        return [Row(_sx(v), file, line, switches) for v in value.flat]

    def _structured_rows(self, payload: dict, prov) -> list[Row]:
        binders = self.ir.binders(payload["domain"])
        view = payload["scalar_view"]
        if view == "BinderSubstitution":
            bound = len(binders)
        elif view == "RowMajorProjection":
            bound = 0
        elif isinstance(view, dict) and "BinderPrefixProjection" in view:
            bound = view["BinderPrefixProjection"]["binder_count"]
        else:
            raise Unsupported(f"structured equation view {view!r} is not supported",
                              "write the equation as a for-loop")
        keys = [key for key, _ in binders[:bound]]
        expected = math.prod(len(values) for _, values in binders[bound:])
        rows = []
        for combo in itertools.product(*[values for _, values in binders[:bound]]):
            env = dict(zip(keys, combo))
            for body in payload["bodies"]:
                rows += self._residual_rows(body, prov, env, expected)
        return rows

    # -- assembly --------------------------------------------------------------------
    def info(self, var_id: int, start: list | None = None) -> VarInfo:
        var = self.ir.variables[var_id]
        attrs = var["attributes"]
        if start is None:
            value = self._attribute(var_id, "start")
            start = [0.0] * math.prod(self.ir.dims(var_id)) if value is None else list(value.flat)
        bounds = []
        for key in ("min", "max"):
            value = self._attribute(var_id, key)
            bounds.append(None if value is None else list(value.flat))
        return VarInfo(var_id, var["name"], math.prod(self.ir.dims(var_id)),
                       attrs.get("unit") or "", attrs.get("description") or "",
                       start, bounds[0], bounds[1])

    def build(self) -> Translation:
        for var_id in self.param_ids:
            if self.ir.scalar_type(var_id) == "real":
                self.parameter(var_id)
        rows = self.rows()
        unknowns = self._flat("derivative", self.state_ids) + self._flat("algebraic", self.alg_ids)
        if len(rows) != len(unknowns):
            file, line = (rows[0].file, rows[0].line) if rows else (self.ir.fallback_file, 1)
            raise ModelicaSubsetError([Problem(
                file, line, f"the model has {len(rows)} scalar equations for {len(unknowns)} "
                "unknowns", "each der() and algebraic variable needs exactly one equation")])
        try:
            solution = solve(rows, unknowns, [u.name() for u in unknowns])
        except SolveError as err:
            raise ModelicaSubsetError(err.problems)
        nx = len(self._flat("state", self.state_ids))
        values: dict[int, list] = {}
        offset = nx
        for var_id in self.alg_ids:
            size = len(self.symbols[("algebraic", var_id)].flat)
            values[var_id] = solution[offset:offset + size]
            offset += size
        for var_id in self.state_ids:
            values[var_id] = list(self.symbols[("state", var_id)].flat)
        states = [self.info(i) for i in self.state_ids]
        inputs = [self.info(i) for i in self.input_ids]
        outputs = [self.info(i) for i in self.output_ids]
        parameters = [self.info(i, start=[*self._defaults[i]]) for i in sorted(self.free)]
        p_syms = [s for i in sorted(self.free) for s in self.symbols[("parameter", i)].flat]
        return Translation(
            t=self.t,
            x=ca.vertcat(ca.SX(0, 1), *self._flat("state", self.state_ids)),
            u=ca.vertcat(ca.SX(0, 1), *self._flat("input", self.input_ids)),
            p=ca.vertcat(ca.SX(0, 1), *p_syms),
            xdot=ca.vertcat(ca.SX(0, 1), *solution[:nx]),
            y=ca.vertcat(ca.SX(0, 1), *[v for i in self.output_ids for v in values[i]]),
            x0=ca.vertcat(ca.SX(0, 1), *[_sx(v) for s in states for v in s.start]),
            p_default=[d for i in sorted(self.free) for d in self._defaults[i]],
            states=states, inputs=inputs, outputs=outputs, parameters=parameters)
