"""Tunable physics of the Talos MJCF: servo gains, joint dynamics, solver options.

A :data:`PerJoint` value is one number for all 32 joints, 32 numbers in pinocchio order
(talos.ACTUATED_JOINT_NAMES), or a mapping {joint-name prefix: number} where the longest matching
prefix wins (``{"leg": 1e4, "leg_left_4": 2e4, "": 100}``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Union

import numpy as np

PerJoint = Union[float, Sequence[float], Mapping[str, float]]

# Position servos, picked for a still stance and for walking at 1 ms (not identified on the robot):
# legs and torso stiff enough to sag ~1.5 mm under the robot's weight, the leg kv damping the stance
# sway (about 0.1 of critical on the whole robot pivoting at the ankles, overdamped on a swing leg);
# the knees (leg_*_4) five times stiffer, as they carry the most torque on bent legs: at 1e4 a
# single support sags the knee 12 mrad and pitches the pelvis back 15 mrad, which swings the free
# foot 1.5 cm forward of where the SoT puts it; 1e5 is past what 1 ms steps integrate cleanly
# (the measured ZMP chatters). Arms, head and grippers about 0.6 of critical on their own link
# plus armature.
DEFAULT_KP = {"leg": 10000.0, "leg_left_4": 50000.0, "leg_right_4": 50000.0, "torso": 10000.0,
              "arm": 1000.0, "gripper": 20.0, "head": 300.0}  # [N m/rad]
DEFAULT_KV = {"leg": 200.0, "leg_left_4": 500.0, "leg_right_4": 500.0, "torso": 200.0, "arm": 20.0,
              "gripper": 0.2, "head": 6.0}  # [N m s/rad]


@dataclasses.dataclass(frozen=True)
class ServoGains:
    """Position servo gains: kp [N m/rad], kv [N m s/rad], each a :data:`PerJoint`.

    MuJoCo's <position> actuator: tau = kp (ctrl - q) - kv qdot, clamped to the URDF effort limit.
    """

    kp: PerJoint = dataclasses.field(default_factory=lambda: dict(DEFAULT_KP))
    kv: PerJoint = dataclasses.field(default_factory=lambda: dict(DEFAULT_KV))


@dataclasses.dataclass(frozen=True)
class JointDynamics:
    """Joint armature [kg m^2], viscous damping [N m s/rad] and dry friction [N m], each a :data:`PerJoint`.

    armature None: the SRDF's rotor parameters, rotor inertia x gear ratio^2 = 1e-5 x 100^2 =
    0.1 kg m^2 on the 30 joints it lists, 0 on the two grippers it does not.
    The URDF's own damping and friction (1 N m s/rad and 1 N m on every upper-body joint, 0 on the
    legs) are placeholders, not used: 1 N m of friction would hold the 1 N m gripper still. The
    defaults are a small damping that keeps idle joints from ringing, and no dry friction (which
    would add 32 constraint rows to every step).
    """

    armature: PerJoint | None = None
    damping: PerJoint = 0.1
    frictionloss: PerJoint = 0.0


@dataclasses.dataclass(frozen=True)
class SolverOptions:
    """MuJoCo <option>: timestep [s] and the constraint solver.

    implicitfast integrates the velocity-dependent forces (servo kv, joint damping) implicitly, so
    stiff, well-damped servos are stable at 1 ms, for one factorization per step (it leaves out the
    Coriolis derivatives that full implicit would add). Newton converges in one to three iterations
    on the foot contacts; the caps only matter on impacts. The tolerance is small enough for a still
    stance. Elliptic friction cones keep the tangential contact forces (hence the measured ZMP) free
    of the pyramid's bias.
    """

    timestep: float = 1e-3
    integrator: str = "implicitfast"
    solver: str = "Newton"
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-10
    cone: str = "elliptic"
    islands: bool = False
    """constraint island discovery; off: one kinematic tree on the floor is always one island, and
    finding it costs 1.6 us of a 30 us step"""


def per_joint(value: PerJoint, names: Sequence[str], what: str) -> np.ndarray:
    """Resolve a :data:`PerJoint` into one value per joint of names; what names it in errors."""
    if isinstance(value, Mapping):
        out = []
        for name in names:
            matches = [prefix for prefix in value if name.startswith(prefix)]
            if not matches:
                raise ValueError(f"{what}: no entry of {sorted(value)} is a prefix of joint {name!r}; add one")
            out.append(float(value[max(matches, key=len)]))
        result = np.array(out)
    elif np.ndim(value) == 0:
        result = np.full(len(names), float(value))
    else:
        result = np.asarray(value, dtype=float)
        if result.shape != (len(names),):
            raise ValueError(f"{what} must have one value per joint ({len(names)}), got shape {result.shape}")
    if np.any(~np.isfinite(result)) or np.any(result < 0.0):
        raise ValueError(f"{what} must be finite and >= 0, got {result}")
    return result
