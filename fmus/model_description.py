"""modelDescription.xml for FMI 2.0 and FMI 3.0, generated from one entity spec.

Value references are laid out once (:func:`layout`) and shared with the
generated C: a port of size n takes the references vr .. vr+n-1; FMI 3.0 names
the array by vr, FMI 2.0 names element i by vr+i-1. Reference 0 is FMI 3.0's
independent variable ``time``.
"""

from __future__ import annotations

import hashlib
import math
import uuid
from dataclasses import dataclass
from xml.etree import ElementTree as ET

from . import units
from ..models.entity import Entity, Parameter, Port, output_dependencies

GENERATOR = "cosot"
AUTHOR = "the cosot developers"
LICENSE = "BSD-3-Clause"
LOG_CATEGORIES = (
    ("logStatusError", "errors: illegal calls, rejected values, kernel failures"),
    ("logStatusWarning", "warnings"),
    ("logAll", "everything, when debug logging is on"),
)


@dataclass(frozen=True)
class Variable:
    item: Port | Parameter
    kind: str  # "input" | "output" | "parameter"
    vr: int
    offset: int  # into the kind's array

    @property
    def name(self) -> str:
        return self.item.name

    @property
    def size(self) -> int:
        return self.item.size


def layout(spec: Entity) -> list[Variable]:
    out: list[Variable] = []
    vr = 1
    for kind, group in (("input", spec.inputs), ("output", spec.outputs), ("parameter", spec.parameters)):
        offset = 0
        for item in group:
            out.append(Variable(item, kind, vr, offset))
            vr += item.size
            offset += item.size
    return out


def token(spec: Entity, fingerprint: str) -> str:
    """A deterministic GUID / instantiation token: the same spec and sources give the same token."""
    digest = hashlib.sha256(f"{spec.name}:{fingerprint}".encode()).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"


def _fmt(value: float) -> str:
    return repr(float(value))


def _items(spec: Entity):
    return (*spec.inputs, *spec.outputs, *spec.parameters)


def _units_used(spec: Entity) -> list[str]:
    used = {item.unit for item in _items(spec) if item.unit}
    used |= {u for item in _items(spec) if item.elements for u in item.elements.units if u}
    return sorted(used)


def _tool() -> str:
    from .. import __version__

    return f"{GENERATOR} {__version__}"


def identity(spec: Entity) -> dict[str, str]:
    """The model's metadata: who made it, its version, its license and the tool (FMI 2.0 and 3.0 alike)."""
    from .. import __version__

    return {"author": AUTHOR, "version": __version__, "license": LICENSE, "generationTool": _tool()}


def type_name(unit: str) -> str:
    """The FMI 3.0 Float64Type that carries ``unit`` (variables name it with declaredType)."""
    return f"Float64[{unit}]"


def _unit_definitions(root: ET.Element, spec: Entity) -> None:
    used = _units_used(spec)
    if not used:
        return
    defs = ET.SubElement(root, "UnitDefinitions")
    for name in used:
        unit = ET.SubElement(defs, "Unit", name=name)
        exps = units.base_exponents(name)
        ET.SubElement(unit, "BaseUnit", {b: str(e) for b, e in exps.items()})


def _header(root: ET.Element, spec: Entity, types: bool = False) -> None:
    _unit_definitions(root, spec)
    if types:  # FMI 3.0: one Float64Type per unit that a whole variable has
        used = sorted({item.unit for item in _items(spec) if item.unit})
        if used:
            defs = ET.SubElement(root, "TypeDefinitions")
            for unit in used:
                ET.SubElement(defs, "Float64Type", name=type_name(unit), unit=unit)
    cats = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=description)
    ET.SubElement(
        root,
        "DefaultExperiment",
        startTime="0.0",
        stopTime=_fmt(spec.default_stop),
        stepSize=_fmt(spec.default_step),
    )


def _attrs(var: Variable) -> dict[str, str]:
    """Causality, variability and initial of a variable (FMI 2.0 and 3.0 agree)."""
    if var.kind == "input":
        return {"causality": "input", "variability": "continuous"}
    if var.kind == "output":
        return {"causality": "output", "variability": "continuous", "initial": "calculated"}
    tunable = var.item.tunable
    return {"causality": "parameter", "variability": "tunable" if tunable else "fixed", "initial": "exact"}


def _range(p: Parameter) -> dict[str, str]:
    out = {}
    if math.isfinite(p.min):
        out["min"] = _fmt(p.min)
    if math.isfinite(p.max):
        out["max"] = _fmt(p.max)
    return out


def fmi2(spec: Entity, guid: str, sources: list[str]) -> bytes:
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="2.0",
        modelName=spec.name,
        guid=guid,
        description=spec.description,
        **identity(spec),
        variableNamingConvention="structured",
        numberOfEventIndicators="0",
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=spec.name,
        canHandleVariableCommunicationStepSize="true",
        canGetAndSetFMUstate="true",
        canSerializeFMUstate="true",
        canNotUseMemoryManagementFunctions="true",
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in sources:
        if name.endswith(".c"):
            ET.SubElement(files, "File", name=name)
    _header(root, spec)
    if spec.step_multiple_of or spec.fall_indicator:  # cosot's annotations (README, "Entities ...")
        tool = ET.SubElement(ET.SubElement(root, "VendorAnnotations"), "Tool", name="cosot")
        _cosot_annotations(ET.SubElement(tool, "Annotations"), spec)  # FMI 2.0's Tool holds one element
    mv = ET.SubElement(root, "ModelVariables")
    index: dict[tuple[str, int], int] = {}  # (name, element) -> 1-based index in ModelVariables
    n = 0
    for var in layout(spec):
        starts = var.item.start_values
        for i in range(var.size):
            n += 1
            index[(var.name, i)] = n
            name = var.name if var.size == 1 else f"{var.name}[{i + 1}]"
            sv = ET.SubElement(mv, "ScalarVariable", name=name, valueReference=str(var.vr + i))
            if var.item.element_description(i):
                sv.set("description", var.item.element_description(i))
            for key, value in _attrs(var).items():
                sv.set(key, value)
            real = ET.SubElement(sv, "Real")
            if var.kind != "output":
                real.set("start", _fmt(starts[i]))
            if var.item.element_unit(i):  # each scalar its own unit: a wrench is N then N.m
                real.set("unit", var.item.element_unit(i))
            if var.kind == "parameter":
                for key, value in _range(var.item).items():
                    real.set(key, value)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(ms, "Outputs")
    initial = ET.SubElement(ms, "InitialUnknowns")
    deps = output_dependencies(spec)
    sizes = {p.name: p.size for p in spec.inputs}
    for port in spec.outputs:
        dep = [index[(name, i)] for name in deps[port.name] for i in range(sizes[name])]
        for i in range(port.size):
            attrs = {"index": str(index[(port.name, i)]), "dependencies": " ".join(map(str, dep))}
            if dep:
                attrs["dependenciesKind"] = " ".join(["dependent"] * len(dep))
            ET.SubElement(outputs, "Unknown", attrs)
            ET.SubElement(initial, "Unknown", index=str(index[(port.name, i)]))
    return _serialize(root)


def fmi3(spec: Entity, token_: str) -> bytes:
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="3.0",
        modelName=spec.name,
        instantiationToken=token_,
        description=spec.description,
        **identity(spec),
        variableNamingConvention="structured",
    )
    ET.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=spec.name,
        canHandleVariableCommunicationStepSize="true",
        canGetAndSetFMUState="true",
        canSerializeFMUState="true",
        hasEventMode="true",
    )
    _header(root, spec, types=True)
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(
        mv,
        "Float64",
        name="time",
        valueReference="0",
        causality="independent",
        variability="continuous",
        description="simulation time [s]",
    )
    vrs: dict[str, int] = {}
    for var in layout(spec):
        vrs[var.name] = var.vr
        attrs = {"name": var.name, "valueReference": str(var.vr)}
        description = var.item.description
        if var.item.elements:  # an array has one description: it lists its elements (and their units)
            listed = ", ".join(f"{n} [{u}]" if u and not var.item.unit else n
                               for n, u in zip(var.item.elements.names, var.item.elements.units))
            description = f"{description}; elements: {listed}" if description else f"elements: {listed}"
        if description:
            attrs["description"] = description
        attrs.update(_attrs(var))
        if var.kind != "output":
            attrs["start"] = " ".join(_fmt(v) for v in var.item.start_values)
        if var.item.unit:  # through a type definition, which every FMI 3.0 importer reads
            attrs["declaredType"] = type_name(var.item.unit)
        if var.kind == "parameter":
            attrs.update(_range(var.item))
        el = ET.SubElement(mv, "Float64", attrs)
        if var.size > 1:
            ET.SubElement(el, "Dimension", start=str(var.size))
    ms = ET.SubElement(root, "ModelStructure")
    deps = output_dependencies(spec)
    for port in spec.outputs:
        dep = [vrs[name] for name in deps[port.name]]
        attrs = {"valueReference": str(vrs[port.name]), "dependencies": " ".join(map(str, dep))}
        if dep:
            attrs["dependenciesKind"] = " ".join(["dependent"] * len(dep))
        ET.SubElement(ms, "Output", attrs)
    for port in spec.outputs:
        ET.SubElement(ms, "InitialUnknown", valueReference=str(vrs[port.name]))
    if spec.step_multiple_of or spec.fall_indicator:  # cosot's annotations (README, "Entities ...")
        note = ET.SubElement(ET.SubElement(root, "Annotations"), "Annotation", type="cosot")
        _cosot_annotations(note, spec)
    return _serialize(root)


def _cosot_annotations(holder, spec: Entity) -> None:
    """StepMultipleOf: every communication step is a whole multiple of that parameter; FallIndicator: the
    output that is >= 0.5 once the robot has fallen."""
    if spec.step_multiple_of:
        ET.SubElement(holder, "StepMultipleOf", parameter=spec.step_multiple_of)
    if spec.fall_indicator:
        ET.SubElement(holder, "FallIndicator", output=spec.fall_indicator)


def build_description(spec: Entity, sources: list[str], include: str | None = None, libraries=()) -> bytes:
    """sources/buildDescription.xml (FMI 3.0 layout; also shipped in FMI 2.0 FMUs): the C files, the include
    folder (relative to sources/) of a C kernel's headers, and the libraries: libm and those shipped next to
    the binary (linked with an rpath of $ORIGIN)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    conf = ET.SubElement(root, "BuildConfiguration", modelIdentifier=spec.name)
    fs = ET.SubElement(conf, "SourceFileSet", language="C99")
    for name in sources:
        if name.endswith(".c"):
            ET.SubElement(fs, "SourceFile", name=name)
    if include:
        ET.SubElement(fs, "IncludeDirectory", name=include)
    ET.SubElement(conf, "Library", name="m")
    for lib in libraries:
        ET.SubElement(conf, "Library", name=lib.name.removeprefix("lib").split(".so")[0], external="false",
                      description=f"{lib.name}, shipped in binaries/ next to the FMU's library (rpath $ORIGIN)")
    return _serialize(root)


def _serialize(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"
