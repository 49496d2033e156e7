"""Event conditions: a small, safe expression language over the system's signals.

``when = "pg.walking < 0.5"``, ``"time >= 2 and abs(robot.com[2]) > 0.01"``.
Allowed: numbers, ``time``, output references ``comp.port`` (a scalar port) or
``comp.port[i]`` (1-based), + - * / ** and unary -, comparisons (chains too),
and/or/not, and the functions abs, min, max. Anything else is a config error.
The condition is compiled once into a Python function of (V, time).
"""

from __future__ import annotations

import ast
from typing import Callable

from .system import ConfigError, Origin

_FUNCTIONS = {"abs": abs, "min": min, "max": max}
_ALLOWED = (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub, ast.UAdd, ast.BinOp,
            ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.Compare, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq,
            ast.NotEq, ast.Constant, ast.Load, ast.Call, ast.Name)


def compile_condition(text: str, origin: Origin, lookup: Callable[[str, str, int | None], int]) -> Callable:
    """lookup(component, port, element or None) -> index into V, raising ConfigError if unknown."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ConfigError(origin, f"condition '{text}' is not an expression: {exc.msg}") from None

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
            node.args = [self.visit(a) for a in node.args]
            return node

        def generic_visit(self, node):
            if not isinstance(node, _ALLOWED + (ast.Attribute, ast.Subscript)):
                raise ConfigError(origin, f"condition '{text}': '{type(node).__name__}' is not allowed")
            if isinstance(node, ast.Constant) and not isinstance(node.value, (int, float)):
                raise ConfigError(origin, f"condition '{text}': only numbers are allowed as constants")
            return super().generic_visit(node)

    tree = Rewrite().visit(tree)
    ast.fix_missing_locations(tree)
    code = compile(tree, f"<condition {origin}>", "eval")
    namespace = {"__builtins__": {}, **_FUNCTIONS}

    def condition(V, time: float) -> bool:
        return bool(eval(code, namespace, {"V": V, "time": time}))

    return condition
