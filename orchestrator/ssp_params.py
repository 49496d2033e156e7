"""SSP parameter sets (.ssv files and inline ssv:ParameterSet) as name -> value, and the step annotations.

Values are floats, or lists of floats for SSP 2.0 array values ("1 2 3",
row-major as in FMI). cosot sets Real/Float64 variables only, so other types
are refused rather than written through the wrong FMI setter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .ssp_xml import COSOT, OMS, OSP, SSC, SSD, SSV, Package, origin, parse_xml, tag
from .system import ConfigError, Origin

REAL_TAGS = ("Real", "Float64", "Float32")
OTHER_TAGS = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean",
              "String", "Enumeration", "Binary", "Clock")


@dataclass
class Binding:
    """One ParameterBinding's values with full names (prefix applied), as read."""

    values: dict[str, float | list[float]]
    origins: dict[str, Origin]


def read_binding(el, package: Package, file: str) -> Binding:
    """An ssd:ParameterBinding: inline ssv:ParameterSet or a source .ssv; no mappings."""
    where = origin(file, el)
    kind = el.get("type", "application/x-ssp-parameter-set")
    if kind != "application/x-ssp-parameter-set":
        raise ConfigError(where, f"parameter binding of type '{kind}': only SSP parameter sets "
                                 "(application/x-ssp-parameter-set, .ssv) are supported")
    if el.find(tag(SSD, "ParameterMapping")) is not None:
        raise ConfigError(where, "parameter mappings (.ssm) are not supported; give the values under the "
                                 "variables' own names")
    if el.get("sourceBase", "SSD") != "SSD":
        raise ConfigError(where, "sourceBase='component' (a parameter set inside the FMU) is not supported")
    source = el.get("source")
    if source is not None:
        path = package.resolve(source, where, "parameter source")
        set_file = package.label(path)
        pset = parse_xml(path, set_file)
        if pset.tag != tag(SSV, "ParameterSet"):
            raise ConfigError(origin(set_file, pset), f"expected an ssv:ParameterSet ({SSV}), found <{pset.tag}>")
        sets = [(pset, set_file)]
    else:
        sets = [(p, file) for p in el.iterfind(f"{{{SSD}}}ParameterValues/{{{SSV}}}ParameterSet")]
        if not sets:
            raise ConfigError(where, "the parameter binding has neither a source nor inline ssv:ParameterValues")
    prefix = el.get("prefix") or ""
    out = Binding({}, {})
    for pset, set_file in sets:
        for p in pset.iterfind(f"{{{SSV}}}Parameters/{{{SSV}}}Parameter"):
            name = p.get("name")
            here = origin(set_file, p)
            if not name:
                raise ConfigError(here, "a parameter without a name")
            out.values[prefix + name] = _value(p, name, here)
            out.origins[prefix + name] = here
    return out


def _value(p, name: str, where: Origin) -> float | list[float]:
    for local in REAL_TAGS:
        v = p.find(tag(SSV, local))
        if v is not None:
            text = v.get("value")
            try:
                values = [float(s) for s in (text or "").split()]
            except ValueError:
                raise ConfigError(where, f"parameter '{name}': '{text}' is not a number") from None
            if not values or not all(math.isfinite(x) for x in values):
                raise ConfigError(where, f"parameter '{name}': values must be finite numbers, got '{text}'")
            return values[0] if len(values) == 1 else values
    for local in OTHER_TAGS:
        if p.find(tag(SSV, local)) is not None:
            raise ConfigError(where, f"parameter '{name}' is of type {local}; cosot sets Real/Float64 "
                                     "parameters only")
    raise ConfigError(where, f"parameter '{name}' has no value element (ssv:Real, ssv:Float64, ...)")


@dataclass
class Settings:
    """Run settings found in annotations: the macro step [s], and cosot's own when it wrote the file."""

    step: float | None = None
    attributes: dict[str, str] | None = None  # cosot:Settings
    record: dict[str, str] | None = None  # cosot:Record


def annotations(el, kind: str):
    """The content elements of <ssc:Annotation type=kind> under el's ssd:Annotations."""
    for a in el.iterfind(f"{{{SSD}}}Annotations/{{{SSC}}}Annotation"):
        if a.get("type") == kind:
            yield from a


def read_settings(system_el, root_el, file: str) -> Settings:
    """cosot's annotation first, else OMSimulator's FixedStepMaster stepSize (with or without oms:Annotations),
    else libcosim's FixedStepAlgorithm baseStepSize (com.opensimulationplatform, in the DefaultExperiment)."""
    s = Settings()
    for holder in (system_el, root_el):
        for content in annotations(holder, "org.cosot"):
            if content.tag == tag(COSOT, "Settings") and s.attributes is None:
                s.attributes = dict(content.attrib)
                rec = content.find(tag(COSOT, "Record"))
                s.record = dict(rec.attrib) if rec is not None else None
        if s.step is None:
            for content in annotations(holder, "org.openmodelica"):
                master = next(content.iter(tag(OMS, "FixedStepMaster")), None)
                if master is not None and master.get("stepSize"):
                    s.step = positive(master.get("stepSize"), origin(file, master), "stepSize")
    experiment = root_el.find(tag(SSD, "DefaultExperiment"))
    if s.step is None and experiment is not None:
        for content in annotations(experiment, "com.opensimulationplatform"):
            algorithm = next(content.iter(tag(OSP, "FixedStepAlgorithm")), None)
            if algorithm is not None and algorithm.get("baseStepSize"):
                s.step = positive(algorithm.get("baseStepSize"), origin(file, algorithm), "baseStepSize")
                break
    if s.attributes and "step" in s.attributes:
        s.step = positive(s.attributes["step"], Origin(file), "the cosot step")
    return s


def positive(text: str, where: Origin, what: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ConfigError(where, f"{what} '{text}' is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise ConfigError(where, f"{what} must be a positive number, got '{text}'")
    return value
