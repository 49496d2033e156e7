"""The entity model: what an entity is, said once, for every kind of kernel (DESIGN.md §3).

An entity has input and output ports, parameters, an internal state and a
kernel; each entity module declares its own next to its math
(``models/walking/footsteps.py``, ``models/sot/kernel.py``,
``models/modelica/entities.py``, ``models/robot/plant.py``). ``fmus/`` turns an
:class:`Entity` into FMUs and adds only what is FMI's: value references, the
two modelDescription.xml files, the C glue.

Every value is a Float64 vector (a flag is 0.0/1.0). Units are SI strings
("m", "N.m", "rad/s", "1"); "" means the elements have mixed units (a
wrench), said in the description. In FMI 2.0 a port ``wrench`` of size 6
becomes the structured scalars ``wrench[1]`` .. ``wrench[6]``, in FMI 3.0 one
array variable.

Kernels:

* :class:`CasadiKernel`: casadi Functions ``init(p) -> x0``,
  ``step(t, h, x, u, p) -> x_next`` and ``output(t, x, u, p) -> y``, where
  ``u``, ``y`` and ``p`` are the ports and parameters concatenated in declared
  order, code-generated to C. The outputs' direct dependencies on inputs come
  from the sparsity of d output / d u. Modelica models become one of these.
* :class:`CKernel`: hand-written C filling the runtime's ``cs_kernel`` hooks
  (the MuJoCo plant); it declares its output dependencies itself.

:class:`Layout` names the slices of a flat state or parameter vector, for
casadi SX/MX and numpy alike.
"""

from __future__ import annotations

import math
import re
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

import numpy as np

if TYPE_CHECKING:  # casadi is imported where a kernel is made, not to read an entity's declaration
    import casadi as ca

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class EntityError(ValueError):
    """An entity that cannot become an FMU; the message says which field and why."""


def _as_tuple(value: float | Sequence[float], size: int, what: str) -> tuple[float, ...]:
    if np.isscalar(value):
        values = (float(value),) * size
    else:
        values = tuple(float(v) for v in np.asarray(value, dtype=float).ravel())
    if len(values) != size:
        raise EntityError(f"{what}: {len(values)} start values given for a size of {size}")
    if not all(math.isfinite(v) for v in values):
        raise EntityError(f"{what}: start values must be finite, got {values}")
    return values


@dataclass(frozen=True)
class Elements:
    """What each element of a vector is: a short name (a joint, "x", "qw") and its unit."""

    names: tuple[str, ...]
    units: tuple[str, ...]

    @classmethod
    def uniform(cls, names: Sequence[str], unit: str) -> "Elements":
        return cls(tuple(names), (unit,) * len(names))


POSE = Elements(("x", "y", "z", "qw", "qx", "qy", "qz"), ("m",) * 3 + ("1",) * 4)
"""A pose (DESIGN.md §4): position [m], then a unit quaternion scalar first."""
TWIST = Elements(("vx", "vy", "vz", "wx", "wy", "wz"), ("m/s",) * 3 + ("rad/s",) * 3)
"""A twist: linear velocity [m/s], then angular velocity [rad/s]."""
WRENCH = Elements(("fx", "fy", "fz", "tx", "ty", "tz"), ("N",) * 3 + ("N.m",) * 3)
"""A wrench: force [N], then torque [N m]."""
DISPLACEMENT = Elements(("x", "y", "z", "rx", "ry", "rz"), ("m",) * 3 + ("rad",) * 3)
"""A small 6D displacement: translation [m], then rotation vector [rad]."""
FOOTPRINT = Elements(("x", "y", "theta"), ("m", "m", "rad"))
"""A footprint on the ground: position [m] and yaw [rad]."""


class _Described:
    """Per-element unit and description, shared by ports and parameters."""

    def element_unit(self, i: int) -> str:
        """The unit of element ``i`` (0-based): its own when the vector's elements differ, else the vector's."""
        return self.elements.units[i] if self.elements else self.unit

    def element_description(self, i: int) -> str:
        """The description of element ``i`` (0-based), naming the element when the vector says what it is."""
        if not self.elements:
            return self.description
        return f"{self.description} [{self.elements.names[i]}]" if self.description else self.elements.names[i]


@dataclass(frozen=True)
class Port(_Described):
    """An input or output vector: ``size`` elements of ``unit`` ("" for mixed units); ``elements`` says
    what each element is and its unit."""

    name: str
    size: int = 1
    unit: str = ""
    description: str = ""
    start: float | Sequence[float] = 0.0
    _: KW_ONLY
    elements: Elements | None = None

    @property
    def start_values(self) -> tuple[float, ...]:
        return _as_tuple(self.start, self.size, f"port '{self.name}'")


@dataclass(frozen=True)
class Parameter(_Described):
    """A parameter vector; every element must lie in [min, max].

    ``tunable`` False: the value is fixed once initialization ends.
    """

    name: str
    size: int = 1
    unit: str = ""
    _: KW_ONLY
    description: str = ""
    start: float | Sequence[float] = 0.0
    min: float = -math.inf
    max: float = math.inf
    tunable: bool = True
    elements: Elements | None = None

    @property
    def start_values(self) -> tuple[float, ...]:
        return _as_tuple(self.start, self.size, f"parameter '{self.name}'")


def port(name: str, size: int, unit: str, description: str, start: float | Sequence[float] = 0.0, *,
         elements: Elements | None = None) -> Port:
    """A :class:`Port` with its start values frozen into a tuple."""
    return Port(name, size, unit, description, _as_tuple(start, size, f"port '{name}'"), elements=elements)


def parameter(name: str, size: int, unit: str, description: str, start: float | Sequence[float],
              lo: float = -math.inf, hi: float = math.inf, *, tunable: bool = True,
              elements: Elements | None = None) -> Parameter:
    """A :class:`Parameter` valid in [lo, hi], its start values frozen into a tuple."""
    return Parameter(name, size, unit, description=description, start=_as_tuple(start, size, f"parameter '{name}'"),
                     min=lo, max=hi, tunable=tunable, elements=elements)


@dataclass(frozen=True)
class CasadiKernel:
    """casadi Functions, code-generated to C.

    ``substep`` names a scalar parameter: one doStep of h then runs
    ceil(h / substep) equal steps of ``step`` (a fixed-step integrator, or a
    control tick).
    """

    init: ca.Function
    step: ca.Function
    output: ca.Function
    substep: str | None = None


@dataclass(frozen=True)
class CKernel:
    """Hand-written C providing ``const cs_kernel <symbol>``.

    ``sources`` are compiled with the runtime; ``output_dependencies`` maps each
    output port to the input ports it depends on directly (none by default).
    ``libraries`` are shared libraries copied next to the FMU's binary and
    linked with an rpath of ``$ORIGIN``.
    """

    symbol: str
    sources: tuple[Path, ...] = ()
    n_states: int = 0
    include_dirs: tuple[Path, ...] = ()
    libraries: tuple[Path, ...] = ()
    output_dependencies: dict[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class Entity:
    """One entity: ports, parameters, kernel, and what a runner needs to know of it.

    ``default_step`` and ``default_stop`` [s] become the FMU's DefaultExperiment;
    ``resources`` are (source path, name inside resources/) pairs; ``commands``,
    when given, parses the entity's own command language (paper 000's
    ``parsecmd``) into parameter values (name -> list of floats); ``extra``
    holds what tests and references of the entity's own module need (its
    casadi functions, layouts) and is not part of the FMU.
    """

    name: str
    description: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    parameters: tuple[Parameter, ...]
    kernel: CasadiKernel | CKernel
    default_step: float = 0.005
    default_stop: float = 10.0
    resources: tuple[tuple[Path, str], ...] = ()
    documentation: str = ""
    """What the entity computes, with the equations and the paper they come from (plain text; the FMU's
    documentation/index.html shows it): usually its module's docstring."""
    commands: Callable[[str], dict] | None = field(default=None, compare=False)
    extra: dict = field(default_factory=dict, compare=False, repr=False)
    step_multiple_of: str | None = None
    """A scalar parameter every communication step must be a whole multiple of (the plant's physics
    ``timestep``): the FMU declares it in its model description (cosot's vendor annotation), so that the
    orchestrator checks it at load; the kernel refuses such a step at doStep too."""
    fall_indicator: str | None = None
    """A scalar output that is >= 0.5 once the robot has fallen (the plant's ``fallen``): the FMU declares it
    in cosot's vendor annotation, and the orchestrator ends such a run with the status ``fell`` and its time."""

    def __post_init__(self) -> None:
        validate(self)

    @property
    def nu(self) -> int:
        return sum(p.size for p in self.inputs)

    @property
    def ny(self) -> int:
        return sum(p.size for p in self.outputs)

    @property
    def np(self) -> int:
        return sum(p.size for p in self.parameters)

    @property
    def nx(self) -> int:
        if isinstance(self.kernel, CasadiKernel):
            return self.kernel.init.size1_out(0) if self.kernel.init.n_out() else 0
        return self.kernel.n_states

    def parameter_offset(self, name: str) -> int:
        """The offset of parameter ``name`` in the concatenated parameter vector."""
        offset = 0
        for p in self.parameters:
            if p.name == name:
                return offset
            offset += p.size
        raise EntityError(f"{self.name}: no parameter named '{name}'")

    def slices(self, group: str) -> dict[str, slice]:
        """Offsets of each port/parameter in its concatenated vector (``inputs``, ``outputs``, ``parameters``)."""
        out, offset = {}, 0
        for item in getattr(self, group):
            out[item.name] = slice(offset, offset + item.size)
            offset += item.size
        return out

    def vector(self, group: str, **values) -> np.ndarray:
        """The concatenated vector of ``group`` from start values, overridden by ``values`` (name -> value).

        An unknown name raises a ValueError listing the known ones.
        """
        items = getattr(self, group)
        known = {item.name: item for item in items}
        for name in values:
            if name not in known:
                raise ValueError(f"{self.name}: no {group[:-1]} named '{name}'; known: {', '.join(known)}")
        parts = []
        for item in items:
            v = np.asarray(values.get(item.name, item.start_values), dtype=float).ravel()
            if v.size == 1 and item.size > 1:
                v = np.full(item.size, float(v[0]))
            if v.size != item.size:
                raise ValueError(f"{self.name}: '{item.name}' needs {item.size} values, got {v.size}")
            parts.append(v)
        return np.concatenate(parts) if parts else np.zeros(0)

    def split(self, group: str, vector) -> dict[str, np.ndarray]:
        """The inverse of :meth:`vector`: name -> values."""
        v = np.asarray(vector, dtype=float).ravel()
        return {name: v[s] for name, s in self.slices(group).items()}


def validate(entity: Entity) -> None:
    """Raise EntityError for anything that would give an invalid FMU."""
    where = f"entity '{entity.name}'"
    if not _NAME.match(entity.name):
        raise EntityError(f"{where}: the name must be a C identifier")
    if entity.step_multiple_of is not None:
        p = next((p for p in entity.parameters if p.name == entity.step_multiple_of), None)
        if p is None or p.size != 1 or not p.min > 0:
            raise EntityError(f"{where}: step_multiple_of '{entity.step_multiple_of}' must be a scalar parameter "
                              "with min > 0")
    if entity.fall_indicator is not None:
        p = next((p for p in entity.outputs if p.name == entity.fall_indicator), None)
        if p is None or p.size != 1:
            raise EntityError(f"{where}: fall_indicator '{entity.fall_indicator}' must be a scalar output")
    seen: set[str] = set()
    for group in (entity.inputs, entity.outputs, entity.parameters):
        for item in group:
            if not _NAME.match(item.name):
                raise EntityError(f"{where}: '{item.name}' is not a valid variable name (letters, digits, _)")
            if item.name in seen or item.name == "time":
                raise EntityError(f"{where}: the name '{item.name}' is used twice (or is the reserved 'time')")
            seen.add(item.name)
            if item.size < 1:
                raise EntityError(f"{where}: '{item.name}' has size {item.size}; sizes must be >= 1")
            item.start_values  # checks the count and finiteness
            el = item.elements
            if el is not None:
                if len(el.names) != item.size or len(el.units) != item.size:
                    raise EntityError(f"{where}: '{item.name}' has {item.size} elements but its elements name "
                                      f"{len(el.names)} and give {len(el.units)} units")
                if item.unit and set(el.units) != {item.unit}:
                    raise EntityError(f"{where}: '{item.name}' has the unit '{item.unit}' but its elements have "
                                      f"{sorted(set(el.units))}; leave the unit empty for mixed units")
    for p in entity.parameters:
        if not p.min <= p.max:
            raise EntityError(f"{where}: parameter '{p.name}' has min {p.min} > max {p.max}")
        bad = [v for v in p.start_values if not p.min <= v <= p.max]
        if bad:
            raise EntityError(f"{where}: parameter '{p.name}' starts at {bad[0]}, outside [{p.min}, {p.max}]")
    if not (entity.default_step > 0 and entity.default_stop > 0):
        raise EntityError(f"{where}: default_step and default_stop must be > 0")
    if isinstance(entity.kernel, CasadiKernel):
        _validate_casadi(entity, where)


def _validate_casadi(entity: Entity, where: str) -> None:
    k = entity.kernel
    nx, nu, ny, np_ = entity.nx, entity.nu, entity.ny, entity.np
    expected = {
        "init": (k.init, [np_], [nx]),
        "step": (k.step, [1, 1, nx, nu, np_], [nx]),
        "output": (k.output, [1, nx, nu, np_], [ny]),
    }
    for label, (f, ins, outs) in expected.items():
        got_in = [f.numel_in(i) for i in range(f.n_in())]
        got_out = [f.numel_out(i) for i in range(f.n_out())]
        if got_in != ins or got_out != outs:
            raise EntityError(
                f"{where}: kernel function '{label}' has inputs {got_in} and outputs {got_out}; "
                f"expected inputs {ins} (t, h, x, u, p as applicable) and outputs {outs}"
            )
    if k.substep is not None:
        p = next((p for p in entity.parameters if p.name == k.substep), None)
        if p is None or p.size != 1 or p.min <= 0:
            raise EntityError(f"{where}: the substep parameter '{k.substep}' must be a scalar parameter with min > 0")


def output_dependencies(entity: Entity) -> dict[str, tuple[str, ...]]:
    """For each output port, the input ports it depends on directly (feedthrough)."""
    if isinstance(entity.kernel, CKernel):
        deps = entity.kernel.output_dependencies
        return {p.name: tuple(deps.get(p.name, ())) for p in entity.outputs}
    if entity.nu == 0:
        return {p.name: () for p in entity.outputs}
    sparsity = entity.kernel.output.jac_sparsity(0, 2)  # d y / d u
    rows, cols = sparsity.get_triplet()
    in_of = []
    for p in entity.inputs:
        in_of += [p.name] * p.size
    out_of = []
    for p in entity.outputs:
        out_of += [p.name] * p.size
    found: dict[str, set[str]] = {p.name: set() for p in entity.outputs}
    for r, c in zip(rows, cols):
        found[out_of[r]].add(in_of[c])
    order = [p.name for p in entity.inputs]
    return {name: tuple(sorted(s, key=order.index)) for name, s in found.items()}


class Layout:
    """An ordered list of named fields of fixed sizes packed into one column vector."""

    def __init__(self, fields: Iterable[tuple[str, int, str]]):
        self.fields: list[tuple[str, int, str]] = list(fields)
        self.slices: dict[str, slice] = {}
        offset = 0
        for name, size, _ in self.fields:
            if name in self.slices:
                raise ValueError(f"field '{name}' declared twice")
            self.slices[name] = slice(offset, offset + size)
            offset += size
        self.size = offset

    def view(self, x) -> dict:
        """name -> sub-vector of ``x`` (casadi slices or numpy views)."""
        return {name: x[s] for name, s in self.slices.items()}

    def pack(self, view: dict, **changes):
        """A new vector: every field from ``changes`` when given there, else from ``view``."""
        import casadi as ca

        unknown = set(changes) - set(self.slices)
        if unknown:
            raise KeyError(f"unknown fields {sorted(unknown)}")
        parts = []
        for name, size, _ in self.fields:
            v = changes.get(name, view[name])
            if isinstance(v, (list, tuple)):
                v = ca.vertcat(*v) if any(isinstance(e, (ca.SX, ca.MX)) for e in v) else np.asarray(v, float)
            parts.append(v)
        if any(isinstance(p, (ca.SX, ca.MX)) for p in parts):
            return ca.vertcat(*[p if isinstance(p, (ca.SX, ca.MX)) else ca.DM(np.ravel(p)) for p in parts])
        return np.concatenate([np.ravel(p) for p in parts])

    def describe(self) -> str:
        """One line per field: offset, size, name, meaning."""
        return "\n".join(f"{self.slices[n].start:4d} [{s:3d}] {n}: {d}" for n, s, d in self.fields)
