"""Waist height with no roll and no pitch (paper 001 VI-A: the LIPM's constant height,
and the angular momentum approximated by a waist kept level).

Rows (world axes), for the waist frame (``base``: Talos' pelvis) with origin p
and rotation R, and its z axis z_b = R e_z:

* ``z``: p_z - h* [m], the height above the ground plane z = 0;
* ``roll``, ``pitch``: (e_z x z_b)_x = -z_b,y and (e_z x z_b)_y = z_b,x, the tilt of
  the waist's z axis as sin(tilt) times its world-horizontal rotation axis; zero
  exactly when roll and pitch are zero, whatever the yaw (a turning robot keeps
  its heading free), and equal to the roll and pitch angles to first order when
  the yaw is zero.

s* is the height h* alone (the tilt target is level). Jacobian: dz_b/dt = w x z_b
with w = J_ang v, so d(z_b,x)/dt = z_b,z w_y - z_b,y w_z and
d(-z_b,y)/dt = z_b,z w_x - z_b,x w_z; the height row is J_lin's z row. A
reference rate dh*/dt [m/s] feeds forward.
"""

from __future__ import annotations

from typing import Sequence

import casadi as cs
import numpy as np

from .base import Feature, FeatureValue, check_frame, placement_function


class WaistFeature(Feature):
    kind = "waist"
    reference_unit = "m"
    velocity_unit = "m/s"

    def __init__(self, frame: str = "base", mask: Sequence[str] | None = None):
        super().__init__(mask)
        self.frame = frame

    @property
    def rows(self) -> tuple[str, ...]:
        return ("z", "roll", "pitch")

    @property
    def reference_size(self) -> int:
        return 1

    @property
    def reference_description(self) -> str:
        return f"desired height of {self.frame} above the ground [m] (roll and pitch are held at zero)"

    @property
    def velocity_size(self) -> int:
        return 1

    def _evaluate(self, robot, reference, velocity):
        check_frame(robot, self.frame, "waist feature")
        pos, rot = robot.frame_placement(self.frame)
        jac = robot.frame_jacobian(self.frame)
        zb = rot[:, 2]
        w = jac[3:6, :]
        tilt = cs.vertcat(-zb[1], zb[0])
        jac_tilt = cs.vertcat(zb[2] * w[0, :] - zb[0] * w[2, :], zb[2] * w[1, :] - zb[1] * w[2, :])
        ff = cs.SX(3, 1) if velocity is None else cs.vertcat(velocity[0], 0, 0)
        return FeatureValue(
            value=cs.vertcat(pos[2], tilt),
            desired=cs.vertcat(reference[0], 0, 0),
            error=cs.vertcat(pos[2] - reference[0], tilt),
            jacobian=cs.vertcat(jac[2, :], jac_tilt),
            feedforward=ff,
        )

    def current_reference(self, robot, q):
        pos, _ = placement_function(robot, self.frame)(q)
        return pos.full().ravel()[2:3]

    def describe(self) -> str:
        return super().describe() + f" of {self.frame}"
