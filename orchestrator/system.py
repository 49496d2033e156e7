"""The system model a graph description file describes: components, connections, events, recording.

A TOML graph file (see the README for the format) and an SSP file are both
read into a :class:`System`; everything downstream (checks, ordering, the
master) works on it. Each item keeps where it came from (:class:`Origin`) so
that an error names the file and line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path


@dataclass(frozen=True)
class Origin:
    file: str
    line: int | None = None

    def __str__(self) -> str:
        return f"{self.file}:{self.line}" if self.line else self.file


class ConfigError(ValueError):
    """A graph description that cannot run; str() is one line: 'file:line: what is wrong'."""

    def __init__(self, origin: Origin | None, message: str):
        self.origin = origin
        message = re.sub(r"\s*[\r\n]+\s*", " ", str(message)).strip()  # one line, whatever a parser said
        self.message = message
        super().__init__(f"{origin}: {message}" if origin else message)


_REF = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\.([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)(?::(\d+))?\])?\s*$")


@dataclass(frozen=True)
class PortRef:
    """``comp.port``, ``comp.port[i]`` or ``comp.port[i:j]`` (1-based, inclusive)."""

    component: str
    port: str
    first: int | None = None  # 1-based
    last: int | None = None

    @classmethod
    def parse(cls, text: str, origin: Origin) -> "PortRef":
        m = _REF.match(text) if isinstance(text, str) else None
        if not m:
            raise ConfigError(origin, f"'{text}' is not a port reference; write component.port, "
                                      "component.port[i] or component.port[i:j]")
        first = int(m.group(3)) if m.group(3) else None
        last = int(m.group(4)) if m.group(4) else first
        if first is not None and (first < 1 or last < first):
            raise ConfigError(origin, f"'{text}': index ranges are 1-based and increasing")
        return cls(m.group(1), m.group(2), first, last)

    @property
    def local(self) -> str:
        """The reference without its component: ``port``, ``port[i]`` or ``port[i:j]``."""
        if self.first is None:
            return self.port
        if self.first == self.last:
            return f"{self.port}[{self.first}]"
        return f"{self.port}[{self.first}:{self.last}]"

    def __str__(self) -> str:
        return f"{self.component}.{self.local}"


_KEY = re.compile(r"^(.+)\[(\d+)\]$")


@dataclass(frozen=True)
class ParamKey:
    """A parameter or input of one component as a graph file names it: ``name`` or ``name[i]`` (1-based).

    Any other text is a whole name (FMU variable names need not be identifiers).
    """

    name: str
    element: int | None = None  # 1-based

    @classmethod
    def parse(cls, text: str) -> "ParamKey":
        m = _KEY.match(text)
        return cls(m.group(1), int(m.group(2))) if m else cls(text)

    def __str__(self) -> str:
        return self.name if self.element is None else f"{self.name}[{self.element}]"


@dataclass
class Component:
    name: str
    fmu: str  # an entity name (looked up in the build folder) or a path
    origin: Origin
    fmi: int | None = None  # 2 or 3; default: 3 if built by cosot, else the FMU's own
    step: float | None = None  # communication step [s]; default: the macro step
    parameters: dict[str, object] = field(default_factory=dict)
    parameter_origins: dict[str, Origin] = field(default_factory=dict)
    commands: str | None = None  # entity-specific command string (paper 000's `parsecmd`)
    commands_origin: Origin | None = None
    path: Path | None = None  # resolved .fmu path (set by the loader)


@dataclass
class Connection:
    source: PortRef
    target: PortRef
    origin: Origin

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"


@dataclass
class Event:
    """When `when` turns true (a rising edge), set values and plug/unplug connections."""

    when: str
    origin: Origin
    set: dict[str, object] = field(default_factory=dict)
    plug: list[Connection] = field(default_factory=list)
    unplug: list[Connection] = field(default_factory=list)
    once: bool = True
    name: str = ""


@dataclass
class Record:
    signals: list[str] = field(default_factory=lambda: ["*"])  # patterns: "pg.*", "robot.q", "*"
    format: str = "parquet"  # or "csv"
    interval: float | None = None  # [s]; default: every macro step
    rerun: bool = True
    signals_origin: "Origin | None" = None  # where the patterns were written


@dataclass
class System:
    name: str
    source: Path
    components: list[Component]
    connections: list[Connection]
    events: list[Event] = field(default_factory=list)
    record: Record = field(default_factory=Record)
    start_time: float = 0.0
    stop_time: float = 1.0
    step: float = 0.005
    master: str = "gauss-seidel"  # or "jacobi"
    order: list[str] | None = None  # explicit Gauss-Seidel order
    algebraic_loops: str = "error"  # or "iterate"
    tolerance: float = 1e-10
    max_iterations: int = 50
    settings_origin: Origin | None = None
    includes: list[Path] = field(default_factory=list)  # parameter files the graph file includes

    def copy(self) -> "System":
        """A copy whose settings and components can change without touching this one
        (connections and events are shared: nothing downstream modifies them)."""
        components = [replace(c, parameters=dict(c.parameters), parameter_origins=dict(c.parameter_origins))
                      for c in self.components]
        return replace(self, components=components, connections=list(self.connections), events=list(self.events),
                       record=replace(self.record, signals=list(self.record.signals)),
                       order=list(self.order) if self.order is not None else None)

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)
