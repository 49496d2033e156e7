"""Reader for rumoca's flattened DAE (``Model.to_dict("dae")``, schema version 43).

The IR stores every expression once in a flat node list.  Nodes that take a
variable number of arguments (``array``, ``builtin``, ``conditional``, ...)
carry only an ``operand_count``; their arguments are the next slice of the
shared ``operands`` list, allocated in node order.  ``index`` nodes take their
subscripts from the shared ``subscripts`` list the same way.  This module turns
those implicit offsets into explicit argument lists and maps the byte-offset
source spans onto file names and line numbers, so the rest of the translator
never sees the storage layout.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Iterator

SCHEMA_VERSION = 43


@dataclass(frozen=True)
class Problem:
    """One reason a model falls outside the accepted subset."""

    file: str
    line: int
    what: str
    hint: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.what} ({self.hint})"


class ModelicaSubsetError(Exception):
    """The model uses Modelica that cosot cannot translate to casadi.

    The message is ``"<file>:<line>: <what is not supported> (<hint>)"``, one
    line per problem found, sorted by position.  ``problems`` holds them as
    :class:`Problem` records; ``file`` and ``line`` are those of the first.
    """

    def __init__(self, problems: list[Problem]):
        self.problems = sorted(problems, key=lambda p: (p.file, p.line))
        first = self.problems[0]
        self.file, self.line = first.file, first.line
        super().__init__("\n".join(str(p) for p in self.problems))


class Unsupported(Exception):
    """Raised deep inside the translator; the caller adds file and line."""

    def __init__(self, what: str, hint: str):
        super().__init__(what)
        self.what, self.hint = what, hint


def kind_of(node: Any) -> tuple[str, Any]:
    """Split an IR node ``{"kind": payload}`` (or a bare ``"kind"``) in two."""
    if isinstance(node, dict):
        ((kind, payload),) = node.items()
        return kind, payload
    return str(node), None


class Ir:
    """Random access to one flattened DAE, with source locations.

    ``dae`` is the dictionary from ``Model.to_dict("dae")``; ``fallback_file``
    names the model file for spans that point nowhere (generated items).
    """

    def __init__(self, dae: dict, fallback_file: str):
        version = dae.get("schema_version")
        if version != SCHEMA_VERSION:
            raise RuntimeError(
                f"rumoca produced DAE schema version {version}, but cosot's Modelica "
                f"translator reads version {SCHEMA_VERSION} (rumoca 0.10.2); install "
                f"the pinned rumoca version")
        self.storage = dae["storage"]
        self.fallback_file = fallback_file
        self._sources = {sid: (name, text.encode("utf-8"))
                         for sid, name, text in dae["source_map"]["files"]}
        exprs = self.storage["expressions"]
        self.nodes: list = exprs["nodes"]
        self._operands: list[int] = exprs["operands"]
        self._subscripts: list[dict] = exprs["subscripts"]
        self._operand_start: list[int] = []
        self._subscript_start: list[int] = []
        next_operand = next_subscript = 0
        for node in self.nodes:
            self._operand_start.append(next_operand)
            self._subscript_start.append(next_subscript)
            _, payload = kind_of(node)
            if isinstance(payload, dict):
                next_operand += payload.get("operand_count", 0)
                next_subscript += payload.get("subscript_count", 0)
        if next_operand != len(self._operands) or next_subscript != len(self._subscripts):
            raise RuntimeError("rumoca DAE expression storage is not laid out as expected "
                               "(operand or subscript counts do not add up)")
        self.variables: list[dict] = self.storage["variables"]
        self.value_types: list[dict] = self.storage["value_types"]
        self.domains: list[dict] = self.storage["domains"]

    # -- expressions -----------------------------------------------------------------
    def operands(self, node_id: int) -> list[int]:
        """Argument node ids of a variadic node (``array``, ``builtin``, ...)."""
        _, payload = kind_of(self.nodes[node_id])
        start = self._operand_start[node_id]
        return self._operands[start:start + payload.get("operand_count", 0)]

    def subscripts(self, node_id: int) -> list[dict]:
        """Subscript records (``{"kind": ..., "provenance": ...}``) of an ``index`` node."""
        _, payload = kind_of(self.nodes[node_id])
        start = self._subscript_start[node_id]
        return self._subscripts[start:start + payload["subscript_count"]]

    def children(self, node_id: int) -> Iterator[int]:
        """Every node id an expression node refers to (for walks over the DAG)."""
        kind, payload = kind_of(self.nodes[node_id])
        if not isinstance(payload, dict):
            return
        for key in ("lhs", "rhs", "operand", "base", "start_expression",
                    "explicit_step_expression", "stop_expression", "body"):
            if isinstance(payload.get(key), int):
                yield payload[key]
        if "operand_count" in payload:
            yield from self.operands(node_id)
        if kind == "index":
            for sub in self.subscripts(node_id):
                sub_kind, sub_payload = kind_of(sub["kind"])
                if isinstance(sub_payload, int):
                    yield sub_payload

    # -- variables -------------------------------------------------------------------
    def dims(self, var_id: int) -> tuple[int, ...]:
        return tuple(self.value_types[self.variables[var_id]["value_type"]]["dimensions"])

    def scalar_type(self, var_id: int) -> str:
        return self.value_types[self.variables[var_id]["value_type"]]["scalar"]

    # -- domains ---------------------------------------------------------------------
    def binders(self, domain_id: int) -> list[tuple[tuple[int, int], range]]:
        """``((domain, ordinal), values)`` of a domain's binders, outermost first,
        parents' binders before the domain's own."""
        chain = []
        while domain_id is not None:
            entry = self.domains[domain_id]
            chain.append(domain_id)
            domain_id = entry["parent"]
        out = []
        for did in reversed(chain):
            for ordinal, b in enumerate(self.domains[did]["domain"]["binders"]):
                step = b["step"]
                out.append(((did, ordinal),
                            range(b["lower"], b["upper"] + (1 if step > 0 else -1), step)))
        return out

    # -- source locations ------------------------------------------------------------
    def where(self, provenance: dict | None) -> tuple[str, int]:
        """``(file, line)`` of a provenance record or span; the model file, line 1,
        when the IR has no usable span."""
        span = provenance.get("span", provenance) if provenance else None
        if not span or span.get("source") not in self._sources:
            return self.fallback_file, 1
        name, text = self._sources[span["source"]]
        return name, text[:span["start"]].count(b"\n") + 1

    def span_text(self, provenance: dict | None) -> str:
        span = provenance.get("span") if provenance else None
        if not span or span.get("source") not in self._sources:
            return ""
        _, text = self._sources[span["source"]]
        return text[span["start"]:span["end"]].decode("utf-8", "replace")

    def where_equation(self, provenance: dict, body: int) -> tuple[str, int]:
        """Location of an equation.  rumoca points the span of a for-loop body at the
        loop variable; the subscripts inside the body still carry their own spans,
        so the earliest of those names the body's line."""
        file, line = self.where(provenance)
        if not re.fullmatch(r"\s*\w+\s*", self.span_text(provenance)):
            return file, line
        start = provenance["span"]["start"]
        best = None
        stack, seen = [body], set()
        while stack:
            node_id = stack.pop()
            if node_id in seen:
                continue
            seen.add(node_id)
            if kind_of(self.nodes[node_id])[0] == "index":
                for sub in self.subscripts(node_id):
                    span = (sub.get("provenance") or {}).get("span")
                    if (span and span["source"] == provenance["span"]["source"]
                            and span["start"] > start and (best is None or span["start"] < best)):
                        best = span["start"]
            stack.extend(self.children(node_id))
        if best is None:
            return file, line
        return self.where({"span": {**provenance["span"], "start": best}})

    def problem(self, provenance: dict | None, what: str, hint: str) -> Problem:
        file, line = self.where(provenance)
        return Problem(file, line, what, hint)


def element_names(name: str, dims: tuple[int, ...]) -> list[str]:
    """Modelica names of an array's scalars in row-major order: ``x[1,1]``, ``x[1,2]``, ..."""
    if not dims:
        return [name]
    names = [""]
    for extent in dims:
        names = [f"{prefix},{i}" if prefix else str(i) for prefix in names
                 for i in range(1, extent + 1)]
    return [f"{name}[{index}]" for index in names]
