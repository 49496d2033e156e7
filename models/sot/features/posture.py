"""Posture: the joint angles themselves (the last task of the walking stack).

s = the actuated joint angles [rad] (pinocchio order, 32 for Talos), s* the
reference posture (half-sitting by default), e = s - s*, and J = S = [0 | I]:
the constant selection of the joint rates in v. The hierarchy knows that J is a
selection (:attr:`selection`) and solves a last posture level in the task space
of the levels above. A mask keeps some joints (by their pinocchio names).
"""

from __future__ import annotations

from typing import Sequence

import casadi as cs
import numpy as np

from ...robot.tree import FREE_FLYER
from .base import Feature, FeatureValue


def actuated_joints(robot) -> list:
    return [j for j in robot.tree.joints if j.kind != FREE_FLYER]


class PostureFeature(Feature):
    kind = "posture"
    reference_unit = "rad"
    velocity_unit = "rad/s"

    def __init__(self, joint_names: Sequence[str], mask: Sequence[str] | None = None):
        self._joint_names = tuple(joint_names)
        super().__init__(mask)

    @classmethod
    def of(cls, robot, mask: Sequence[str] | None = None) -> "PostureFeature":
        return cls([j.name for j in actuated_joints(robot)], mask)

    @property
    def rows(self) -> tuple[str, ...]:
        return self._joint_names

    @property
    def reference_size(self) -> int:
        return len(self._joint_names)

    @property
    def reference_description(self) -> str:
        return f"reference posture, the {len(self._joint_names)} actuated joints in pinocchio order [rad]"

    @property
    def velocity_size(self) -> int:
        return len(self._joint_names)

    def _joints(self, robot):
        by_name = {j.name: j for j in actuated_joints(robot)}
        missing = [n for n in self._joint_names if n not in by_name]
        if missing:
            raise ValueError(f"posture feature: joints {missing} are not actuated joints of the robot")
        return [by_name[n] for n in self._joint_names]

    def selection(self, robot) -> tuple[int, ...] | None:
        joints = self._joints(robot)
        return tuple(joints[i].idx_v for i in self.mask)

    def _evaluate(self, robot, reference, velocity):
        joints = self._joints(robot)
        value = cs.vertcat(*[robot.q[j.idx_q] for j in joints])
        jac = cs.SX(len(joints), robot.nv)
        for row, j in enumerate(joints):
            jac[row, j.idx_v] = 1.0
        return FeatureValue(value=value, desired=reference, error=value - reference, jacobian=jac,
                            feedforward=cs.SX(len(joints), 1) if velocity is None else velocity)

    def current_reference(self, robot, q):
        return np.array([q[j.idx_q] for j in self._joints(robot)], dtype=float)
