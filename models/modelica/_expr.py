"""Evaluate rumoca DAE expression nodes into casadi SX (values: see ``_arrays``).

Relations (``<``, ``>``, ...) become casadi comparisons and ``if`` expressions
become ``if_else``: they are evaluated at every call, without event detection.
Every relation and every kink (``abs``, ``min``, ``max``, ``sign``) is recorded
in :attr:`Evaluator.switches`, so the solver can refuse to treat an equation
as linear in an unknown that appears inside a condition.
"""

from __future__ import annotations

import math
from typing import Callable

import casadi as ca
import numpy as np

from ._arrays import (BUILTINS, ELEMENTWISE, EVENT_BUILTINS, KINKS, LOGIC, MATH, NOT,
                      RELATIONS, arr, const, divide, elementwise, is_symbolic, matrix_power,
                      multiply, power, stack)
from ._ir import Ir, Unsupported, kind_of

Resolve = Callable[[str, int | None], np.ndarray]

_EVENT_HINT = ("cosot integrates with a fixed step and has no event handling; "
               "only if-expressions, min, max and abs are accepted as non-smooth operations")
_HISTORY_HINT = "cosot keeps no signal history; model the lag with a state instead"


class Evaluator:
    """Evaluates expression nodes of one :class:`Ir`.

    ``resolve(kind, var_id)`` supplies the value of a variable coordinate
    (``kind`` is ``parameter``, ``state``, ``derivative``, ``algebraic``,
    ``input`` or ``time``) as an object array shaped like the variable.
    ``env`` binds for-loop binders ``(domain, ordinal)`` to integers.
    """

    def __init__(self, ir: Ir, resolve: Resolve):
        self.ir = ir
        self.resolve = resolve
        self.env: dict[tuple[int, int], int] = {}
        self.switches: list = []

    def value(self, node_id: int) -> np.ndarray:
        kind, payload = kind_of(self.ir.nodes[node_id])
        method = getattr(self, f"_node_{kind}", None)
        if method is None:
            raise Unsupported(f"rumoca IR expression '{kind}' is not supported",
                              "rewrite the expression with the operators listed in "
                              "cosot.models.modelica.translate")
        return method(node_id, payload)

    def _switch(self, *values: np.ndarray) -> None:
        for value in values:
            self.switches.extend(v for v in value.flat if is_symbolic(v))

    # -- leaves ----------------------------------------------------------------------
    def _node_literal(self, node_id, payload):
        (kind, value), = payload.items()
        if kind in ("real", "integer", "boolean"):
            return arr(value)
        raise Unsupported(f"{kind} literal {value!r} is not supported",
                          "only Real, Integer and Boolean values can be translated")

    def _node_coordinate(self, node_id, payload):
        kind, ref = kind_of(payload)
        if kind == "time":
            return self.resolve("time", None)
        if kind == "binder":
            return arr(self.env[(ref["domain"], ref["ordinal"])])
        if kind in ("parameter", "state", "derivative", "algebraic", "input"):
            return self.resolve(kind, ref)
        if kind == "condition":
            return self._condition(ref)
        if kind in ("pre_discrete_real", "pre_discrete_value", "pre_state", "pre_algebraic",
                    "delay", "previous"):
            what = {"delay": "delay()", "previous": "previous()"}.get(kind, "pre()")
            raise Unsupported(f"{what} is not supported", _HISTORY_HINT)
        what = {"discrete_real": "discrete variable", "discrete_value": "discrete variable",
                "terminal": "terminal()", "clock_interval": "interval()"}.get(
                    kind, f"'{kind}' reference")
        raise Unsupported(f"{what} is not supported", _EVENT_HINT)

    def _condition(self, cond_id: int) -> np.ndarray:
        node = self.ir.storage["conditions"][cond_id]["node"]
        kind, ref = kind_of(node)
        if kind == "relation":
            return self.value(self.ir.storage["relations"][ref]["relation"]["expression"])
        if kind == "not":
            return elementwise(NOT, self._condition(ref))
        raise Unsupported(f"condition '{kind}' (initial(), terminal(), sample(), ...) is not "
                          "supported", _EVENT_HINT)

    # -- operators -------------------------------------------------------------------
    def _node_unary(self, node_id, payload):
        operand = self.value(payload["operand"])
        op = payload["operator"]
        if op == "negate":
            return elementwise(lambda x: -x, operand)
        if op == "plus":
            return operand
        if op == "not":
            return elementwise(NOT, operand)
        raise Unsupported(f"unary operator '{op}' is not supported", "rewrite the expression")

    def _node_binary(self, node_id, payload):
        op = payload["operator"]
        lhs, rhs = self.value(payload["lhs"]), self.value(payload["rhs"])
        if op in ELEMENTWISE:
            return elementwise(ELEMENTWISE[op], lhs, rhs)
        if op in RELATIONS:
            self._switch(lhs, rhs)
            return elementwise(RELATIONS[op], lhs, rhs)
        if op in LOGIC:
            return elementwise(LOGIC[op], lhs, rhs)
        if op == "multiply":
            return multiply(lhs, rhs)
        if op == "divide":
            if rhs.shape != ():
                raise Unsupported("division by an array is not defined", "use ./")
            return elementwise(divide, lhs, rhs)
        if op == "power":
            if lhs.ndim == 2:
                return matrix_power(lhs, const(rhs))
            return elementwise(power, lhs, rhs)
        raise Unsupported(f"binary operator '{op}' is not supported", "rewrite the expression")

    def _node_conditional(self, node_id, payload):
        operands = self.ir.operands(node_id)
        pending = []
        result = None
        for cond_id, value_id in zip(operands[:-1:2], operands[1:-1:2]):
            cond = self.value(cond_id)
            if cond.shape != ():
                raise Unsupported("the condition of an if-expression is an array",
                                  "use a scalar Boolean condition")
            fixed = const(cond)
            if fixed is None:
                self._switch(cond)
                pending.append((cond[()], value_id))
            elif fixed:
                result = self.value(value_id)
                break
        if result is None:
            result = self.value(operands[-1])
        for cond, value_id in reversed(pending):
            branch = self.value(value_id)
            if branch.shape != result.shape:
                raise Unsupported("the branches of an if-expression have different sizes",
                                  "make every branch the same size")
            result = elementwise(lambda a, b, c=cond: ca.if_else(c, a, b), branch, result)
        return result

    # -- arrays ----------------------------------------------------------------------
    def _node_array(self, node_id, payload):
        return stack([self.value(i) for i in self.ir.operands(node_id)])

    def _node_range(self, node_id, payload):
        start = const(self.value(payload["start_expression"]))
        stop = const(self.value(payload["stop_expression"]))
        step_id = payload.get("explicit_step_expression")
        step = 1 if step_id is None else const(self.value(step_id))
        if None in (start, stop, step) or step == 0:
            raise Unsupported("range bounds must be constant", "use literals or Integer "
                              "parameters in a:b:c")
        count = max(0, int(math.floor((stop - start) / step + 1e-9)) + 1)
        return stack([arr(start + k * step) for k in range(count)])

    def _node_index(self, node_id, payload):
        base = self.value(payload["base"])
        axis = 0
        for sub in self.ir.subscripts(node_id):
            kind, ref = kind_of(sub["kind"])
            if kind == "whole":
                axis += 1
                continue
            if kind not in ("index", "slice"):
                raise Unsupported(f"subscript '{kind}' is not supported", "index with "
                                  "integers, ranges a:b:c or ':'")
            if axis >= base.ndim:
                raise Unsupported(f"too many subscripts for an array of {base.ndim} "
                                  "dimension(s)", "fix the subscripts")
            index = self.value(ref)
            picks = [const(v) for v in index.flat]
            if any(p is None for p in picks):
                raise Unsupported("array index depends on a variable or a tunable parameter",
                                  "use a literal, a for-loop variable or an Integer parameter")
            extent = base.shape[axis]
            if any(not 1 <= p <= extent for p in picks):
                raise Unsupported(f"array index {picks} is out of bounds 1..{extent}",
                                  "fix the index")
            zero_based = np.array([int(p) - 1 for p in picks], dtype=int).reshape(index.shape)
            base = arr(np.take(base, zero_based, axis=axis))
            axis += index.ndim
        return base

    def _node_builtin(self, node_id, payload):
        name = payload["builtin"]
        args = [self.value(i) for i in self.ir.operands(node_id)]
        if name in KINKS:
            self._switch(*args)
        if name in MATH:
            return elementwise(MATH[name], *args)
        if name in BUILTINS:
            return BUILTINS[name](*args)
        if name in EVENT_BUILTINS:
            history = name in ("delay", "pre")
            raise Unsupported(f"{name}() is not supported",
                              _HISTORY_HINT if history else _EVENT_HINT)
        raise Unsupported(f"built-in function {name}() is not supported",
                          "use the functions listed in cosot.models.modelica.translate")

    def _node_call(self, node_id, payload):
        function = self.ir.storage["functions"][payload["function"]]
        kind = "external function" if function.get("external") else "function"
        raise Unsupported(f"call to {kind} '{function['name']}' is not supported",
                          "write the expression inline; cosot translates only equations "
                          "and built-in operators")

    def _node_runtime_quotient_owner(self, node_id, payload):
        raise Unsupported(f"{payload.get('builtin', 'div')}() is not supported", _EVENT_HINT)
