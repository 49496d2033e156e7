"""The task of paper 000 III-B.5: stacked features (eq. 10) and the control law of eq. 3-4.

e = (s_1 - s_1*; ...; s_k - s_k*) stacks the features' errors and their
Jacobians; the desired rate is de*/dt = -lambda e (eq. 3), plus the features'
feed-forward when the references' rates are wired (de*/dt = -lambda e + ff).
The gain lambda [1/s] is a kernel parameter, so it can change at run time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import casadi as cs

from .features.base import Feature, FeatureValue
from .hierarchy import WEIGHTINGS, IDENTITY


@dataclass(frozen=True)
class TaskValue:
    error: cs.SX
    """e [dim] (eq. 5, 10)"""
    jacobian: cs.SX
    """J [dim x nv] (eq. 7)"""
    rate: cs.SX
    """de*/dt [dim] = -lambda e + feed-forward (eq. 3)"""
    features: tuple[FeatureValue, ...]


class Task:
    """A named task of one or more features.

    :param name: identifier; names the task's ports and parameters in the kernel.
    :param features: the features stacked in this order (eq. 10).
    :param gain: lambda [1/s] > 0, the start value of the task's gain parameter.
    :param weighting: "identity" (the kinematic inverse, eq. 2) or "inertia" (the
        pseudo-inverse weighted by the joint-space inertia, eq. 12-14: force tasks).
    :param damping: this task's own damping mu_i (start value of its parameter), or None
        to use the stack's damping.
    """

    def __init__(self, name: str, features: Sequence[Feature], gain: float = 1.0,
                 weighting: str = IDENTITY, damping: float | None = None):
        if not name.isidentifier():
            raise ValueError(f"task name {name!r} must be an identifier (it names ports and parameters)")
        if not features:
            raise ValueError(f"task '{name}' has no feature; give at least one")
        if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not math.isfinite(gain) or gain <= 0:
            raise ValueError(f"task '{name}': the gain lambda must be a finite number > 0 [1/s], got {gain!r}")
        if weighting not in WEIGHTINGS:
            raise ValueError(f"task '{name}': weighting must be one of {', '.join(WEIGHTINGS)}, got {weighting!r}")
        if damping is not None and (isinstance(damping, bool) or not isinstance(damping, (int, float))
                                    or not math.isfinite(damping) or damping < 0):
            raise ValueError(f"task '{name}': damping must be a finite number >= 0, got {damping!r}")
        self.damping = None if damping is None else float(damping)
        self.name = name
        self.features = tuple(features)
        self.gain = float(gain)
        self.weighting = weighting

    @property
    def dim(self) -> int:
        return sum(f.dim for f in self.features)

    def selection(self, robot) -> tuple[int, ...] | None:
        """velocity indices if every feature's Jacobian is a constant selection (posture)."""
        out: list[int] = []
        for f in self.features:
            sel = f.selection(robot)
            if sel is None:
                return None
            out += sel
        return tuple(out) if len(set(out)) == len(out) else None

    def evaluate(self, robot, references: Sequence[cs.SX], velocities: Sequence[cs.SX | None],
                 gain: cs.SX) -> TaskValue:
        """e, J and de*/dt at ``robot.q``: one reference (and optional velocity) per feature."""
        if len(references) != len(self.features) or len(velocities) != len(self.features):
            raise ValueError(f"task '{self.name}': {len(self.features)} features need as many references "
                             f"and velocities, got {len(references)} and {len(velocities)}")
        values = tuple(f.evaluate(robot, r, v) for f, r, v in zip(self.features, references, velocities))
        error = cs.vertcat(*[v.error for v in values])
        jac = cs.vertcat(*[v.jacobian for v in values])
        ff = cs.vertcat(*[v.feedforward for v in values])
        return TaskValue(error, jac, -gain * error + ff, values)

    def describe(self) -> str:
        feats = " + ".join(f.describe() for f in self.features)
        extra = ", inertia-weighted" if self.weighting != IDENTITY else ""
        if self.damping is not None:
            extra += f", damping {self.damping:g}"
        return f"{self.name}: {feats} ({self.dim} rows, lambda {self.gain:g} 1/s{extra})"
