"""The entity spec: everything an FMU is generated from, said once (DESIGN.md §3).

An entity has input and output ports, parameters, an internal state and a
kernel. Ports and parameters are vectors of Float64 (a flag is 0.0/1.0); in
FMI 2.0 a port ``wrench`` of size 6 becomes the structured scalars
``wrench[1]`` .. ``wrench[6]``, in FMI 3.0 one array variable ``wrench``.

Kernels:

* :class:`CasadiKernel` — casadi Functions ``init(p) -> x0``,
  ``step(t, h, x, u, p) -> x_next`` and ``output(t, x, u, p) -> y``, where
  ``u``, ``y`` and ``p`` are the ports and parameters concatenated in declared
  order. They are code-generated to C. The outputs' direct dependencies on
  inputs (ModelStructure) come from the sparsity of d output / d u.
* :class:`CKernel` — hand-written C filling the runtime's ``cs_kernel`` hooks
  (the MuJoCo plant); it declares its output dependencies itself.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import casadi as ca

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class SpecError(ValueError):
    """An entity spec that cannot become an FMU; the message says which field and why."""


def _as_tuple(value: float | Sequence[float], size: int, what: str) -> tuple[float, ...]:
    if isinstance(value, (int, float)):
        values = (float(value),) * size
    else:
        values = tuple(float(v) for v in value)
    if len(values) != size:
        raise SpecError(f"{what}: {len(values)} start values given for a size of {size}")
    if not all(math.isfinite(v) for v in values):
        raise SpecError(f"{what}: start values must be finite, got {values}")
    return values


@dataclass(frozen=True)
class Port:
    """An input or output vector.

    ``unit`` is an SI unit string (``m``, ``N.m``, ``rad/s``, ``1``) or "" when
    the elements have mixed units (a wrench): then say the units in ``description``.
    """

    name: str
    size: int = 1
    unit: str = ""
    description: str = ""
    start: float | Sequence[float] = 0.0

    @property
    def start_values(self) -> tuple[float, ...]:
        return _as_tuple(self.start, self.size, f"port '{self.name}'")


@dataclass(frozen=True)
class Parameter:
    """A parameter vector with its valid range (every element must lie in [min, max])."""

    name: str
    size: int = 1
    unit: str = ""
    start: float | Sequence[float] = 0.0
    min: float = -math.inf
    max: float = math.inf
    tunable: bool = True
    description: str = ""

    @property
    def start_values(self) -> tuple[float, ...]:
        return _as_tuple(self.start, self.size, f"parameter '{self.name}'")


@dataclass(frozen=True)
class CasadiKernel:
    """Kernel kinds 1 and 2: casadi Functions, code-generated to C.

    ``substep`` names a scalar parameter: one doStep of h then runs
    ceil(h / substep) equal steps of ``step`` (a fixed-step integrator).
    """

    init: ca.Function
    step: ca.Function
    output: ca.Function
    substep: str | None = None


@dataclass(frozen=True)
class CKernel:
    """Kernel kind 3: hand-written C providing ``const cs_kernel <symbol>``.

    ``sources`` are compiled with the runtime; ``output_dependencies`` maps each
    output port to the input ports it depends on directly (none by default).
    ``libraries`` are shared libraries copied next to the FMU's binary and
    linked with an rpath of ``$ORIGIN``.
    """

    sources: tuple[Path, ...]
    symbol: str
    n_states: int = 0
    include_dirs: tuple[Path, ...] = ()
    libraries: tuple[Path, ...] = ()
    output_dependencies: dict[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class EntitySpec:
    """One entity, ready to be built into FMI 2.0 and FMI 3.0 co-simulation FMUs.

    ``default_step`` and ``default_stop`` [s] become the DefaultExperiment;
    ``resources`` are (source path, name inside resources/) pairs.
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
        offset = 0
        for p in self.parameters:
            if p.name == name:
                return offset
            offset += p.size
        raise SpecError(f"{self.name}: no parameter named '{name}'")


def validate(spec: EntitySpec) -> None:
    """Raise SpecError for anything that would give an invalid FMU."""
    where = f"entity '{spec.name}'"
    if not _NAME.match(spec.name):
        raise SpecError(f"{where}: the name must be a C identifier")
    seen: set[str] = set()
    for group in (spec.inputs, spec.outputs, spec.parameters):
        for item in group:
            if not _NAME.match(item.name):
                raise SpecError(f"{where}: '{item.name}' is not a valid variable name (letters, digits, _)")
            if item.name in seen or item.name == "time":
                raise SpecError(f"{where}: the name '{item.name}' is used twice (or is the reserved 'time')")
            seen.add(item.name)
            if item.size < 1:
                raise SpecError(f"{where}: '{item.name}' has size {item.size}; sizes must be >= 1")
            item.start_values  # checks the count and finiteness
    for p in spec.parameters:
        if not p.min <= p.max:
            raise SpecError(f"{where}: parameter '{p.name}' has min {p.min} > max {p.max}")
        bad = [v for v in p.start_values if not p.min <= v <= p.max]
        if bad:
            raise SpecError(f"{where}: parameter '{p.name}' starts at {bad[0]}, outside [{p.min}, {p.max}]")
    if not (spec.default_step > 0 and spec.default_stop > 0):
        raise SpecError(f"{where}: default_step and default_stop must be > 0")
    if isinstance(spec.kernel, CasadiKernel):
        _validate_casadi(spec, where)


def _validate_casadi(spec: EntitySpec, where: str) -> None:
    k = spec.kernel
    nx, nu, ny, np_ = spec.nx, spec.nu, spec.ny, spec.np
    expected = {
        "init": (k.init, [np_], [nx]),
        "step": (k.step, [1, 1, nx, nu, np_], [nx]),
        "output": (k.output, [1, nx, nu, np_], [ny]),
    }
    for label, (f, ins, outs) in expected.items():
        got_in = [f.numel_in(i) for i in range(f.n_in())]
        got_out = [f.numel_out(i) for i in range(f.n_out())]
        if got_in != ins or got_out != outs:
            raise SpecError(
                f"{where}: kernel function '{label}' has inputs {got_in} and outputs {got_out}; "
                f"expected inputs {ins} (t, h, x, u, p as applicable) and outputs {outs}"
            )
    if k.substep is not None:
        p = next((p for p in spec.parameters if p.name == k.substep), None)
        if p is None or p.size != 1 or p.min <= 0:
            raise SpecError(f"{where}: the substep parameter '{k.substep}' must be a scalar parameter with min > 0")


def output_dependencies(spec: EntitySpec) -> dict[str, tuple[str, ...]]:
    """For each output port, the input ports it depends on directly (feedthrough)."""
    if isinstance(spec.kernel, CKernel):
        deps = spec.kernel.output_dependencies
        return {p.name: tuple(deps.get(p.name, ())) for p in spec.outputs}
    if spec.nu == 0:
        return {p.name: () for p in spec.outputs}
    sparsity = spec.kernel.output.jac_sparsity(0, 2)  # d y / d u
    rows, cols = sparsity.get_triplet()
    in_of = []
    for port in spec.inputs:
        in_of += [port.name] * port.size
    out_of = []
    for port in spec.outputs:
        out_of += [port.name] * port.size
    found: dict[str, set[str]] = {p.name: set() for p in spec.outputs}
    for r, c in zip(rows, cols):
        found[out_of[r]].add(in_of[c])
    order = [p.name for p in spec.inputs]
    return {name: tuple(sorted(s, key=order.index)) for name, s in found.items()}
