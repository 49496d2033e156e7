"""Structural checks: the Modelica constructs cosot refuses before translating.

Some constructs vanish from rumoca's DAE (an algorithm section becomes plain
residual equations), so the checks read the flat model (``to_dict("flat")``)
as well as the DAE.  Each finding is a :class:`Problem` with file and line.
"""

from __future__ import annotations

from ._ir import Ir, Problem, kind_of

_EVENTS = ("cosot wraps the model in a fixed-step integrator without event handling; "
           "use if-expressions for piecewise behaviour")


def _first_span(item) -> dict | None:
    """The first source span found in a flat-model record (depth first)."""
    if isinstance(item, dict):
        span = item.get("span")
        if isinstance(span, dict) and "start" in span:
            return span
        for value in item.values():
            found = _first_span(value)
            if found:
                return found
    elif isinstance(item, list):
        for value in item:
            found = _first_span(value)
            if found:
                return found
    return None


def _flat_problems(ir: Ir, flat: dict) -> list[Problem]:
    rules = [
        ("algorithms", "algorithm section is not supported",
         "write the assignments as equations"),
        ("initial_algorithms", "initial algorithm section is not supported",
         "give start values with start attributes instead"),
        ("when_chains", "when-clause is not supported", _EVENTS),
        ("initial_equations", "initial equation is not supported",
         "give start values with start attributes instead"),
        ("initial_structured_equations", "initial equation is not supported",
         "give start values with start attributes instead"),
        ("assert_equations", "assert() is not supported",
         "state valid ranges with min/max attributes instead"),
    ]
    problems = []
    for key, what, hint in rules:
        for item in flat.get(key) or []:
            span = _first_span(item.get("statements") or item) if isinstance(item, dict) \
                else _first_span(item)
            problems.append(ir.problem({"span": span} if span else None, what, hint))
    return problems


def _variable_problems(ir: Ir) -> list[Problem]:
    problems = []
    for var_id, var in enumerate(ir.variables):
        attrs = var["attributes"]
        where = var.get("declaration")
        role, name = var["role"], var["name"]
        if role in ("discrete_real", "discrete_value"):
            kind = "discrete" if role == "discrete_real" else \
                ir.scalar_type(var_id).capitalize()
            problems.append(ir.problem(where, f"{kind} variable '{name}' is not supported",
                                       "only continuous Real variables, parameters and "
                                       "constants can be translated"))
        elif role not in ("parameter", "constant", "state", "algebraic", "output", "input"):
            problems.append(ir.problem(where, f"variable '{name}' with role '{role}' is not "
                                       "supported", "declare it as a Real variable, a "
                                       "parameter or a constant"))
        elif role == "parameter" and attrs.get("fixed") in ([False], False):
            problems.append(ir.problem(where, f"parameter '{name}' with fixed = false is not "
                                       "supported", "give the parameter a binding equation"))
        elif role in ("state", "algebraic", "output", "input") and \
                ir.scalar_type(var_id) != "real":
            problems.append(ir.problem(where, f"non-Real variable '{name}' is not supported",
                                       "only Real variables can be continuous"))
    return problems


def _dae_event_problems(ir: Ir) -> list[Problem]:
    """Event machinery left in the DAE; reported only when the flat model did not
    already explain it (a when-clause shows up in several of these lists)."""
    history = "cosot keeps no signal history; model the lag with a state instead"
    labels = {
        "discrete_real_equations": ("discrete equation (when-clause)", _EVENTS),
        "discrete_value_owners": ("discrete equation", _EVENTS),
        "event_actions": ("event action (reinit, assert, terminate)", _EVENTS),
        "model_event_transactions": ("event transaction", _EVENTS),
        "clocks": ("clocked partition", _EVENTS),
        "previous_values": ("previous()", history),
        "delays": ("delay()", history),
        "terminals": ("terminal()", _EVENTS),
    }
    problems = []
    for key, (what, hint) in labels.items():
        for item in ir.storage.get(key) or []:
            problems.append(ir.problem(item.get("provenance") if isinstance(item, dict)
                                       else None, f"{what} is not supported", hint))
    for op in ir.storage.get("initialization_equation_operations") or []:
        _, payload = kind_of(op)
        problems.append(ir.problem(payload.get("provenance"), "initial equation is not "
                                   "supported", "give start values with start attributes "
                                   "instead"))
    return problems


def check(ir: Ir, flat: dict) -> list[Problem]:
    """Every structural reason the model is outside the subset (empty if none)."""
    problems = _flat_problems(ir, flat) + _variable_problems(ir)
    if not problems:
        problems = _dae_event_problems(ir)
    return problems
