"""Read an SSD (SSP 1.0 or 2.0, packaged or bare) into a :class:`System`.

Sub-systems are flattened: a component ``gain`` inside system ``sub`` becomes
the component ``sub_gain``, and every connection is traced through the
sub-systems' connectors down to the component output that drives it (SSP's
start/end say nothing about the direction of data flow; the connector kinds
do). Parameter bindings follow SSP's precedence: within one element the later
binding wins, and a binding higher in the hierarchy wins over a lower one.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from .ssp_params import Binding, annotations, positive, read_binding, read_settings
from .ssp_xml import COSOT, OSP, SSD, Package, open_package, origin, parse_xml, tag
from .limits import check_timing
from .system import Component, ConfigError, Connection, Event, Origin, PortRef, Record, System

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_ELEMENT = re.compile(r"^(.+)\[(\d+)\]$")
FMU_TYPE = "application/x-fmu-sharedlibrary"
TRANSFORMS = ("LinearTransformation", "BooleanMappingTransformation", "IntegerMappingTransformation",
              "EnumerationMappingTransformation")

Path_ = tuple[str, ...]  # an element's path below the top-level system
Endpoint = tuple[Path_, str]  # (owner, connector name)


@dataclass
class _Element:
    path: Path_
    origin: Origin
    connectors: dict[str, str]  # name -> kind
    is_system: bool
    fmu: Path | None = None
    step: float | None = None
    parameters: dict[str, object] = field(default_factory=dict)


def read_ssp(path: str | Path) -> System:
    """An .ssp (zip with SystemStructure.ssd and resources/) or a bare .ssd, as a System ready to run."""
    path = Path(path)
    package = open_package(path)
    system = _Reader(package).read()
    check_timing(system.start_time, system.stop_time, system.step,
                 system.settings_origin or Origin(package.label(package.ssd)))
    return system


class _Reader:
    def __init__(self, package: Package):
        self.package = package
        self.file = package.label(package.ssd)
        self.elements: dict[Path_, _Element] = {}
        self.edges: list[tuple[Endpoint, Endpoint, Origin]] = []
        self.bindings: list[tuple[Path_, Binding]] = []
        self.connector_values: dict[Endpoint, object] = {}

    def where(self, el) -> Origin:
        return origin(self.file, el)

    # ------------------------------------------------------------------ structure

    def read(self) -> System:
        root = parse_xml(self.package.ssd, self.file)
        if root.tag != tag(SSD, "SystemStructureDescription"):
            ns = etree.QName(root).namespace
            raise ConfigError(self.where(root), f"not an SSD: the root element is <{etree.QName(root).localname}> "
                                                f"in namespace '{ns}'; expected ssd:SystemStructureDescription in "
                                                f"'{SSD}' (SSP 1.0 and 2.0 share it)")
        version = root.get("version", "")
        if not version.startswith(("1.", "2.")):
            raise ConfigError(self.where(root), f"SSD version '{version}': only SSP 1.0 and 2.0 are supported")
        top = root.find(tag(SSD, "System"))
        if top is None:
            raise ConfigError(self.where(root), "the SSD has no ssd:System")
        self.walk(top, ())
        self.apply_bindings()
        system = System(name=root.get("name") or self.package.source.stem, source=self.package.source,
                        components=[], connections=[], settings_origin=self.where(top))
        self.experiment(system, root, top)
        names: dict[str, _Element] = {}
        for e in self.elements.values():
            if e.is_system:
                continue
            name = "_".join(e.path)
            dotted = ".".join(e.path)
            if not _IDENT.match(name):
                raise ConfigError(e.origin, f"component name '{dotted}' must be an identifier (letters, digits, _): "
                                            "cosot names signals component.port")
            if name in names:
                raise ConfigError(e.origin, f"component '{dotted}' flattens to '{name}', the name of "
                                            f"'{'.'.join(names[name].path)}' too; rename one of them")
            names[name] = e
            system.components.append(Component(name=name, fmu=str(e.fmu), origin=e.origin, step=e.step,
                                               parameters=e.parameters, path=e.fmu))
        if not system.components:
            raise ConfigError(self.where(top), "the system has no components (FMUs) to run")
        system.connections = self.connections()
        system.events = self.events(top)
        return system

    def walk(self, el, path: Path_) -> None:
        self.elements[path] = _Element(path, self.where(el), self.connectors(el), is_system=True)
        self.collect_bindings(el, path)
        seen: set[str] = set()
        for holder in el.iterfind(tag(SSD, "Elements")):
            for child in holder:
                if not isinstance(child.tag, str):
                    continue
                local = etree.QName(child).localname
                name = child.get("name")
                if not name:
                    raise ConfigError(self.where(child), f"an ssd:{local} without a name")
                if name in seen:
                    raise ConfigError(self.where(child), f"two elements named '{name}' in one system")
                seen.add(name)
                if child.tag == tag(SSD, "Component"):
                    self.component(child, path + (name,))
                elif child.tag == tag(SSD, "System"):
                    self.walk(child, path + (name,))
                else:
                    raise ConfigError(self.where(child), f"ssd:{local} elements are not supported; cosot reads "
                                                         "components (FMUs) and sub-systems")
        for holder in el.iterfind(tag(SSD, "Connections")):
            for c in holder.iterfind(tag(SSD, "Connection")):
                self.connection(c, path)

    def connectors(self, el) -> dict[str, str]:
        out = {}
        for c in el.iterfind(f"{{{SSD}}}Connectors/{{{SSD}}}Connector"):
            name, kind = c.get("name"), c.get("kind")
            if not name or not kind:
                raise ConfigError(self.where(c), "a connector needs a name and a kind")
            out[name] = kind
        return out

    def component(self, el, path: Path_) -> None:
        where = self.where(el)
        dotted = ".".join(path)
        kind = el.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise ConfigError(where, f"component '{dotted}' is of type '{kind}'; only FMUs ({FMU_TYPE}) are "
                                     "supported (nested SSD/SSP components are not)")
        implementation = el.get("implementation", "any")
        if implementation not in ("any", "CoSimulation"):
            raise ConfigError(where, f"component '{dotted}' asks for implementation '{implementation}'; cosot "
                                     "runs FMUs as co-simulation")
        source = el.get("source")
        if source is None:
            raise ConfigError(where, f"component '{dotted}' has no source (the FMU it runs)")
        e = _Element(path, where, self.connectors(el), is_system=False,
                     fmu=self.package.resolve(source, where, f"component '{dotted}': source"))
        for content in annotations(el, "com.opensimulationplatform"):  # libcosim's step of one component
            if content.tag == tag(OSP, "StepSizeHint") and content.get("value"):
                e.step = positive(content.get("value"), self.where(content), "the StepSizeHint")
        for content in annotations(el, "org.cosot"):  # cosot's own wins
            if content.tag == tag(COSOT, "Component") and content.get("step"):
                e.step = positive(content.get("step"), self.where(content), "the component step")
        self.elements[path] = e
        self.collect_bindings(el, path)

    def collect_bindings(self, el, path: Path_) -> None:
        for b in el.iterfind(f"{{{SSD}}}ParameterBindings/{{{SSD}}}ParameterBinding"):
            self.bindings.append((path, read_binding(b, self.package, self.file)))

    def connection(self, el, system: Path_) -> None:
        where = self.where(el)
        for local in TRANSFORMS:
            if el.find(tag(SSD, local)) is not None:
                raise ConfigError(where, f"connection with a {local}: cosot connections carry values unchanged")
        if el.get("startIndices") or el.get("endIndices"):
            raise ConfigError(where, "connections restricted to array indices are not supported; "
                                     "name the element connector (u[2]) instead")
        ends = []
        for side in ("start", "end"):
            name, conn = el.get(f"{side}Element"), el.get(f"{side}Connector")
            if not conn:
                raise ConfigError(where, f"the connection has no {side}Connector")
            owner = system + (name,) if name else system
            e = self.elements.get(owner)
            if e is None:
                raise ConfigError(where, f"the connection's {side}Element '{name}' is not an element of this system")
            if conn not in e.connectors:
                declared = ", ".join(e.connectors) or "none"
                what = f"'{'.'.join(owner)}'" if owner else "the top-level system"
                raise ConfigError(where, f"unknown connector '{conn}': {what} declares no such connector "
                                         f"(declared: {declared})")
            kind = e.connectors[conn]
            allowed = ("input", "output", "parameter")
            if kind not in allowed:
                raise ConfigError(where, f"connector '{conn}' of kind '{kind}': cosot connects input, output and "
                                         "parameter connectors only")
            ends.append((owner, conn))
        self.edges.append((ends[0], ends[1], where))

    # ------------------------------------------------------------------ parameters

    def apply_bindings(self) -> None:
        # innermost first, so that a higher level (applied later) wins; sorted() keeps the file order within a level
        for owner, binding in sorted(self.bindings, key=lambda item: -len(item[0])):
            e = self.elements[owner]
            for name, value in binding.values.items():
                where = binding.origins[name]
                if not e.is_system:
                    _assign(e.parameters, name, value)
                    continue
                target, rest = self.target(owner, name)
                if target is None:
                    scope = f"system '{'.'.join(owner)}'" if owner else "the top-level system"
                    raise ConfigError(where, f"parameter '{name}' names no component variable or connector of {scope}")
                if target.is_system:
                    self.connector_values[(target.path, rest)] = value
                else:
                    _assign(target.parameters, rest, value)

    def target(self, owner: Path_, name: str) -> tuple[_Element | None, str]:
        """A hierarchical parameter name resolved to (component, variable) or (system, connector)."""
        parts = name.split(".")
        node = owner
        for i, part in enumerate(parts):
            child = self.elements.get(node + (part,))
            if child is None or i == len(parts) - 1:
                rest = ".".join(parts[i:])
                here = self.elements[node]
                return (here, rest) if rest in here.connectors else (None, rest)
            if not child.is_system:
                return child, ".".join(parts[i + 1:])
            node = child.path
        return None, name

    # ------------------------------------------------------------------ connections

    def connections(self) -> list[Connection]:
        parent: dict[Endpoint, Endpoint] = {}

        def find(x: Endpoint) -> Endpoint:
            parent.setdefault(x, x)
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        touching: dict[Endpoint, Origin] = {}
        for a, b, where in self.edges:
            parent[find(a)] = find(b)
            touching.setdefault(a, where)
            touching.setdefault(b, where)
        nets: dict[Endpoint, list[Endpoint]] = {}
        for x in list(parent):
            nets.setdefault(find(x), []).append(x)
        out = []
        for members in nets.values():
            comps = [m for m in members if not self.elements[m[0]].is_system]
            drivers = [m for m in comps if self.kind(m) == "output"]
            sinks = [m for m in comps if self.kind(m) in ("input", "parameter")]
            if len(drivers) > 1:
                a, b = (self.dotted(d) for d in drivers[:2])
                raise ConfigError(touching[drivers[1]], f"outputs '{a}' and '{b}' are connected to each other; "
                                                        "an input has one source")
            if drivers:
                src = self.port(drivers[0])
                for s in sinks:
                    if self.kind(s) == "parameter":
                        raise ConfigError(touching[s], f"parameter '{self.dotted(s)}' is fed by output "
                                                       f"'{self.dotted(drivers[0])}'; cosot feeds inputs only")
                    out.append(Connection(src, self.port(s), touching[s]))
                continue
            # no component drives the net: a value bound on a system connector in it sets its inputs
            bound = sorted((m for m in members if m in self.connector_values), key=lambda m: len(m[0]))
            if bound:
                for s in sinks:
                    comp = self.elements[s[0]]
                    _assign(comp.parameters, s[1], self.connector_values[bound[0]])
        out.sort(key=lambda c: (c.origin.line or 0))
        return out

    def kind(self, m: Endpoint) -> str:
        return self.elements[m[0]].connectors[m[1]]

    def dotted(self, m: Endpoint) -> str:
        return ".".join(m[0] + (m[1],))

    def port(self, m: Endpoint) -> PortRef:
        comp, name = "_".join(m[0]), m[1]
        match = _ELEMENT.match(name)
        if match:
            i = int(match.group(2))
            if i < 1:
                raise ConfigError(self.elements[m[0]].origin, f"connector '{name}': element indices start at 1")
            return PortRef(comp, match.group(1), i, i)
        if "[" in name:
            raise ConfigError(self.elements[m[0]].origin, f"connector '{name}': multi-index elements are not "
                                                          "supported; connect FMI 2.0 scalars or whole ports")
        return PortRef(comp, name)

    # ------------------------------------------------------------------ events

    def events(self, top) -> list[Event]:
        out = []
        for content in annotations(top, "org.cosot"):
            if content.tag != tag(COSOT, "Settings"):
                continue
            for el in content.iterfind(tag(COSOT, "Event")):
                where = self.where(el)
                when, once = el.get("when"), el.get("once", "true")
                if not when:
                    raise ConfigError(where, "a cosot:Event without a 'when' condition")
                if once not in ("true", "false"):
                    raise ConfigError(where, f"cosot:Event once='{once}' must be 'true' or 'false'")
                event = Event(when=when, origin=where, name=el.get("name", ""), once=once == "true")
                for child in el:
                    if not isinstance(child.tag, str):
                        continue
                    local = etree.QName(child).localname
                    if child.tag in (tag(COSOT, "Plug"), tag(COSOT, "Unplug")):
                        getattr(event, local.lower()).append(self.event_connection(child))
                    elif child.tag == tag(COSOT, "Set"):
                        event.set[self.event_variable(child)] = self.event_value(child)
                    else:
                        raise ConfigError(self.where(child), f"cosot:{local} in a cosot:Event: expected cosot:Plug, "
                                                             "cosot:Unplug or cosot:Set")
                out.append(event)
        return out

    def event_connection(self, el) -> Connection:
        where = self.where(el)
        ends = []
        for side in ("start", "end"):
            name, conn = el.get(f"{side}Element"), el.get(f"{side}Connector")
            if not name or not conn:
                raise ConfigError(where, f"the event's connection has no {side}Element or {side}Connector")
            e = self.elements.get((name,))
            if e is None or e.is_system:
                raise ConfigError(where, f"the event's {side}Element '{name}' is not a component of the top-level "
                                         "system")
            ends.append(self.port(((name,), conn)))
        return Connection(ends[0], ends[1], where)

    def event_variable(self, el) -> str:
        name = el.get("variable") or ""
        comp, _, var = name.partition(".")
        if not var or (comp,) not in self.elements:
            raise ConfigError(self.where(el), f"cosot:Set variable '{name}' must be component.variable of a "
                                              "component of the top-level system")
        return name

    def event_value(self, el) -> float | list[float]:
        text = el.get("value") or ""
        try:
            values = [float(v) for v in text.split()]
        except ValueError:
            values = []
        if not values or not all(math.isfinite(v) for v in values):
            raise ConfigError(self.where(el), f"cosot:Set value '{text}' must be finite numbers")
        return values[0] if len(values) == 1 else values

    # ------------------------------------------------------------------ settings

    def experiment(self, system: System, root, top) -> None:
        ex = root.find(tag(SSD, "DefaultExperiment"))
        if ex is not None:
            where = self.where(ex)
            system.start_time = _finite(ex.get("startTime", "0"), where, "startTime")
            system.stop_time = _finite(ex.get("stopTime", "1"), where, "stopTime")
            if system.stop_time <= system.start_time:
                raise ConfigError(where, f"stopTime ({system.stop_time}) must be after startTime ({system.start_time})")
        settings = read_settings(top, root, self.file)
        # FMPy's own default when no step is given: 1/100 of the run
        system.step = settings.step or (system.stop_time - system.start_time) / 100
        a = settings.attributes or {}
        where = system.settings_origin
        if a.get("master", "gauss-seidel") not in ("gauss-seidel", "jacobi"):
            raise ConfigError(where, f"cosot master '{a['master']}' must be 'gauss-seidel' or 'jacobi'")
        system.master = a.get("master", system.master)
        if a.get("algebraicLoops", "error") not in ("error", "iterate"):
            raise ConfigError(where, f"cosot algebraicLoops '{a['algebraicLoops']}' must be 'error' or 'iterate'")
        system.algebraic_loops = a.get("algebraicLoops", system.algebraic_loops)
        if "order" in a:
            system.order = a["order"].split()
        if "tolerance" in a:
            system.tolerance = positive(a["tolerance"], where, "the cosot tolerance")
        if "maxIterations" in a:
            system.max_iterations = max(1, int(positive(a["maxIterations"], where, "maxIterations")))
        r = settings.record
        if r is not None:
            system.record = Record(signals=r.get("signals", "*").split(), format=r.get("format", "parquet"),
                                   interval=positive(r["interval"], where, "the record interval")
                                   if "interval" in r else None,
                                   rerun=r.get("rerun", "true") == "true")


def _assign(parameters: dict[str, object], key: str, value) -> None:
    """Set a parameter so that it is applied after everything it overrides (dict order is the apply order)."""
    parameters.pop(key, None)
    if "[" not in key:  # a whole vector replaces values given for its elements
        for k in [k for k in parameters if k.startswith(key + "[")]:
            del parameters[k]
    parameters[key] = value


def _finite(text: str, where: Origin, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(where, f"{what} '{text}' is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(where, f"{what} must be finite, got '{text}'")
    return value
