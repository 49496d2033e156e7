"""Modelica models to casadi ODEs, through rumoca's flattened DAE.

rumoca (pinned at 0.10.2) parses, flattens and type-checks the model; this
module reads its DAE (``Model.to_dict("dae")``, schema version 43) and builds
casadi SX functions from it.  rumoca's own casadi target is not used: it
rejects for-loops with residual equations.

Accepted Modelica subset
------------------------

*Declarations.*  One ``model`` (or ``block``) per call, with components,
``extends`` and modifiers as far as rumoca flattens them.  Continuous ``Real``
variables, scalar or arrays of any rank (flattened row-major).  ``input`` and
``output`` prefixes on top-level variables.  ``parameter`` and ``constant``
of type ``Real``, ``Integer`` or ``Boolean`` with bindings that may refer to
other parameters.  Attributes ``start`` (a constant or parameter expression),
``unit``, ``min``, ``max`` (one value per variable: use ``each``), ``each``
and ``final``, and description strings.

*Parameters.*  A tunable ``Real`` parameter whose binding folds to numbers is
free: it becomes part of the parameter vector ``p`` with that default.  A
parameter whose binding refers to other tunable parameters is calculated from
them and is not part of ``p``; so are ``final`` parameters, constants and
``Integer``/``Boolean`` parameters, which are fixed at translation time.

*Equations.*  Equations ``lhs = rhs`` between Real scalars or arrays, ``der()``
of states, ``for``-loops (nested, with ranges ``a:b`` and ``a:step:b`` that
fold to integers), and ``if``-equations whose branches rumoca turns into
if-expressions.  Each equation becomes residuals F(der(x), z, x, u, p, t) = 0.
The system is sorted into blocks (block lower triangular form); each block
must be linear in its own unknowns once the earlier blocks are substituted,
and is solved symbolically (A w = -b).  So explicit equations may be as
nonlinear as wanted, der() and algebraic variables may be coupled linearly
(``M * der(v) + B * v = f``, also with state-dependent coefficients), but
implicit nonlinear systems (``y^3 + y = x``) and singular or higher-index
systems are refused.  An unknown of a block inside a condition or a kink of
that block's equations (``if``, relations, ``abs``, ``min``, ``max``,
``sign``) counts as nonlinear.

*Expressions.*  Real, Integer and Boolean literals; ``time``; ``+ - * / ^``
and unary minus with Modelica array semantics (``*`` is the scalar, dot,
matrix-vector or matrix product, ``^`` of a square matrix is a matrix power),
the elementwise ``.+ .- .* ./ .^``; array literals ``{...}``, matrix literals
``[a, b; c, d]``, ranges ``a:b:c``, array comprehensions that rumoca
expands, indexing with integers, ``end``, ranges and ``:`` (indices must fold
to integers at translation time); relations ``< <= > >=`` (and
``== <>`` where Modelica allows them, i.e. not between Reals), ``and``,
``or``, ``not``; ``if ... then ... elseif ... else`` expressions.
Built-in functions: ``abs sign sqrt sin cos tan asin acos atan atan2 sinh
cosh tanh exp log log10 min max sum product size fill zeros ones identity
diagonal transpose outerProduct cross skew linspace vector cat``, and
``noEvent``, ``smooth`` and ``homotopy`` (which pass their actual argument
through).

*Events.*  There are none.  Relations and if-expressions become casadi
``if_else`` and are evaluated at every call of the functions, without
zero-crossing detection or event iteration: downstream, a fixed-step
integrator switches branches at the first step past the crossing.  A
condition on constants and fixed parameters is decided at translation time.

*Refused* with :class:`ModelicaSubsetError` ("<file>:<line>: <what> (<hint>)"):
``when``-clauses, ``reinit``, ``pre``, ``edge``, ``change``, ``sample``,
``initial()``, ``terminal()``, clocks, ``discrete`` variables and Integer or
Boolean variables, ``algorithm`` sections, initial equations and initial
algorithms, ``assert``, parameters with ``fixed = false``, calls of
user-defined and ``external`` functions, ``delay``, the event-generating
``floor ceil integer div mod rem``, String and enumeration values, nonlinear
implicit systems, and models rumoca itself cannot compile.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import rumoca

from ._build import Builder, Translation, VarInfo
from ._ir import Ir, ModelicaSubsetError, Problem
from ._subset import check

__all__ = ["Variable", "OdeModel", "ModelicaSubsetError", "load"]


@dataclass(frozen=True)
class Variable:
    """One Modelica variable; arrays are flattened row-major (``size`` scalars).

    ``start`` holds the start values (for a parameter: its default value),
    evaluated with the default parameters; ``unit`` is the Modelica unit string
    (empty when not declared); ``min``/``max`` come from the attributes.
    """

    name: str
    size: int
    start: tuple[float, ...]
    unit: str
    description: str
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class OdeModel:
    """An explicit ODE  der(x) = f(t, x, u, p),  y = g(t, x, u, p),  x(0) = x0(p).

    ``x``, ``u``, ``p`` and ``y`` are the variables of ``states``, ``inputs``,
    ``parameters`` and ``outputs`` concatenated in declaration order, in SI
    units as declared in the model.
    """

    name: str
    description: str
    states: tuple[Variable, ...]
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    parameters: tuple[Variable, ...]
    ode: ca.Function
    output: ca.Function
    init: ca.Function


def load(path, model: str | None = None) -> OdeModel:
    """Translate ``model`` (default: the model rumoca selects in the file) of the
    Modelica file ``path`` into an :class:`OdeModel`.

    Raises :class:`ModelicaSubsetError` when the model is outside the subset in
    this module's docstring or rumoca cannot compile it.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such Modelica file")
    try:
        compiled = rumoca.Session().load(str(path), model=model)
    except rumoca.RumocaError as err:
        raise ModelicaSubsetError([_compile_problem(path, model, err)]) from None
    ir = Ir(compiled.to_dict("dae"), str(path))
    flat = compiled.to_dict("flat")
    problems = check(ir, flat)
    if problems:
        raise ModelicaSubsetError(problems)
    translation = Builder(ir).build()
    return _assemble(compiled.name, flat.get("model_description") or "", ir, translation)


def _assemble(name: str, description: str, ir: Ir, tr: Translation) -> OdeModel:
    def variables(infos: list[VarInfo]) -> tuple[Variable, ...]:
        return tuple(_variable(ir, tr, info) for info in infos)

    args, arg_names = [ca.vertcat(tr.t), tr.x, tr.u, tr.p], ["t", "x", "u", "p"]
    stem = re.sub(r"\W", "_", name)  # casadi (and generated C) want identifiers
    return OdeModel(
        name=name, description=description,
        states=variables(tr.states), inputs=variables(tr.inputs),
        outputs=variables(tr.outputs), parameters=variables(tr.parameters),
        ode=ca.Function(f"{stem}_ode", args, [tr.xdot], arg_names, ["xdot"]),
        output=ca.Function(f"{stem}_output", args, [tr.y], arg_names, ["y"]),
        init=ca.Function(f"{stem}_init", [tr.p], [tr.x0], ["p"], ["x0"]))


def _numeric(ir: Ir, tr: Translation, info: VarInfo, what: str, values: list) -> list[float]:
    """Attribute values with the parameters at their defaults."""
    expr = ca.vertcat(ca.SX(0, 1), *[v if isinstance(v, ca.SX) else ca.SX(float(v))
                                     for v in values])
    allowed = {s.name() for s in ca.symvar(tr.p)}
    if any(s.name() not in allowed for s in ca.symvar(expr)):
        raise ModelicaSubsetError([ir.problem(
            ir.variables[info.var_id].get("declaration"),
            f"the {what} of '{info.name}' depends on a variable",
            "use constants or parameter expressions in attributes")])
    evaluate = ca.Function("attribute", [tr.p], [expr])
    return [float(v) for v in np.asarray(evaluate(tr.p_default)).ravel()]


def _variable(ir: Ir, tr: Translation, info: VarInfo) -> Variable:
    bounds = []
    for key, values in (("min", info.min), ("max", info.max)):
        if values is None:
            bounds.append(None)
            continue
        numbers = set(_numeric(ir, tr, info, key, values))
        if len(numbers) > 1:
            raise ModelicaSubsetError([ir.problem(
                ir.variables[info.var_id].get("declaration"),
                f"the elements of '{info.name}' have different {key} values",
                f"cosot keeps one {key} per variable: use 'each {key} = ...'")])
        bounds.append(numbers.pop())
    return Variable(info.name, info.size, tuple(_numeric(ir, tr, info, "start", info.start)),
                    info.unit, info.description, bounds[0], bounds[1])


_LOCATION = re.compile(r"([^\s\[\]():]+\.mo):(\d+):\d+")
_LOCATION_SUFFIX = re.compile(r"\s*\[[^\]]*\.mo:\d+:\d+\]\s*$")
_NAMES = re.compile(r"[`'‘]([A-Za-z_][\w.]*)[`'’]")


def _compile_problem(path: Path, model: str | None, err: Exception) -> Problem:
    """A rumoca compile error as a located :class:`Problem` (rumoca 0.10.2 often
    leaves the location out of the exception; its diagnostics or the quoted name
    in the message locate it)."""
    text = str(err)
    summary = text.splitlines()[0] if text else type(err).__name__
    for _ in range(3):  # rumoca nests "<stage> failed: <model> failed in <Stage>: ..."
        summary = re.sub(r"^[^:]*?(could not be compiled|failed)[^:]*:\s*", "", summary)
    summary = _LOCATION_SUFFIX.sub("", summary)
    file, line = str(path), None
    try:
        diagnostics = " ".join(d.message for d in rumoca.validate(str(path), model=model))
    except Exception:  # validate only supplies a location; never mask the real error
        diagnostics = ""
    found = _LOCATION.search(text) or _LOCATION.search(diagnostics)
    if found:
        file, line = found.group(1), int(found.group(2))
        if Path(file).name == path.name:
            file = str(path)
    else:
        source = path.read_text(encoding="utf-8", errors="replace")
        for name in _NAMES.findall(text):
            hit = re.search(rf"(?<![\w.]){re.escape(name)}(?!\w)", source)
            if hit:
                line = source[:hit.start()].count("\n") + 1
                break
    unknown = re.search(r"unresolved function call: '([^']+)'", text)
    if unknown:
        return Problem(file, line or 1, f"unknown function '{unknown.group(1)}'",
                       "cosot accepts the built-in functions listed in "
                       "cosot.models.modelica.translate; check the spelling")
    return Problem(file, line or 1, f"rumoca cannot compile the model: {summary}",
                   "fix the Modelica error, or rewrite the construct within cosot's subset")
