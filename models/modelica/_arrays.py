"""Modelica values as numpy object arrays of casadi SX, and the built-in functions.

Every value is a numpy array of ``dtype=object`` (0-d for a scalar) whose
elements are Python numbers or casadi ``SX`` scalars.  Keeping constants as
Python numbers folds index arithmetic, ``size()`` and ``end`` at translation
time, which is what array subscripts need.  Array semantics follow the
Modelica specification (MLS ch. 10): ``*`` is the scaling, dot, matrix-vector
or matrix product, ``.*`` and friends are elementwise, and rumoca hands
``[a, b; c, d]`` over as ``promoted_cat1``/``promoted_cat2``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ._ir import Unsupported


def arr(value) -> np.ndarray:
    """Wrap a number, an SX scalar or an array as an object array."""
    if isinstance(value, np.ndarray):
        return value if value.dtype == object else value.astype(object)
    out = np.empty((), dtype=object)
    out[()] = value
    return out


def const(value):
    """The Python number a scalar value stands for, or None when it is symbolic."""
    if isinstance(value, np.ndarray):
        if value.shape != ():
            return None
        value = value[()]
    if isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, ca.SX) and value.is_constant():
        return float(value)
    return None


def is_symbolic(value) -> bool:
    return isinstance(value, ca.SX) and not value.is_constant()


def elementwise(func, *args: np.ndarray) -> np.ndarray:
    """``func`` applied element by element, with scalar broadcasting."""
    return arr(np.frompyfunc(func, len(args), 1)(*args))


def _lift(func):
    """A casadi function that folds Python numbers to Python floats."""
    def apply(*xs):
        result = func(*xs)
        return float(result) if isinstance(result, ca.DM) else result
    return apply


def power(x, y):
    if isinstance(x, (int, float)) and isinstance(y, (int, float)):
        if isinstance(x, int) and isinstance(y, int) and y >= 0:
            return x ** y
        try:
            result = float(x) ** y
        except (ZeroDivisionError, OverflowError):
            return math.inf
        return math.nan if isinstance(result, complex) else result
    return x ** y


def divide(x, y):
    if isinstance(x, (int, float)) and isinstance(y, (int, float)) and y == 0:
        return math.nan if x == 0 else math.copysign(math.inf, x)
    return x / y


def _logic(func, pyfunc):
    def apply(*xs):
        if all(isinstance(x, (bool, int, float)) for x in xs):
            return pyfunc(*xs)
        return func(*xs)
    return apply


ELEMENTWISE = {
    "add": lambda x, y: x + y, "subtract": lambda x, y: x - y,
    "elementwise_add": lambda x, y: x + y, "elementwise_subtract": lambda x, y: x - y,
    "elementwise_multiply": lambda x, y: x * y, "elementwise_divide": divide,
    "elementwise_power": power,
}
RELATIONS = {
    "less": lambda x, y: x < y, "less_equal": lambda x, y: x <= y,
    "greater": lambda x, y: x > y, "greater_equal": lambda x, y: x >= y,
    "equal": lambda x, y: x == y, "not_equal": lambda x, y: x != y,
}
LOGIC = {
    "and": _logic(ca.logic_and, lambda x, y: bool(x) and bool(y)),
    "or": _logic(ca.logic_or, lambda x, y: bool(x) or bool(y)),
}
NOT = _logic(ca.logic_not, lambda x: not x)


def stack(values: list[np.ndarray]) -> np.ndarray:
    """``{a, b, ...}``: a new leading dimension over equally shaped values."""
    if not values:
        return np.empty((0,), dtype=object)
    shape = values[0].shape
    if any(v.shape != shape for v in values):
        raise Unsupported("array literal with elements of different sizes", "fix the array")
    out = np.empty((len(values),) + shape, dtype=object)
    for i, v in enumerate(values):
        out[i, ...] = v  # '...' copies a 0-d value's element, not the array object
    return out


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Modelica ``*``: scaling, dot product, matrix-vector or matrix product."""
    if a.ndim == 0 or b.ndim == 0:
        return elementwise(lambda x, y: x * y, a, b)
    if a.ndim == 1 and b.ndim == 1:
        if a.shape != b.shape:
            raise Unsupported("dot product of vectors of different sizes", "fix the sizes")
        terms = [x * y for x, y in zip(a.flat, b.flat)]
        return arr(sum(terms[1:], terms[0]) if terms else 0.0)
    if a.ndim > 2 or b.ndim > 2 or a.shape[-1] != b.shape[0]:
        raise Unsupported(f"matrix product of shapes {a.shape} and {b.shape}",
                          "fix the sizes")
    return arr(np.matmul(a, b))


def matrix_power(a: np.ndarray, exponent) -> np.ndarray:
    if exponent is None or exponent != int(exponent) or exponent < 0 or a.shape[0] != a.shape[1]:
        raise Unsupported("matrix power needs a square matrix and a constant exponent >= 0",
                          "write the product out")
    result = identity(arr(a.shape[0]))
    for _ in range(int(exponent)):
        result = multiply(result, a)
    return result


def extent(value: np.ndarray) -> int:
    n = const(value)
    if n is None:
        raise Unsupported("array dimension depends on a variable or a tunable parameter",
                          "use a literal or an Integer parameter")
    return int(n)


# -- built-in functions (MLS 3.7, 10.3); arguments and results are object arrays --------

MATH = {name: _lift(func) for name, func in {
    "abs": ca.fabs, "sign": ca.sign, "sqrt": ca.sqrt, "sin": ca.sin, "cos": ca.cos,
    "tan": ca.tan, "asin": ca.asin, "acos": ca.acos, "atan": ca.atan, "sinh": ca.sinh,
    "cosh": ca.cosh, "tanh": ca.tanh, "exp": ca.exp, "log": ca.log, "log10": ca.log10,
    "atan2": ca.atan2,
}.items()}


def _extremum(func, *args):
    if len(args) == 2:
        return elementwise(func, *args)
    items = list(args[0].flat)
    result = items[0]
    for item in items[1:]:
        result = func(result, item)
    return arr(result)


def fill(value, *dims):
    out = np.empty(tuple(extent(d) for d in dims) + value.shape, dtype=object)
    out[...] = value
    return out


def identity(n):
    out = fill(arr(0.0), n, n)
    np.fill_diagonal(out, 1.0)
    return out


def _diagonal(v):
    out = fill(arr(0.0), arr(v.size), arr(v.size))
    for i, item in enumerate(v.flat):
        out[i, i] = item
    return out


def _linspace(x1, x2, n):
    count = extent(n)
    return stack([arr(x1[()] + (x2[()] - x1[()]) * k / (count - 1)) for k in range(count)])


def _cross(a, b):
    x, y = a.flat, b.flat
    return stack([arr(x[1] * y[2] - x[2] * y[1]), arr(x[2] * y[0] - x[0] * y[2]),
                  arr(x[0] * y[1] - x[1] * y[0])])


def _skew(a):
    x = a.flat
    return stack([stack([arr(0.0), arr(-x[2]), arr(x[1])]),
                  stack([arr(x[2]), arr(0.0), arr(-x[0])]),
                  stack([arr(-x[1]), arr(x[0]), arr(0.0)])])


def _product(a):
    result = 1.0
    for item in a.flat:
        result = result * item
    return arr(result)


def _size(a, dim=None):
    if dim is None:
        return stack([arr(n) for n in a.shape])
    return arr(a.shape[extent(dim) - 1])


def _concatenate(axis: int):
    def cat(*args):
        promoted = []
        for a in args:
            while a.ndim < 2:
                a = a.reshape(a.shape + (1,)) if a.ndim == 1 else a.reshape(1, 1)
            promoted.append(a)
        return arr(np.concatenate(promoted, axis=axis))
    return cat


BUILTINS = {
    "min": lambda *args: _extremum(_lift(ca.fmin), *args),
    "max": lambda *args: _extremum(_lift(ca.fmax), *args),
    "sum": lambda a: arr(sum(a.flat[1:], a.flat[0]) if a.size else 0.0),
    "product": _product,
    "size": _size,
    "smooth": lambda order, expr: expr,
    "no_event": lambda expr: expr,
    "homotopy": lambda actual, simplified: actual,
    "fill": fill,
    "zeros": lambda *dims: fill(arr(0.0), *dims),
    "ones": lambda *dims: fill(arr(1.0), *dims),
    "identity": identity,
    "diagonal": _diagonal,
    "linspace": _linspace,
    "transpose": lambda a: arr(np.swapaxes(a, 0, 1)),
    "outer_product": lambda a, b: arr(np.multiply.outer(a, b)),
    "vector": lambda a: arr(a.reshape(-1)),
    "cross": _cross,
    "skew": _skew,
    "promoted_cat1": _concatenate(0),
    "promoted_cat2": _concatenate(1),
}
KINKS = {"abs", "sign", "min", "max"}
# Built-ins that generate events (MLS 3.7.2) or need a signal history.
EVENT_BUILTINS = {"floor", "ceil", "integer", "div", "mod", "rem", "delay", "sample",
                  "pre", "edge", "change", "initial", "terminal", "reinit"}
