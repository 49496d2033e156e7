"""The generic vector feature (paper 000's FeatureGeneric): any s(q) with its Jacobian.

e = s - s* [same unit as s], J = ds/dq along v (given with s), and a reference
rate ds*/dt feeds forward as is. CoM and posture are this feature with a given
s and J; a user may build one from any SX expressions of ``robot.q``.
"""

from __future__ import annotations

from typing import Callable, Sequence

import casadi as cs
import numpy as np

from .base import Feature, FeatureValue


class VectorFeature(Feature):
    """s = ``value(robot)`` [m] with ``jacobian(robot)`` [m x nv].

    :param rows: names of the m rows.
    :param value: robot -> SX [m], the feature as a function of ``robot.q``.
    :param jacobian: robot -> SX [m x nv] with ds/dt = J v.
    :param unit: unit of s (and s*).
    """

    kind = "vector"

    def __init__(self, rows: Sequence[str], value: Callable, jacobian: Callable, unit: str = "",
                 mask: Sequence[str] | None = None, description: str = "desired vector feature"):
        self._rows = tuple(rows)
        self._value, self._jacobian = value, jacobian
        self._unit = unit
        self._description = description
        super().__init__(mask)

    @property
    def rows(self) -> tuple[str, ...]:
        return self._rows

    @property
    def reference_size(self) -> int:
        return len(self._rows)

    @property
    def reference_unit(self) -> str:  # type: ignore[override]
        return self._unit

    @property
    def reference_description(self) -> str:
        return self._description

    @property
    def velocity_size(self) -> int:
        return len(self._rows)

    def _evaluate(self, robot, reference, velocity):
        value = self._value(robot)
        return FeatureValue(value=value, desired=reference, error=value - reference,
                            jacobian=self._jacobian(robot),
                            feedforward=cs.SX(len(self._rows), 1) if velocity is None else velocity)

    def current_reference(self, robot, q):
        return cs.Function("s", [robot.q], [self._value(robot)])(q).full().ravel()
