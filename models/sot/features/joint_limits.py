"""Joint limits as a smoothly activated task (no inequality, no QP).

For each chosen joint with limits [lo, hi] (range r = hi - lo), a buffer of
``margin * r`` inside each limit; the penetration into it,
p = q - clamp(q, lo + margin r, hi - margin r) [rad], is zero in the safe interior.
The feature is e = phi(p) = p * sigma(|p| / (width r)) with the smoothstep
sigma(x) = x^2 (3 - 2 x) on [0, 1] (1 beyond): continuously differentiable, zero
with zero slope where the buffer begins. Its Jacobian J = phi'(p) S (S the
joint's selection row, phi' = sigma + x sigma'(x)) is exactly the derivative,
so the task row is a zero row in the interior -- it drops out of the hierarchy
exactly -- and grows smoothly into the buffer, where -lambda e pushes the joint
back to the buffer's edge.

Put it at the top of the stack: it then wins over every task, up to the damping
(rows that are barely active are damped, so the switch is continuous in dq). It
bounds motion only through the gain; the kernel also clamps the integrated command
to the limits, as the SoT's device does (the hard guarantee). s* is the limits
(lower then upper, 2 per joint [rad]), from the URDF by default.
"""

from __future__ import annotations

from typing import Sequence

import casadi as cs
import numpy as np

from .base import Feature, FeatureValue
from .posture import actuated_joints


def _smoothstep(x):
    xc = cs.fmin(x, 1.0)
    return xc * xc * (3 - 2 * xc), cs.if_else(x < 1.0, 6 * xc * (1 - xc), 0.0)


class JointLimitsFeature(Feature):
    """:param joint_names: joints to guard (pinocchio names).
    :param lower, upper: their limits [rad] (start values of the reference).
    :param margin: buffer width as a fraction of the range (0 < margin < 0.5).
    :param width: how far into the buffer the row reaches full weight, as a fraction of the range.
    """

    kind = "joint_limits"
    reference_unit = "rad"

    def __init__(self, joint_names: Sequence[str], lower: Sequence[float], upper: Sequence[float],
                 margin: float = 0.05, width: float = 0.02):
        self._joint_names = tuple(joint_names)
        super().__init__(None)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        if self.lower.shape != (len(joint_names),) or self.upper.shape != self.lower.shape:
            raise ValueError(f"joint_limits feature: {len(joint_names)} joints need as many lower and upper limits")
        if np.any(self.upper <= self.lower):
            bad = [n for n, lo, hi in zip(joint_names, self.lower, self.upper) if hi <= lo]
            raise ValueError(f"joint_limits feature: upper <= lower for {bad}")
        if not 0.0 < margin < 0.5 or not 0.0 < width:
            raise ValueError(f"joint_limits feature: margin must be in (0, 0.5) and width > 0, "
                             f"got margin={margin}, width={width}")
        self.margin, self.width = float(margin), float(width)

    @property
    def rows(self) -> tuple[str, ...]:
        return self._joint_names

    @property
    def reference_size(self) -> int:
        return 2 * len(self._joint_names)

    @property
    def reference_description(self) -> str:
        return f"lower then upper limits of the {len(self._joint_names)} guarded joints [rad]"

    def _joints(self, robot):
        by_name = {j.name: j for j in actuated_joints(robot)}
        missing = [n for n in self._joint_names if n not in by_name]
        if missing:
            raise ValueError(f"joint_limits feature: joints {missing} are not actuated joints of the robot")
        return [by_name[n] for n in self._joint_names]

    def _evaluate(self, robot, reference, velocity):
        joints = self._joints(robot)
        n = len(joints)
        lo, hi = reference[0:n], reference[n:2 * n]
        values, slopes = [], []
        for k, j in enumerate(joints):
            q = robot.q[j.idx_q]
            span = hi[k] - lo[k]
            pen = q - cs.fmin(cs.fmax(q, lo[k] + self.margin * span), hi[k] - self.margin * span)
            x = cs.fabs(pen) / (self.width * span)
            sig, dsig = _smoothstep(x)
            values.append(pen * sig)
            slopes.append(sig + x * dsig)
        value = cs.vertcat(*values)
        jac = cs.SX(n, robot.nv)
        for row, j in enumerate(joints):
            jac[row, j.idx_v] = slopes[row]
        return FeatureValue(value=value, desired=cs.SX(n, 1), error=value, jacobian=jac,
                            feedforward=cs.SX(n, 1))

    def current_reference(self, robot, q):
        return np.concatenate([self.lower, self.upper])
