"""Centre of mass of the whole robot (paper 000 III-B.4: the featureCom example).

s = c [m], world frame; J = the CoM Jacobian (pinocchio's jacobianCenterOfMass);
e = c - c*. A mask keeps some axes, e.g. ``["x", "y"]`` for the ground
projection only. A reference velocity dc*/dt [m/s] (the pattern generator's
com_vel) feeds forward.
"""

from __future__ import annotations

from typing import Sequence

from .vector import VectorFeature


class ComFeature(VectorFeature):
    kind = "com"

    def __init__(self, mask: Sequence[str] | None = None):
        super().__init__(("x", "y", "z"), lambda robot: robot.com(), lambda robot: robot.com_jacobian(),
                         unit="m", mask=mask, description="desired centre of mass [m], world frame")
