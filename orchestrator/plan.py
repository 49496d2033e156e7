"""Resolve a System against its FMUs: every check done once, every buffer laid out before the run.

The master moves values through one vector ``V``: first every component's
outputs (component after component, in port order), then one constant slot
per element of each connected input port. A component's input buffer is
``take(V, gather)``; an element that is plugged reads a component output,
one that is not (never plugged, or unplugged by an event) reads its constant
slot, which holds its start value, the last value it received, or a value an
event set.

Ports of every FMI type travel through V (values.py): a Float64 or Float32 value
as a double, an integer, Boolean or Enumeration value as its 64-bit integer
pattern. Per component the Float64 inputs and outputs come first (one batched
SetReal/GetReal, SetFloat64/GetFloat64: the fast path), then one
:class:`Channel` per other kind (SetInteger, SetInt8, ...), converting between
the slots and the FMU's own type.
"""

from __future__ import annotations

import difflib
import fnmatch
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .fmu import FMUError, Port, Slave, discard, load_model, open_slave, read_ports
from .system import Component, ConfigError, Connection, Origin, ParamKey, PortRef, System
from .values import KINDS, Kind, article, coerce, type_label


@dataclass
class Element:
    """One scalar of a port: where it sits in its FMU's value list."""

    port: Port
    index: int  # 0-based within the port


@dataclass
class Setting:
    """A parameter or input start value resolved against its port: ``values`` for the 0-based ``elements``."""

    key: ParamKey
    port: Port
    elements: list[int]
    values: list  # of the port's kind: floats, ints, bools, str, bytes
    origin: Origin


CHANNEL_DTYPES = {1: np.float32, 2: np.int8, 3: np.uint8, 4: np.int16, 5: np.uint16, 6: np.int32, 7: np.uint32,
                  8: np.int64, 9: np.uint64, 10: np.bool_, 11: np.int32}
"""stepper.c's cs_kind -> the numpy type of the FMU's values (10: an FMI 3.0 bool, 11: an FMI 2.0 fmi2Boolean)"""


@dataclass(eq=False)
class Channel:
    """The values of one kind other than Float64 that a unit sets before each doStep (its connected inputs of
    that kind) or reads after it (its outputs of that kind), converted between V's slots and the FMU's own
    type in ``buf`` (stepper.c's cs_chan). ``offset``: the first position in the unit's input buffer (an input
    channel) or in V (an output channel)."""

    kind: Kind
    code: int  # stepper.c's cs_kind
    output: bool
    vrs: np.ndarray  # uint32
    n: int  # values
    offset: int
    buf: np.ndarray
    fn: object = None  # the binary's Set (input) or Get (output) for the kind


@dataclass
class Unit:
    comp: Component
    slave: Slave
    ports: dict[str, Port]
    rate: int = 1  # steps every `rate` macro steps
    out_ports: list[Port] = field(default_factory=list)  # the carried outputs: Float64 first, then by kind
    out_vrs: np.ndarray = None  # of the Float64 outputs
    out_offset: int = 0  # into V
    n_out: int = 0  # values in V, every kind
    n_out_f64: int = 0  # of them Float64 (the first)
    in_ports: list[Port] = field(default_factory=list)  # connected (or pluggable) input ports, Float64 first
    in_vrs: np.ndarray = None  # of the Float64 inputs
    in_offset: dict[str, int] = field(default_factory=dict)  # port -> first position in the input buffer
    n_in: int = 0  # values in the input buffer, every kind
    n_in_f64: int = 0  # of them Float64 (the first)
    channels: list[Channel] = field(default_factory=list)  # the other kinds: input channels, then output ones
    gather: np.ndarray = None  # indices into V, one per input-buffer position
    ubuf: np.ndarray = None
    feedthrough: dict[str, set[str]] = field(default_factory=dict)  # output port -> input ports
    settings: list[Setting] = field(default_factory=list)  # comp.parameters, parsed, in their order
    wall: float = 0.0
    step_multiple_of: str | None = None  # a parameter its communication step must be a multiple of
    fall_indicator: str | None = None  # an output >= 0.5 once the robot fell (cosot's FallIndicator annotation)

    @property
    def name(self) -> str:
        return self.comp.name

    def out_position(self, port: Port) -> int:
        """Where the output ``port``'s first element sits in V."""
        offset = self.out_offset
        for p in self.out_ports:
            if p is port:
                return offset
            offset += p.size
        raise KeyError(port.name)


@dataclass
class Link:
    """A connection resolved to positions: V[src] feeds unit `dst`'s input buffer at `dst_pos`."""

    conn: Connection
    src_unit: int
    dst_unit: int
    src: np.ndarray
    dst_pos: np.ndarray
    src_port: str
    dst_port: str


@dataclass
class Plan:
    system: System
    units: list[Unit]
    links: list[Link]  # the initially plugged connections
    n_values: int  # size of V
    const_offset: dict[tuple[int, int], int]  # (unit, input position) -> constant slot in V
    signal_names: list[str]  # names of V's output part, "comp.port[i]"
    signals: list[PortRef]  # the same, parsed
    unzip_dirs: list[str] = field(default_factory=list)  # removed when the run ends
    slot_kinds: list[Kind] = field(default_factory=list)  # the kind of every slot of V (outputs, then constants)

    @property
    def signal_kinds(self) -> list[Kind]:
        """The kind of each signal (as signal_names)."""
        return self.slot_kinds[: len(self.signal_names)]

    def unit(self, name: str) -> Unit:
        for u in self.units:
            if u.name == name:
                return u
        raise KeyError(name)

    def link(self, conn: Connection) -> Link:
        """A connection (checked at load) resolved to positions."""
        index = {u.name: i for i, u in enumerate(self.units)}
        si, di = index[conn.source.component], index[conn.target.component]
        su, du = self.units[si], self.units[di]
        return resolve_link(conn, su, su.ports[conn.source.port], si, du, du.ports[conn.target.port], di)


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=3)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def element_names(port: Port) -> list[str]:
    return [port.name] if port.size == 1 else [f"{port.name}[{i + 1}]" for i in range(port.size)]


def element_refs(component: str, port: Port) -> list[PortRef]:
    """One reference per element, named like element_names."""
    if port.size == 1:
        return [PortRef(component, port.name)]
    return [PortRef(component, port.name, i, i) for i in range(1, port.size + 1)]


def resolve_fmu(comp: Component, build_root: Path, base: Path) -> Path:
    """An entity name is looked up in the build folder (FMI 3.0 unless fmi = 2); else a path."""
    text = comp.fmu
    if text.endswith(".fmu") or "/" in text:
        path = Path(text)
        return path if path.is_absolute() else (base / path).resolve()
    version = comp.fmi or 3
    return build_root / f"fmi{version}" / f"{text}.fmu"


def _load_units(system: System, build_root: Path, unzip_dirs: list[str], kept=None) -> list[Unit]:
    """Each distinct FMU is extracted once and its instances share the folder, unless it says it can
    be instantiated only once per process (then every instance gets its own copy of the binary).
    ``kept`` (orchestrator/sweep.py's KeptFMUs): a component's FMU loaded by an earlier plan is taken from
    it (model description, folder and instance, no extraction nor loading), one loaded now is added to it."""
    units = []
    extracted: dict[Path, tuple] = {}
    for comp in system.components:
        path = comp.path or resolve_fmu(comp, build_root, system.source.parent)
        if not path.exists():
            hint = ""
            if not comp.fmu.endswith(".fmu") and "/" not in comp.fmu:  # an entity name
                built = sorted({f.stem for f in build_root.glob("fmi*/*.fmu")})
                close = difflib.get_close_matches(comp.fmu, built, n=1)
                hint = (f"; did you mean '{close[0]}'?" if close else
                        f" (if '{comp.fmu}' is a cosot entity, build it with `cosot build {comp.fmu}`)")
            raise ConfigError(comp.origin, f"component '{comp.name}': FMU not found: {path}{hint}")
        reused = kept.reuse(comp.name, path) if kept is not None else None
        try:
            if reused is not None:
                md, unzipdir, slave = reused
            elif path.resolve() in extracted:
                md, unzipdir = extracted[path.resolve()]
            else:
                md, unzipdir, owned = load_model(path)
                if md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
                    if not owned:  # its own copy of the binary, not the shared cache's
                        md, unzipdir, owned = load_model(path, private=True)
                else:
                    extracted[path.resolve()] = (md, unzipdir)
                if owned:
                    unzip_dirs.append(unzipdir)
        except FMUError as exc:
            raise ConfigError(comp.origin, f"component '{comp.name}': {exc}") from None
        version = int(md.fmiVersion[0])
        if comp.fmi and comp.fmi != version:
            raise ConfigError(comp.origin, f"component '{comp.name}': fmi = {comp.fmi} but {path.name} is FMI {version}.0")
        comp.path = path
        ports = read_ports(md)
        try:
            if reused is None:
                slave = open_slave(comp.name, path, unzipdir, md)
        except FMUError as exc:
            discard(unzipdir)  # a refused FMU leaves no extraction (its cache entry included)
            raise ConfigError(comp.origin, f"component '{comp.name}': {exc}") from None
        if kept is not None and reused is None:  # the kept FMUs own its private folder from now on
            kept.add(comp.name, path, md, unzipdir, slave, unzip_dirs)
        annotations = cosot_annotations(unzipdir)
        unit = Unit(comp=comp, slave=slave, ports=ports, step_multiple_of=annotations.get("StepMultipleOf"),
                    fall_indicator=annotations.get("FallIndicator"))
        unit.out_ports = by_kind([p for p in ports.values() if p.causality == "output" and p.kind.carried])
        _feedthrough(unit, md)
        units.append(unit)
    return units


def by_kind(ports: list[Port]) -> list[Port]:
    """Float64 ports first (the fast path's), then the others grouped by kind (one channel each), each group in
    the FMU's order."""
    return sorted(ports, key=lambda p: p.kind.code)


ANNOTATIONS = {"StepMultipleOf": "parameter", "FallIndicator": "output"}
"""cosot's vendor annotations the orchestrator reads: element -> the attribute naming a variable."""


def cosot_annotations(unzipdir: str) -> dict[str, str]:
    """The variables a cosot FMU names in its vendor annotations (FMI 2.0 VendorAnnotations/Tool[@name='cosot'],
    FMI 3.0 Annotations/Annotation[@type='cosot']), by element of :data:`ANNOTATIONS`: ``StepMultipleOf``, the
    parameter every communication step must be a whole multiple of; ``FallIndicator``, the output that is
    >= 0.5 once the robot has fallen. {} for an FMU with none."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(Path(unzipdir) / "modelDescription.xml").getroot()  # checked: no DOCTYPE, size bounded
    except (OSError, ET.ParseError):
        return {}
    found: dict[str, str] = {}
    for tool in [*root.findall("VendorAnnotations/Tool[@name='cosot']"),
                 *root.findall("Annotations/Annotation[@type='cosot']")]:
        for name, attribute in ANNOTATIONS.items():
            el = tool.find(f".//{name}")  # FMI 2.0 nests them in one element (a Tool holds one)
            if name not in found and el is not None and el.get(attribute):
                found[name] = el.get(attribute)
    return found


def _check_step_multiples(units: list[Unit], macro_step: float) -> None:
    """A component whose FMU declares StepMultipleOf: its step is a whole multiple of that parameter's value."""
    for u in units:
        name = u.step_multiple_of
        port = u.ports.get(name) if name else None
        if port is None or port.size != 1:
            continue
        value, origin = port.start[0], u.comp.origin
        for s in u.settings:
            if s.port is port:
                value, origin = s.values[0], s.origin
        if value is None or not value > 0:
            continue
        h = macro_step * u.rate
        k = h / value
        if not math.isfinite(k) or round(k) < 1 or abs(k - round(k)) > 1e-9 * k:
            raise ConfigError(origin, f"component '{u.name}': its step {h:g} s is not a whole multiple of its "
                                      f"parameter '{name}' = {value:g} s (each doStep runs whole steps of "
                                      f"'{name}'); choose a '{name}' that divides {h:g} s")


def _feedthrough(unit: Unit, md) -> None:
    inputs = {p.name for p in unit.ports.values() if p.causality == "input"}
    base = {}
    for port in unit.ports.values():
        base.update({n: port.name for n in element_names(port)})
        base[port.name] = port.name
    for out in md.outputs:
        name = base.get(out.variable.name, out.variable.name)
        deps = unit.feedthrough.setdefault(name, set())
        if out.dependencies is None:  # not declared: depends on every input
            deps |= inputs
        else:
            deps |= {base.get(v.name, v.name) for v in out.dependencies if base.get(v.name, v.name) in inputs}


def _port(units_by_name: dict[str, Unit], ref: PortRef, origin: Origin, causality: str) -> tuple[Unit, Port]:
    unit = units_by_name.get(ref.component)
    if unit is None:
        raise ConfigError(origin, f"unknown component '{ref.component}' in '{ref}'{_suggest(ref.component, units_by_name)}")
    port = unit.ports.get(ref.port)
    if port is None:
        wanted = [p.name for p in unit.ports.values() if p.causality == causality]
        raise ConfigError(origin, f"'{ref.component}' has no {causality} '{ref.port}'{_suggest(ref.port, wanted)}")
    if port.causality != causality:
        raise ConfigError(origin, f"'{ref.component}.{ref.port}' is an {port.causality}, not an {causality}")
    if not port.kind.carried:
        raise ConfigError(origin, f"'{ref}' is {article(type_label(port))}; {port.type} ports cannot be connected "
                                  "(cosot carries numbers, Booleans and Enumerations between FMUs); set it as a "
                                  "parameter instead")
    if ref.first is not None and ref.last > port.size:
        raise ConfigError(origin, f"'{ref}' is out of range: '{ref.component}.{ref.port}' has {port.size} elements")
    return unit, port


def element_range(ref: PortRef, port: Port) -> range:
    """The 0-based elements of ``port`` that ``ref`` names."""
    return range(0, port.size) if ref.first is None else range(ref.first - 1, ref.last)


def resolve_link(conn: Connection, su: Unit, sp: Port, src_unit: int, du: Unit, dp: Port, dst_unit: int) -> Link:
    """The link of a checked connection from output ``sp`` of ``su`` to input ``dp`` of ``du``."""
    start = su.out_position(sp)
    src = np.array([start + k for k in element_range(conn.source, sp)], dtype=np.intp)
    dst = np.array([du.in_offset[dp.name] + k for k in element_range(conn.target, dp)], dtype=np.intp)
    return Link(conn, src_unit, dst_unit, src, dst, sp.name, dp.name)


def check_connection(units_by_name, conn: Connection):
    su, sp = _port(units_by_name, conn.source, conn.origin, "output")
    du, dp = _port(units_by_name, conn.target, conn.origin, "input")
    si, di = element_range(conn.source, sp), element_range(conn.target, dp)
    if len(si) != len(di):
        raise ConfigError(conn.origin, f"size mismatch in '{conn}': {len(si)} values feed {len(di)}")
    problem = type_problem(sp, dp)
    if problem:
        raise ConfigError(conn.origin, f"type mismatch in '{conn}': '{conn.source}' is "
                                       f"{article(type_label(sp))} and '{conn.target}' is "
                                       f"{article(type_label(dp))}; {problem}")
    if sp.unit and dp.unit and sp.unit != dp.unit:
        raise ConfigError(conn.origin, f"unit mismatch in '{conn}': '{sp.unit}' feeds '{dp.unit}'")
    if su is du:
        raise ConfigError(conn.origin, f"'{conn}' connects '{su.name}' to itself")
    return su, sp, si, du, dp, di


def _value_range(port: Port) -> tuple[int, int]:
    """The integers an integer-like port may hold: an Enumeration's item values, else its kind's range."""
    if port.items:
        return min(port.items.values()), max(port.items.values())
    return port.kind.lo, port.kind.hi


def type_problem(sp: Port, dp: Port) -> str | None:
    """Why output ``sp`` cannot feed input ``dp`` (None: it can). Connections join like types: a Float (64 or
    32) feeds a Float (a Float64 into a Float32 is rounded to the nearest Float32); an integer feeds an integer
    whose range holds every value of its own (Int8 -> Int16, UInt16 -> Int32, Integer -> Int64; not UInt16 ->
    Int16); a Boolean feeds a Boolean; an Enumeration feeds the same Enumeration (the same items) or an
    integer that holds all its items' values; nothing else (a Real -> an Integer, an Integer -> a Real, a
    Boolean -> an Integer, an integer -> an Enumeration)."""
    a, b = sp.kind.family, dp.kind.family
    like = "connections join like types"
    if a == "float" and b == "float":
        return None
    if a == "bool" and b == "bool":
        return None
    if a == "int" and b == "int":
        if dp.items is not None:
            if sp.items is not None and sp.items == dp.items:
                return None
            if sp.items is not None:
                return f"{like}: an Enumeration feeds the same Enumeration (the same items)"
            return f"{like}: an integer need not be one of an Enumeration's items"
        lo, hi = _value_range(sp)
        if dp.kind.lo <= lo and hi <= dp.kind.hi:
            return None
        return (f"{like}: the values of {type_label(sp)} ({lo} to {hi}) do not all fit {dp.kind.name} "
                f"({dp.kind.lo} to {dp.kind.hi}); connect it to a wider integer")
    if a == "float" and b in ("int", "bool"):
        return f"{like}: a Float is not converted to {article(type_label(dp))} (no rounding on a connection)"
    return f"{like} (a Float to a Float, an integer to a wide-enough integer, a Boolean to a Boolean, an " \
           "Enumeration to the same Enumeration)"


def _apply_commands(units: list[Unit], parsers: dict) -> None:
    """parsecmd: an entity's own command language turned into parameter values by the parser
    registered for its model name; explicit `parameters` win over commands."""
    for u in units:
        if u.comp.commands is None:
            continue
        model = u.slave.md.modelName
        parser = parsers.get(model)
        if parser is None:
            known = ", ".join(sorted(parsers)) or "none"
            raise ConfigError(u.comp.commands_origin, f"component '{u.name}': no command parser for model "
                                                      f"'{model}' (parsecmd is known for: {known})")
        try:
            values = parser(u.comp.commands)
        except ValueError as exc:
            raise ConfigError(u.comp.commands_origin, f"component '{u.name}': parsecmd: {exc}") from None
        for key, value in values.items():
            if key not in u.comp.parameters:
                u.comp.parameters[key] = value
                u.comp.parameter_origins[key] = u.comp.commands_origin


def build_plan(system: System, build_root: Path, command_parsers: dict | None = None, kept=None) -> Plan:
    """``kept``: FMUs loaded once and reused by plan after plan (orchestrator/sweep.py's KeptFMUs)."""
    unzip_dirs: list[str] = []
    try:
        return _build_plan(system, build_root, command_parsers, unzip_dirs, kept)
    except BaseException:
        remove_dirs(unzip_dirs)
        raise


def remove_dirs(dirs: list[str]) -> None:
    import shutil

    for d in dirs:
        shutil.rmtree(d, ignore_errors=True)


def _build_plan(system: System, build_root: Path, command_parsers, unzip_dirs: list[str], kept=None) -> Plan:
    units = _load_units(system, build_root, unzip_dirs, kept)
    _apply_commands(units, command_parsers or {})
    by_name = {u.name: u for u in units}
    # rates
    for u in units:
        h = u.comp.step or system.step
        ratio = h / system.step
        if not math.isfinite(ratio) or ratio > 1e9 or abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ConfigError(u.comp.origin, f"component '{u.name}': step {h} s is not an integer multiple of the "
                                             f"macro step {system.step} s")
        u.rate = int(round(ratio))
    # outputs first in V
    offset = 0
    signals: list[PortRef] = []
    slot_kinds: list[Kind] = []
    for u in units:
        u.out_offset = offset
        u.n_out = sum(p.size for p in u.out_ports)
        fast = [p for p in u.out_ports if p.kind.code == 0]
        u.n_out_f64 = sum(p.size for p in fast)
        u.out_vrs = np.array([vr for p in fast for vr in p.vrs], dtype=np.uint32)
        offset += u.n_out
        signals += [ref for p in u.out_ports for ref in element_refs(u.name, p)]
        slot_kinds += [p.kind for p in u.out_ports for _ in range(p.size)]
    # connected (or pluggable) input ports
    all_conns = list(system.connections) + [c for e in system.events for c in (*e.plug, *e.unplug)]
    checked = [check_connection(by_name, c) for c in all_conns]
    for su, sp, si, du, dp, di in checked:
        if all(p is not dp for p in du.in_ports):
            du.in_ports.append(dp)
    const_offset: dict[tuple[int, int], int] = {}
    index = {id(u): i for i, u in enumerate(units)}
    for i, u in enumerate(units):
        u.in_ports = by_kind(u.in_ports)
        for p in u.in_ports:
            u.in_offset[p.name] = u.n_in
            u.n_in += p.size
        fast = [p for p in u.in_ports if p.kind.code == 0]
        u.n_in_f64 = sum(p.size for p in fast)
        u.in_vrs = np.array([vr for p in fast for vr in p.vrs], dtype=np.uint32)
        u.ubuf = np.zeros(u.n_in)
        u.gather = np.zeros(u.n_in, dtype=np.intp)
        for p in u.in_ports:
            for k in range(p.size):
                pos = u.in_offset[p.name] + k
                const_offset[(i, pos)] = offset
                u.gather[pos] = offset
                offset += 1
                slot_kinds.append(p.kind)
        u.channels = _channels(u)
    # initially plugged connections; one driver per input element
    links = []
    driven: dict[tuple[int, int], Connection] = {}
    plugged = {id(c) for c in system.connections}
    for conn, (su, sp, si, du, dp, di) in zip(all_conns, checked):
        if id(conn) not in plugged:
            continue
        link = resolve_link(conn, su, sp, index[id(su)], du, dp, index[id(du)])
        for pos in link.dst_pos:
            key = (link.dst_unit, int(pos))
            if key in driven:
                raise ConfigError(conn.origin, f"'{conn.target}' is already fed by '{driven[key]}' "
                                               f"({driven[key].origin}); an input has one source")
            driven[key] = conn
        links.append(link)
        du.gather[link.dst_pos] = link.src
    _check_unplugs(system)
    _resolve_parameters(units)
    _check_step_multiples(units, system.step)
    _check_inputs_fed(units, driven, index)
    plan = Plan(system, units, links, offset, const_offset, [str(r) for r in signals], signals, unzip_dirs,
                slot_kinds)
    check_patterns(plan)
    return plan


def _channels(u: Unit) -> list[Channel]:
    """One channel per kind other than Float64 among the unit's connected inputs, then among its outputs."""
    out = []
    for output, ports, first in ((False, u.in_ports, 0), (True, u.out_ports, u.out_offset)):
        offset = first
        groups: dict[str, list[Port]] = {}
        for p in ports:
            if p.kind.code != 0:
                groups.setdefault(p.kind.name, []).append(p)
        offset = first + sum(p.size for p in ports if p.kind.code == 0)
        for name, group in groups.items():  # in by_kind order: contiguous in the buffer and in V
            kind = KINDS[name]
            code = u.slave.channel_code(kind)
            n = sum(p.size for p in group)
            set_fn, get_fn = u.slave.typed(kind)
            out.append(Channel(kind, code, output, np.array([vr for p in group for vr in p.vrs], dtype=np.uint32),
                               n, offset, np.zeros(n, dtype=CHANNEL_DTYPES[code]), get_fn if output else set_fn))
            offset += n
    return out


def _check_unplugs(system: System) -> None:
    """An event unplugs only a connection that can be plugged: in [[connections]] or by an event's plug."""
    pluggable = {str(c) for c in system.connections} | {str(c) for e in system.events for c in e.plug}
    for e in system.events:
        for c in e.unplug:
            if str(c) not in pluggable:
                raise ConfigError(c.origin, f"unplug '{c}': this connection is never plugged (neither in "
                                            f"[[connections]] nor by an event's plug){_suggest(str(c), pluggable)}")


def check_patterns(plan: Plan) -> None:
    """Every [record] pattern matches at least one recorded signal ("*" excepted: a system may have none)."""
    names = plan.signal_names
    bases = sorted({f"{r.component}.{r.port}" for r in plan.signals})
    for pattern in plan.system.record.signals:
        if pattern == "*":
            continue
        if not any(fnmatch.fnmatchcase(b, pattern) for b in bases) and \
                not any(fnmatch.fnmatchcase(n, pattern) for n in names):  # the ports first: far fewer
            origin = plan.system.record.signals_origin or plan.system.settings_origin or Origin(str(plan.system.source))
            raise ConfigError(origin, f"the signal pattern '{pattern}' matches no output{_suggest(pattern, bases)}")


def _check_inputs_fed(units: list[Unit], driven: dict, index: dict) -> None:
    """Every input is fed by a connection or has a start value (its own or from the graph file)."""
    for u in units:
        given = {s.port.name for s in u.settings}
        for p in u.ports.values():
            if p.causality != "input" or p.name in given:
                continue
            for k, start in enumerate(p.start):
                pos = u.in_offset.get(p.name)
                fed = pos is not None and (index[id(u)], pos + k) in driven
                if start is None and not fed:
                    raise ConfigError(u.comp.origin, f"input '{u.name}.{element_names(p)[k]}' is neither connected "
                                                     "nor has a start value; connect it or give it a value in "
                                                     "the component's parameters")


def _resolve_parameters(units: list[Unit]) -> None:
    """Each unit's ``comp.parameters``, parsed and checked once, into ``unit.settings``."""
    for u in units:
        for text, value in u.comp.parameters.items():
            origin = u.comp.parameter_origins.get(text, u.comp.origin)
            key = ParamKey.parse(text)
            port = u.ports.get(key.name)
            if port is None or port.causality not in ("parameter", "input"):
                settable = [p.name for p in u.ports.values() if p.causality in ("parameter", "input")]
                raise ConfigError(origin, f"component '{u.name}' has no parameter or input '{text}'"
                                          f"{_suggest(key.name, settable)}")
            u.settings.append(make_setting(port, key, value, origin, f"{u.name}.{text}"))


def make_setting(port: Port, key: ParamKey, value, origin: Origin, label: str) -> Setting:
    """``value`` for ``key`` of ``port`` as a Setting; ``label`` names the key in errors ("comp.key"). Values of
    the port's type (values.py's coerce: a number for a Float, an integer in range for an Int8..UInt64 or an
    Integer, true or false for a Boolean, an item's name or value for an Enumeration, a string, a hex string
    for a Binary), within the variable's min and max."""
    if key.element is not None and not 1 <= key.element <= port.size:
        raise ConfigError(origin, f"'{label}' is out of range: '{port.name}' has {port.size} elements")
    elements = list(range(port.size)) if key.element is None else [key.element - 1]
    values = parameter_values(port, key, value, origin, label)
    for k, v in zip(elements, values):
        if port.kind.family not in ("float", "int"):
            continue
        lo = port.lo[k] if k < len(port.lo) else None
        hi = port.hi[k] if k < len(port.hi) else None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            name = port.name if port.size == 1 else f"{port.name}[{k + 1}]"
            show = (lambda x: f"{x:g}") if port.kind.family == "float" else str
            raise ConfigError(origin, f"'{label}': {show(v)} is out of the range of '{name}' "
                                      f"[{'-inf' if lo is None else show(lo)}, {'inf' if hi is None else show(hi)}]")
    return Setting(key, port, elements, values, origin)


def parameter_values(port: Port, key: ParamKey | str, value, origin: Origin, label: str | None = None) -> list:
    """Values for a whole port (a list of its size, or one value broadcast) or for key 'name[i]', each of the
    port's type."""
    if isinstance(key, str):
        key = ParamKey.parse(key)
    label = label or str(key)
    if key.element is not None:
        if isinstance(value, list):
            raise ConfigError(origin, f"'{key}' names one element; give one value")
        return [coerce(port, value, label, origin)]
    if isinstance(value, list):
        if len(value) != port.size:
            raise ConfigError(origin, f"'{port.name}' has {port.size} elements, {len(value)} values given")
        return [coerce(port, v, label, origin) for v in value]
    return [coerce(port, value, label, origin)] * port.size


def signal_metadata(plan: Plan) -> list[dict[str, str]]:
    """Per signal of V's output part (as ``plan.signal_names``): its unit and description, from the FMU's model
    description (an FMI 2.0 scalar's own; a joint vector names each joint)."""
    out = []
    for u in plan.units:
        for p in u.out_ports:
            typed = {} if p.kind.code == 0 else {"type": f"Enumeration {p.declared}".strip() if p.items is not None
                                                 else p.type}  # a column not of Float64 says its FMI type
            if p.items:
                typed["items"] = ", ".join(f"{name}={value}" for name, value in p.items.items())
            for k in range(p.size):
                unit = p.element_units[k] if k < len(p.element_units) else p.unit
                text = p.element_descriptions[k] if k < len(p.element_descriptions) else p.description
                out.append({"unit": unit or "", "description": text or "", **typed})
    return out


def recorded(plan: Plan) -> np.ndarray:
    """Indices into V of the recorded signals (the output part), by the [record] patterns: a signal whose name
    or whose port ("comp.port") matches one (fnmatchcase's rule; a port is matched once for all its elements)."""
    import re

    patterns = [re.compile(fnmatch.translate(p)).match for p in plan.system.record.signals]
    ports: dict[str, bool] = {}
    keep = []
    for i, (name, ref) in enumerate(zip(plan.signal_names, plan.signals)):
        base = f"{ref.component}.{ref.port}"
        port = ports.get(base)
        if port is None:
            port = ports[base] = any(m(base) for m in patterns)
        if port or any(m(name) for m in patterns):
            keep.append(i)
    return np.array(keep, dtype=np.intp)
