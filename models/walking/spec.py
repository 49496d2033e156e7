"""Plain descriptions of the walking entities' ports and parameters.

models/ knows nothing of FMI (DESIGN.md §1): these dataclasses only say what
each vector means. An adapter in fmus/ maps them onto its own entity spec; the
field names follow fmus/spec.py so that mapping is one line per field.

Every value is a Float64 vector; flags are 0.0/1.0. Units are SI strings
("m", "s", "rad", "1"); "" means mixed units, said in the description.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Port:
    """An input or output vector of an entity."""

    name: str
    size: int
    unit: str
    description: str
    start: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.start) != self.size:
            raise ValueError(f"port '{self.name}': {len(self.start)} start values for a size of {self.size}")


@dataclass(frozen=True)
class Parameter:
    """A parameter vector; every element must lie in [min, max].

    ``tunable`` is False for parameters whose change needs a new build
    (none here: sizes are fixed by the module constants instead).
    """

    name: str
    size: int
    unit: str
    description: str
    start: tuple[float, ...]
    min: float = -math.inf
    max: float = math.inf
    tunable: bool = True

    def __post_init__(self) -> None:
        if len(self.start) != self.size:
            raise ValueError(f"parameter '{self.name}': {len(self.start)} start values for a size of {self.size}")


def port(name: str, size: int, unit: str, description: str, start: float | Sequence[float] = 0.0) -> Port:
    return Port(name, size, unit, description, _values(start, size))


def parameter(name: str, size: int, unit: str, description: str, start: float | Sequence[float],
              lo: float = -math.inf, hi: float = math.inf) -> Parameter:
    return Parameter(name, size, unit, description, _values(start, size), lo, hi)


def _values(value: float | Sequence[float], size: int) -> tuple[float, ...]:
    if np.isscalar(value):
        return (float(value),) * size
    return tuple(float(v) for v in np.asarray(value, dtype=float).ravel())


@dataclass(frozen=True)
class Kernel:
    """The three casadi Functions of the kernel contract.

    ``init(p) -> x0``, ``step(t, h, x, u, p) -> x_next``, ``output(t, x, u, p) -> y``.
    """

    init: ca.Function
    step: ca.Function
    output: ca.Function


@dataclass(frozen=True)
class EntityDescription:
    """One entity: its ports, parameters, state size and kernel."""

    name: str
    description: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    parameters: tuple[Parameter, ...]
    state_size: int
    kernel: Kernel
    default_step: float = 0.005
    extra: dict = field(default_factory=dict)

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
            v = np.asarray(values.get(item.name, item.start), dtype=float).ravel()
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
