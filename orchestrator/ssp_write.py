"""Write a :class:`System` as an SSP 1.0 package that cosot, FMPy's SSP runner and libcosim run.

The package holds SystemStructure.ssd, each component's FMU under
resources/ and resources/parameters.ssv. What goes where, and who reads it:

* connections: one ssd:Connection per scalar, start = the output, end = the
  input (libcosim takes start as the source), between connectors named like
  the FMI 2.0 variables (``u[2]``); an FMI 3.0 array's elements are named the
  same way (``q[3]``, 1-based), which only cosot reads (no other runner here
  loads FMI 3.0). Every recorded output ([record] signals) has an output
  connector too, so that FMPy, which returns the connectors' values, returns
  them. Unconnected inputs and parameters get no connector: FMPy sets every
  input connector before every step (0.0 when nothing drives it), which would
  override their bound values, and every runner binds values by FMI variable name.
* units: each connector's ``ssc:Real unit`` from the FMU (a wrench's N, then
  N.m; FMI 3.0 through TypeDefinitions/declaredType or the element list cosot
  writes in the description), defined once in the SSD's top-level ssd:Units
  with the SI exponents of the FMUs' UnitDefinitions;
* parameters and the start values of inputs (a parsecmd turned into values by
  the caller's command parsers first): inline ParameterBindings per component
  (cosot, libcosim and OMSimulator apply them) and the same values in
  resources/parameters.ssv named ``component.variable``, the set FMPy's
  ``simulate_ssp(parameter_set=...)`` applies (it ignores the bindings);
* the macro step: OMSimulator's FixedStepMaster, libcosim's
  ``com.opensimulationplatform`` FixedStepAlgorithm in the DefaultExperiment
  (its ``osp`` prefix declared on the root element: libcosim reads the SSD as
  a boost property tree, to which an ``xmlns:osp`` on osp:Algorithm is a
  child named ``<xmlattr>`` that it refuses as "Unknown algorithm"), and a
  component's own step as libcosim's osp:StepSizeHint; FMPy reads none (its
  caller passes ``step_size``);
* cosot's own settings (master, per-component steps, order, recording) and
  its events (plug/unplug/set at a condition) in ``org.cosot`` annotations,
  which only cosot reads: other tools run the system without the events.

The bytes depend only on the system and its FMUs (fixed zip times, one order).
"""

from __future__ import annotations

import math
import os
import re
import zipfile
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path

from fmpy import read_model_description
from lxml import etree

from .fmu import REAL_TYPES, Port, read_ports
from .plan import make_setting, resolve_fmu
from .ssp_xml import COSOT, NSMAP, OMS, OSP, SSC, SSD, SSV, DEFAULT_SSD, tag
from .system import Component, ConfigError, Connection, Event, Origin, ParamKey, PortRef, System

_ELEMENT = re.compile(r"^(.*)\[(\d+(?:,\d+)*)\]$")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed, so that the same system gives the same bytes
PARAMETERS_SSV = "resources/parameters.ssv"
WRITE_NSMAP = {**NSMAP, "osp": OSP, "oms": OMS, "cosot": COSOT}  # every prefix on the root (see above)
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _num(x: float) -> str:
    """The shortest text that reads back as the same double."""
    return repr(float(x))


@dataclass
class _Model:
    """What the SSD needs of one component's FMU: its ports and the connector name of each element."""

    comp: Component
    path: Path
    version: int  # 2 or 3
    model_name: str
    ports: dict[str, Port]
    names: dict[str, list[str]]  # port -> connector (variable) name per element, in value-reference order
    units: dict[str, tuple]  # unit name -> (exponents..., factor, offset) from the FMU's UnitDefinitions
    connectors: dict[str, tuple[str, str]] = field(default_factory=dict)  # name -> (kind, unit), first-use order
    parameters: dict[str, float] = field(default_factory=dict)  # connector-style name -> value


def write_ssp(system: System, out: str | Path, *, fmi: int | None = None,
              command_parsers: dict | None = None) -> Path:
    """Export ``system`` to the .ssp ``out`` (written whole or not at all); returns its path.

    ``fmi``: 2 or 3 writes that build of every cosot entity (a component named by entity, not by path),
    whatever the graph file chose; ``command_parsers`` (model name -> parser) turn each component's
    ``parsecmd`` into parameter values, as a run does."""
    out = Path(out)
    if fmi not in (None, 2, 3):
        raise ConfigError(Origin(str(out)), f"fmi must be 2 or 3, got {fmi!r}")
    models = {c.name: _model(c, system, fmi) for c in system.components}
    for m in models.values():
        m.parameters = _scalar_parameters(m, command_parsers or {})
    pairs = [pair for conn in system.connections for pair in _scalar_pairs(conn, models)]
    events = [_event(e, models) for e in system.events]
    _recorded_connectors(system, models)
    units = _units(models)

    root = etree.Element(tag(SSD, "SystemStructureDescription"), nsmap=WRITE_NSMAP, version="1.0",
                         name=system.name, generationTool="cosot")
    top = etree.SubElement(root, tag(SSD, "System"), name=system.name)
    elements = etree.SubElement(top, tag(SSD, "Elements"))
    sources = _resource_names(models)
    for name, m in models.items():
        _component(elements, m, sources[name], units)
    if pairs:
        connections = etree.SubElement(top, tag(SSD, "Connections"))
        for (a, va), (b, vb) in pairs:
            etree.SubElement(connections, tag(SSD, "Connection"), startElement=a, startConnector=va, endElement=b,
                             endConnector=vb)
    _annotations(top, system, events)
    if units:
        holder = etree.SubElement(root, tag(SSD, "Units"))
        for name, definition in sorted(units.items()):
            u = etree.SubElement(holder, tag(SSC, "Unit"), name=name)
            exponents, (factor, offset) = definition[:-2], definition[-2:]
            attributes = {b: str(e) for b, e in zip(_BASE_UNITS, exponents) if e}
            if factor != 1.0:
                attributes["factor"] = _num(factor)
            if offset != 0.0:
                attributes["offset"] = _num(offset)
            etree.SubElement(u, tag(SSC, "BaseUnit"), attributes)
    experiment = etree.SubElement(root, tag(SSD, "DefaultExperiment"), startTime=_num(system.start_time),
                                  stopTime=_num(system.stop_time))
    osp = etree.SubElement(etree.SubElement(experiment, tag(SSD, "Annotations")), tag(SSC, "Annotation"),
                           type="com.opensimulationplatform")
    etree.SubElement(etree.SubElement(osp, tag(OSP, "Algorithm")), tag(OSP, "FixedStepAlgorithm"),
                     baseStepSize=_num(system.step))
    xml = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    ssv = _parameter_file(system, models)
    partial = out.with_name(f".{out.name}.partial")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(zipfile.ZipInfo(DEFAULT_SSD, _ZIP_TIME), xml, zipfile.ZIP_DEFLATED)
            z.writestr(zipfile.ZipInfo(PARAMETERS_SSV, _ZIP_TIME), ssv, zipfile.ZIP_DEFLATED)
            for resource in sorted(set(sources.values())):
                path = next(models[c].path for c, r in sources.items() if r == resource)
                z.writestr(zipfile.ZipInfo(resource, _ZIP_TIME), path.read_bytes(), zipfile.ZIP_STORED)
        os.replace(partial, out)
    except OSError as exc:
        raise ConfigError(Origin(str(out)), f"cannot write the package: {exc.strerror}") from None
    finally:
        partial.unlink(missing_ok=True)
    return out


def _is_entity(comp: Component) -> bool:
    return not (comp.fmu.endswith(".fmu") or "/" in comp.fmu)


def _model(comp: Component, system: System, fmi: int | None) -> _Model:
    from .api import build_root  # the lookup of FMUs by entity name lives with the API

    if fmi is not None and _is_entity(comp):
        path = build_root() / f"fmi{fmi}" / f"{comp.fmu}.fmu"
    else:
        path = comp.path or resolve_fmu(comp, build_root(), system.source.parent)
    if not path.is_file():
        raise ConfigError(comp.origin, f"component '{comp.name}': FMU not found: {path}")
    try:
        with zipfile.ZipFile(path) as z:
            head = z.read("modelDescription.xml")
    except (OSError, KeyError, zipfile.BadZipFile):
        raise ConfigError(comp.origin, f"component '{comp.name}': {path} is not an FMU with a "
                                       "modelDescription.xml") from None
    if b"<!DOCTYPE" in head or b"<!ENTITY" in head:
        raise ConfigError(comp.origin, f"component '{comp.name}': {path.name}'s modelDescription.xml declares a "
                                       "DOCTYPE or entities; refusing to read it")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # FMPy raises plain exceptions for broken model descriptions
        raise ConfigError(comp.origin, f"component '{comp.name}': cannot read {path.name}'s modelDescription.xml: "
                                       f"{exc}") from None
    version = int(md.fmiVersion[0])
    if version not in (2, 3):
        raise ConfigError(comp.origin, f"component '{comp.name}': {path.name} is an FMI {md.fmiVersion} FMU; SSP "
                                       "export writes FMI 2.0 and 3.0 components")
    if fmi is not None and version != fmi:
        raise ConfigError(comp.origin, f"component '{comp.name}': FMI {fmi}.0 was asked for, but its FMU "
                                       f"{path} (a path, not a cosot entity) is FMI {md.fmiVersion}")
    if md.coSimulation is None:
        raise ConfigError(comp.origin, f"component '{comp.name}': {path.name} is not a co-simulation FMU")
    names: dict[str, list[str]] = {}
    for v in md.modelVariables:
        if version == 2:
            m = _ELEMENT.match(v.name)
            names.setdefault(m.group(1) if m else v.name, []).append(v.name)
        elif v.dimensions:
            size = math.prod(int(d.start) if d.start is not None else 1 for d in v.dimensions)
            names[v.name] = [f"{v.name}[{k}]" for k in range(1, size + 1)]
        else:
            names[v.name] = [v.name]
    units = {}
    for u in md.unitDefinitions or ():
        b = u.baseUnit
        if b is not None:
            units[u.name] = (*(int(getattr(b, a) or 0) for a in _BASE_UNITS), float(b.factor), float(b.offset))
    return _Model(comp, path, version, md.modelName, read_ports(md), names, units)


def _port(m: _Model, ref: PortRef, causality: str, origin: Origin) -> tuple[Port, range]:
    port = m.ports.get(ref.port)
    if port is None or port.causality != causality:
        raise ConfigError(origin, f"'{ref.component}' has no {causality} '{ref.port}'")
    if port.type not in REAL_TYPES:
        raise ConfigError(origin, f"'{ref}' is of type {port.type}; only Real ports are connected")
    if ref.first is None:
        return port, range(port.size)
    if ref.last > port.size:
        raise ConfigError(origin, f"'{ref}' is out of range: '{ref.component}.{ref.port}' has {port.size} elements")
    return port, range(ref.first - 1, ref.last)


def _element_unit(port: Port, k: int) -> str:
    return (port.element_units[k] if k < len(port.element_units) else port.unit) or ""


def _connector(m: _Model, port: Port, k: int, kind: str) -> str:
    name = m.names[port.name][k]
    m.connectors.setdefault(name, (kind, _element_unit(port, k)))
    return name


def _pairs(conn: Connection, models: dict[str, _Model], register: bool):
    """((component, connector), (component, connector)) per scalar the connection moves."""
    ends = []
    for ref, causality in ((conn.source, "output"), (conn.target, "input")):
        m = models.get(ref.component)
        if m is None:
            raise ConfigError(conn.origin, f"unknown component '{ref.component}' in '{conn}'")
        port, elements = _port(m, ref, causality, conn.origin)
        ends.append((m, port, elements))
    (sm, sp, si), (dm, dp, di) = ends
    if len(si) != len(di):
        raise ConfigError(conn.origin, f"size mismatch in '{conn}': {len(si)} values feed {len(di)}")
    for i, j in zip(si, di):
        if register:
            a, b = _connector(sm, sp, i, "output"), _connector(dm, dp, j, "input")
        else:
            a, b = sm.names[sp.name][i], dm.names[dp.name][j]
        yield (sm.comp.name, a), (dm.comp.name, b)


def _scalar_pairs(conn: Connection, models: dict[str, _Model]):
    """One (component, connector) pair per scalar the connection moves; registers the connectors."""
    yield from _pairs(conn, models, register=True)


def _recorded_connectors(system: System, models: dict[str, _Model]) -> None:
    """An output connector for every recorded output element (FMPy returns the connectors' values only)."""
    patterns = system.record.signals
    for m in models.values():
        for port in m.ports.values():
            if port.causality != "output" or port.type not in REAL_TYPES:
                continue
            base = f"{m.comp.name}.{port.name}"
            for k in range(port.size):
                name = base if port.size == 1 else f"{base}[{k + 1}]"
                if any(fnmatchcase(name, p) or fnmatchcase(base, p) for p in patterns):
                    _connector(m, port, k, "output")


def _units(models: dict[str, _Model]) -> dict[str, tuple]:
    """The units the connectors name, each defined as the FMUs define it; a unit no FMU defines is left off
    its connectors (SSP names only units the SSD defines)."""
    used: dict[str, tuple] = {}
    where: dict[str, str] = {}
    for m in models.values():
        for name, (kind, unit) in m.connectors.items():
            if not unit:
                continue
            definition = m.units.get(unit)
            if definition is None:
                m.connectors[name] = (kind, "")
                continue
            if unit in used and used[unit] != definition:
                raise ConfigError(m.comp.origin, f"unit '{unit}': {m.path.name} (component '{m.comp.name}') defines "
                                                 f"it otherwise than {where[unit]}; SSP gives a unit one definition")
            used[unit] = definition
            where.setdefault(unit, f"{m.path.name} (component '{m.comp.name}')")
    return used


def _resource_names(models: dict[str, _Model]) -> dict[str, str]:
    """resources/<file>.fmu per component; one copy per FMU file, distinct names for distinct files."""
    by_path: dict[Path, str] = {}
    taken: set[str] = {PARAMETERS_SSV}
    out = {}
    for name, m in models.items():
        key = m.path.resolve()
        if key not in by_path:
            stem, candidate, n = m.path.stem, f"resources/{m.path.name}", 1
            while candidate in taken:
                n += 1
                candidate = f"resources/{stem}_{n}.fmu"
            taken.add(candidate)
            by_path[key] = candidate
        out[name] = by_path[key]
    return out


def _component(elements, m: _Model, source: str, units: dict) -> None:
    comp = m.comp
    el = etree.SubElement(elements, tag(SSD, "Component"), name=comp.name, type="application/x-fmu-sharedlibrary",
                          source=source)
    if m.connectors:
        connectors = etree.SubElement(el, tag(SSD, "Connectors"))
        for variable, (kind, unit) in m.connectors.items():
            c = etree.SubElement(connectors, tag(SSD, "Connector"), name=variable, kind=kind)
            etree.SubElement(c, tag(SSC, "Real"), {"unit": unit} if unit in units else {})
    if m.parameters:
        binding = etree.SubElement(etree.SubElement(el, tag(SSD, "ParameterBindings")), tag(SSD, "ParameterBinding"))
        pset = etree.SubElement(etree.SubElement(binding, tag(SSD, "ParameterValues")), tag(SSV, "ParameterSet"),
                                version="1.0", name=comp.name)
        _parameters(pset, m.parameters.items())
    if comp.step is not None:
        holder = etree.SubElement(el, tag(SSD, "Annotations"))
        osp = etree.SubElement(holder, tag(SSC, "Annotation"), type="com.opensimulationplatform")
        etree.SubElement(osp, tag(OSP, "StepSizeHint"), value=_num(comp.step))
        own = etree.SubElement(holder, tag(SSC, "Annotation"), type="org.cosot")
        etree.SubElement(own, tag(COSOT, "Component"), step=_num(comp.step))


def _parameters(pset, items) -> None:
    parameters = etree.SubElement(pset, tag(SSV, "Parameters"))
    for variable, value in items:
        p = etree.SubElement(parameters, tag(SSV, "Parameter"), name=variable)
        etree.SubElement(p, tag(SSV, "Real"), value=_num(value))


def _parameter_file(system: System, models: dict[str, _Model]) -> bytes:
    """resources/parameters.ssv: every bound value named component.variable (FMPy's parameter_set)."""
    root = etree.Element(tag(SSV, "ParameterSet"), nsmap={"ssv": SSV}, version="1.0", name=system.name)
    _parameters(root, ((f"{name}.{variable}", value) for name, m in models.items()
                       for variable, value in m.parameters.items()))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _merged_parameters(m: _Model, parsers: dict) -> dict[str, object]:
    """The component's parameters as a run applies them: its own, then its parsecmd's values for keys it does
    not give (plan._apply_commands)."""
    comp = m.comp
    values = dict(comp.parameters)
    if comp.commands is not None:
        parser = parsers.get(m.model_name)
        where = comp.commands_origin or comp.origin
        if parser is None:
            known = ", ".join(sorted(parsers)) or "none"
            raise ConfigError(where, f"component '{comp.name}': no command parser for model '{m.model_name}' "
                                     f"(parsecmd is known for: {known}); the export writes its values as parameters")
        try:
            parsed = parser(comp.commands)
        except ValueError as exc:
            raise ConfigError(where, f"component '{comp.name}': parsecmd: {exc}") from None
        for key, value in parsed.items():
            if key not in values:
                values[key] = value
    return values


def _scalar_parameters(m: _Model, parsers: dict) -> dict[str, float]:
    """Connector-style name -> value per scalar, in the order the master applies them (later wins)."""
    values: dict[str, float] = {}
    for text, value in _merged_parameters(m, parsers).items():
        key = ParamKey.parse(text)
        port = m.ports.get(key.name)
        origin = m.comp.parameter_origins.get(text, m.comp.origin)
        if port is None or port.causality not in ("parameter", "input"):
            raise ConfigError(origin, f"component '{m.comp.name}' has no parameter or input '{text}'")
        if port.type not in REAL_TYPES:
            raise ConfigError(origin, f"'{m.comp.name}.{text}' is of type {port.type}; SSP export writes Real values")
        setting = make_setting(port, key, value, origin, f"{m.comp.name}.{text}")
        for k, v in zip(setting.elements, setting.values):
            name = m.names[key.name][k]
            values.pop(name, None)
            values[name] = v
    return values


@dataclass
class _Event:
    event: Event
    unplug: list
    plug: list
    set: list[tuple[str, list[float]]]


def _event(e: Event, models: dict[str, _Model]) -> _Event:
    """An event with its connections as the SSD's scalar connections (cosot's reader unplugs them by name)."""
    sets = []
    for key, value in e.set.items():
        comp, _, var = str(key).partition(".")
        m = models.get(comp)
        if m is None or not var:
            raise ConfigError(e.origin, f"set: unknown component in '{key}'; write component.variable")
        k = ParamKey.parse(var)
        port = m.ports.get(k.name)
        if port is None or port.causality not in ("input", "parameter"):
            raise ConfigError(e.origin, f"set: '{comp}' has no input or parameter '{k.name}'")
        values = value if isinstance(value, list) else [value]
        if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                 for v in values):
            raise ConfigError(e.origin, f"set: '{key}' = {value!r}: values must be finite numbers")
        sets.append((str(key), [float(v) for v in values]))
    return _Event(e, [p for c in e.unplug for p in _pairs(c, models, register=False)],
                  [p for c in e.plug for p in _pairs(c, models, register=False)], sets)


def _annotations(top, system: System, events: list[_Event]) -> None:
    holder = etree.SubElement(top, tag(SSD, "Annotations"))
    oms = etree.SubElement(holder, tag(SSC, "Annotation"), type="org.openmodelica")
    info = etree.SubElement(oms, tag(OMS, "SimulationInformation"))
    etree.SubElement(info, tag(OMS, "FixedStepMaster"), description="oms-ma", stepSize=_num(system.step))
    own = etree.SubElement(holder, tag(SSC, "Annotation"), type="org.cosot")
    attributes = {"step": _num(system.step), "master": system.master, "algebraicLoops": system.algebraic_loops,
                  "tolerance": _num(system.tolerance), "maxIterations": str(system.max_iterations)}
    if system.order:
        attributes["order"] = " ".join(system.order)
    settings = etree.SubElement(own, tag(COSOT, "Settings"), attributes)
    r = system.record
    record = {"signals": " ".join(r.signals), "format": r.format, "rerun": "true" if r.rerun else "false"}
    if r.interval is not None:
        record["interval"] = _num(r.interval)
    etree.SubElement(settings, tag(COSOT, "Record"), record)
    for ev in events:  # inside Settings: an ssc:Annotation holds one element
        e = ev.event
        el = etree.SubElement(settings, tag(COSOT, "Event"), name=e.name, when=e.when,
                              once="true" if e.once else "false")
        for local, pairs in (("Unplug", ev.unplug), ("Plug", ev.plug)):
            for (a, va), (b, vb) in pairs:
                etree.SubElement(el, tag(COSOT, local), startElement=a, startConnector=va, endElement=b,
                                 endConnector=vb)
        for key, values in ev.set:
            etree.SubElement(el, tag(COSOT, "Set"), variable=key, value=" ".join(_num(v) for v in values))
