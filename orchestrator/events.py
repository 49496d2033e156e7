"""Event conditions: a small, safe expression language over the system's signals.

``when = "pg.walking < 0.5"``, ``"time >= 2 and abs(robot.com[2]) > 0.01"``.
Allowed: numbers, ``time``, output references ``comp.port`` (a scalar port) or
``comp.port[i]`` (1-based), + - * / ** and unary -, comparisons (chains too),
and/or/not, and the functions abs, min, max. Anything else is a config error.
The condition is compiled once into a Python function of (V, time).

It cannot blow up: a condition has at most MAX_LENGTH characters, MAX_NODES
syntax nodes and MAX_DEPTH levels of nesting (else a config error), every
number is a float, and ``/`` and ``**`` follow IEEE arithmetic (an overflow is
inf, 0/0 and a complex power are NaN) instead of raising or computing a huge
integer (``9 ** 9 ** 9`` is inf at once).
"""

from __future__ import annotations

import ast
import math
from typing import Callable

from .system import ConfigError, Origin

MAX_LENGTH = 2000
MAX_NODES = 500
MAX_DEPTH = 40


def _div(a, b) -> float:
    try:
        return a / b
    except ZeroDivisionError:
        return math.nan if a == 0 or a != a else math.copysign(math.inf, a) * math.copysign(1.0, b)


def _pow(a, b) -> float:
    try:
        r = float(a) ** float(b)
    except OverflowError:
        return math.inf
    except ZeroDivisionError:  # 0 ** negative
        return math.inf
    return r if isinstance(r, float) else math.nan  # a negative base to a fractional power


_FUNCTIONS = {"abs": abs, "min": lambda *a: min(a), "max": lambda *a: max(a)}
_ARITY = {"abs": (1, 1), "min": (1, 16), "max": (1, 16)}
_ALLOWED = (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub, ast.UAdd, ast.BinOp,
            ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.Compare, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq,
            ast.NotEq, ast.Constant, ast.Load, ast.Call, ast.Name)


def compile_condition(text: str, origin: Origin, lookup: Callable[[str, str, int | None], int]) -> Callable:
    """lookup(component, port, element or None) -> index into V, raising ConfigError if unknown."""
    short = text if len(text) <= 60 else text[:57] + "..."
    if not isinstance(text, str) or len(text) > MAX_LENGTH:
        raise ConfigError(origin, f"condition '{short}' is longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ConfigError(origin, f"condition '{short}' is not an expression: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ConfigError(origin, f"condition '{short}' is nested too deeply") from None
    nodes = 0
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        nodes += 1
        if depth > MAX_DEPTH:
            raise ConfigError(origin, f"condition '{short}' is nested more than {MAX_DEPTH} levels deep")
        if nodes > MAX_NODES:
            raise ConfigError(origin, f"condition '{short}' has more than {MAX_NODES} terms")
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    text = short if len(text) > 60 else text

    class Rewrite(ast.NodeTransformer):
        def _ref(self, node, comp, port, element):
            index = lookup(comp, port, element)
            return ast.copy_location(ast.Subscript(value=ast.Name("V", ast.Load()), slice=ast.Constant(index),
                                                   ctx=ast.Load()), node)

        def visit_Attribute(self, node):
            if isinstance(node.value, ast.Name):
                return self._ref(node, node.value.id, node.attr, None)
            raise ConfigError(origin, f"condition '{text}': '{ast.unparse(node)}' is not a comp.port reference")

        def visit_Subscript(self, node):
            target, index = node.value, node.slice
            if (isinstance(target, ast.Attribute) and isinstance(target.value, ast.Name)
                    and isinstance(index, ast.Constant) and isinstance(index.value, int)):
                return self._ref(node, target.value.id, target.attr, index.value)
            raise ConfigError(origin, f"condition '{text}': '{ast.unparse(node)}' must be comp.port[i] with an "
                                      "integer i")

        def visit_Name(self, node):
            if node.id == "time" or node.id in _FUNCTIONS:
                return node
            raise ConfigError(origin, f"condition '{text}': unknown name '{node.id}' (use comp.port, time, "
                                      "abs, min, max)")

        def visit_Call(self, node):
            if not (isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS) or node.keywords:
                raise ConfigError(origin, f"condition '{text}': only abs, min and max can be called")
            low, high = _ARITY[node.func.id]
            if not low <= len(node.args) <= high or any(isinstance(a, ast.Starred) for a in node.args):
                raise ConfigError(origin, f"condition '{text}': {node.func.id} takes {low} to {high} arguments")
            node.args = [self.visit(a) for a in node.args]
            return node

        def visit_BinOp(self, node):
            node = self.generic_visit(node)
            if isinstance(node.op, (ast.Div, ast.Pow)):  # IEEE: never raises, never a huge integer
                name = "_div" if isinstance(node.op, ast.Div) else "_pow"
                return ast.copy_location(ast.Call(func=ast.Name(name, ast.Load()), args=[node.left, node.right],
                                                  keywords=[]), node)
            return node

        def visit_Constant(self, node):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ConfigError(origin, f"condition '{text}': only numbers are allowed as constants")
            return ast.copy_location(ast.Constant(float(node.value)), node)  # floats only: no big integers

        def generic_visit(self, node):
            if not isinstance(node, _ALLOWED + (ast.Attribute, ast.Subscript)):
                raise ConfigError(origin, f"condition '{text}': '{type(node).__name__}' is not allowed")
            if isinstance(node, ast.Constant) and not isinstance(node.value, (int, float)):
                raise ConfigError(origin, f"condition '{text}': only numbers are allowed as constants")
            return super().generic_visit(node)

    tree = Rewrite().visit(tree)
    ast.fix_missing_locations(tree)
    code = compile(tree, f"<condition {origin}>", "eval")
    namespace = {"__builtins__": {}, **_FUNCTIONS, "_div": _div, "_pow": _pow}

    def condition(V, time: float) -> bool:
        return bool(eval(code, namespace, {"V": V, "time": time}))

    return condition
