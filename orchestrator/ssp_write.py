"""Write a :class:`System` as an SSP 1.0 package: FMPy's SSP runner runs it (tests/test_ssp.py checks that).

The package holds SystemStructure.ssd and each component's FMU under
resources/. Every connection becomes scalar SSD connections between
connectors named like the FMI 2.0 variables (``u[2]``); parameters become
inline ParameterBindings; the macro step goes into OMSimulator's
FixedStepMaster annotation, and cosot's own settings (master, per-component
steps, recording) into an ``org.cosot`` annotation that cosot reads back.
Events cannot be written (SSP has no run-time rewiring) and FMI 3.0
components are refused: FMPy's SSP runner loads FMI 1.0/2.0 FMUs only.
"""

from __future__ import annotations

import os
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description
from lxml import etree

from .fmu import REAL_TYPES, Port, read_ports
from .plan import make_setting, resolve_fmu
from .ssp_xml import COSOT, NSMAP, OMS, SSC, SSD, SSV, DEFAULT_SSD, tag
from .system import Component, ConfigError, Connection, Origin, ParamKey, PortRef, System

_ELEMENT = re.compile(r"^(.*)\[(\d+(?:,\d+)*)\]$")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed, so that the same system gives the same bytes


def _num(x: float) -> str:
    """The shortest text that reads back as the same double."""
    return repr(float(x))


@dataclass
class _Model:
    """What the SSD needs of one component's FMU: its ports and the FMI variable name of each element."""

    comp: Component
    path: Path
    ports: dict[str, Port]
    names: dict[str, list[str]]  # port -> variable name per element, in value-reference order
    connectors: dict[str, str]  # variable name -> kind, in first-use order


def write_ssp(system: System, out: str | Path) -> Path:
    """Export ``system`` to the .ssp ``out`` (written whole or not at all); returns its path."""
    out = Path(out)
    if system.events:
        raise ConfigError(system.events[0].origin, "events cannot be written to SSP (it has no run-time "
                                                   "rewiring or value setting); remove the [[events]] to export")
    models = {c.name: _model(c, system) for c in system.components}
    pairs = [pair for conn in system.connections for pair in _scalar_pairs(conn, models)]
    root = etree.Element(tag(SSD, "SystemStructureDescription"), nsmap=NSMAP, version="1.0", name=system.name,
                         generationTool="cosot")
    top = etree.SubElement(root, tag(SSD, "System"), name=system.name)
    elements = etree.SubElement(top, tag(SSD, "Elements"))
    sources = _resource_names(models)
    for name, m in models.items():
        _component(elements, m, sources[name])
    connections = etree.SubElement(top, tag(SSD, "Connections"))
    for (a, va), (b, vb) in pairs:
        etree.SubElement(connections, tag(SSD, "Connection"), startElement=a, startConnector=va, endElement=b,
                         endConnector=vb)
    _annotations(top, system)
    etree.SubElement(root, tag(SSD, "DefaultExperiment"), startTime=_num(system.start_time),
                     stopTime=_num(system.stop_time))
    xml = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    partial = out.with_name(f".{out.name}.partial")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(zipfile.ZipInfo(DEFAULT_SSD, _ZIP_TIME), xml, zipfile.ZIP_DEFLATED)
            for resource in sorted(set(sources.values())):
                path = next(models[c].path for c, r in sources.items() if r == resource)
                z.writestr(zipfile.ZipInfo(resource, _ZIP_TIME), path.read_bytes(), zipfile.ZIP_STORED)
        os.replace(partial, out)
    except OSError as exc:
        raise ConfigError(Origin(str(out)), f"cannot write the package: {exc.strerror}") from None
    finally:
        partial.unlink(missing_ok=True)
    return out


def _model(comp: Component, system: System) -> _Model:
    from .api import build_root  # the lookup of FMUs by entity name lives with the API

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
    if not md.fmiVersion.startswith("2."):
        raise ConfigError(comp.origin, f"component '{comp.name}': {path.name} is an FMI {md.fmiVersion} FMU; SSP "
                                       "export writes FMI 2.0 components only (FMPy's SSP runner loads FMI "
                                       "1.0/2.0), so use its FMI 2.0 build (fmi = 2)")
    if md.coSimulation is None:
        raise ConfigError(comp.origin, f"component '{comp.name}': {path.name} is not a co-simulation FMU")
    names: dict[str, list[str]] = {}
    for v in md.modelVariables:
        m = _ELEMENT.match(v.name)
        names.setdefault(m.group(1) if m else v.name, []).append(v.name)
    return _Model(comp, path, read_ports(md), names, {})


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


def _scalar_pairs(conn: Connection, models: dict[str, _Model]):
    """One (component, variable) pair per scalar the connection moves; registers the connectors."""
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
        a, b = sm.names[sp.name][i], dm.names[dp.name][j]
        sm.connectors.setdefault(a, "output")
        dm.connectors.setdefault(b, "input")
        yield (sm.comp.name, a), (dm.comp.name, b)


def _resource_names(models: dict[str, _Model]) -> dict[str, str]:
    """resources/<file>.fmu per component; one copy per FMU file, distinct names for distinct files."""
    by_path: dict[Path, str] = {}
    taken: set[str] = set()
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


def _component(elements, m: _Model, source: str) -> None:
    comp = m.comp
    el = etree.SubElement(elements, tag(SSD, "Component"), name=comp.name, type="application/x-fmu-sharedlibrary",
                          source=source)
    if m.connectors:
        connectors = etree.SubElement(el, tag(SSD, "Connectors"))
        for variable, kind in m.connectors.items():
            c = etree.SubElement(connectors, tag(SSD, "Connector"), name=variable, kind=kind)
            etree.SubElement(c, tag(SSC, "Real"))
    if comp.parameters:
        binding = etree.SubElement(etree.SubElement(el, tag(SSD, "ParameterBindings")), tag(SSD, "ParameterBinding"))
        pset = etree.SubElement(etree.SubElement(binding, tag(SSD, "ParameterValues")), tag(SSV, "ParameterSet"),
                                version="1.0", name=comp.name)
        parameters = etree.SubElement(pset, tag(SSV, "Parameters"))
        for variable, value in _scalar_parameters(m):
            p = etree.SubElement(parameters, tag(SSV, "Parameter"), name=variable)
            etree.SubElement(p, tag(SSV, "Real"), value=_num(value))
    if comp.step is not None:
        a = etree.SubElement(etree.SubElement(el, tag(SSD, "Annotations")), tag(SSC, "Annotation"), type="org.cosot")
        etree.SubElement(a, tag(COSOT, "Component"), nsmap={"cosot": COSOT}, step=_num(comp.step))


def _scalar_parameters(m: _Model):
    """(FMI variable name, value) per scalar, in the order the master applies them (later wins)."""
    values: dict[str, float] = {}
    for text, value in m.comp.parameters.items():
        key = ParamKey.parse(text)
        port = m.ports.get(key.name)
        if port is None or port.causality not in ("parameter", "input"):
            raise ConfigError(m.comp.origin, f"component '{m.comp.name}' has no parameter or input '{text}'")
        setting = make_setting(port, key, value, m.comp.origin, f"{m.comp.name}.{text}")
        for k, v in zip(setting.elements, setting.values):
            name = m.names[key.name][k]
            values.pop(name, None)
            values[name] = v
    return values.items()


def _annotations(top, system: System) -> None:
    holder = etree.SubElement(top, tag(SSD, "Annotations"))
    oms = etree.SubElement(holder, tag(SSC, "Annotation"), type="org.openmodelica")
    info = etree.SubElement(oms, tag(OMS, "SimulationInformation"), nsmap={"oms": OMS})
    etree.SubElement(info, tag(OMS, "FixedStepMaster"), description="oms-ma", stepSize=_num(system.step))
    own = etree.SubElement(holder, tag(SSC, "Annotation"), type="org.cosot")
    attributes = {"step": _num(system.step), "master": system.master, "algebraicLoops": system.algebraic_loops,
                  "tolerance": _num(system.tolerance), "maxIterations": str(system.max_iterations)}
    if system.order:
        attributes["order"] = " ".join(system.order)
    settings = etree.SubElement(own, tag(COSOT, "Settings"), attributes, nsmap={"cosot": COSOT})
    r = system.record
    record = {"signals": " ".join(r.signals), "format": r.format, "rerun": "true" if r.rerun else "false"}
    if r.interval is not None:
        record["interval"] = _num(r.interval)
    etree.SubElement(settings, tag(COSOT, "Record"), record)
