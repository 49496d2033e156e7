"""Talos (PAL Robotics) from example-robot-data as a pinocchio model.

The robot is ``talos_reduced.urdf`` with a free-flyer root joint: 32 actuated
revolute joints (legs 2x6, torso 2, arms 2x7, grippers 2, head 2) plus the
floating base, ``nq = 39``, ``nv = 38``. Every cosot consumer uses this
pinocchio order for joint vectors (shared/DESIGN.md §4).

Configuration convention
------------------------
pinocchio's free flyer stores ``q[0:3]`` = base position in the world [m] and
``q[3:7]`` = base orientation as a unit quaternion **(x, y, z, w)**, then the
32 joint angles [rad]. Its velocity ``v[0:6]`` is the base twist (linear,
angular) expressed in the **base** frame, then the 32 joint rates [rad/s].
cosot ports write a pose as (x, y, z, qw, qx, qy, qz) -- scalar first -- and
a twist in world axes; :func:`base_pose_from_q`, :func:`q_from_base_pose`,
:func:`base_twist_world` and :func:`base_twist_local` convert.

Frames every consumer uses (keys of :data:`FRAMES`, URDF names as values)
-------------------------------------------------------------------------
``left_sole`` / ``right_sole``
    ``left_sole_link`` / ``right_sole_link``: the sole centre on the ground
    plane, 10.7 cm under the ankle, z up when the foot is flat. The SRDF leg
    chains end there; footprints and foot wrenches refer to it.
``left_wrist`` / ``right_wrist``
    ``wrist_left_ft_link`` / ``wrist_right_ft_link``: the wrist force/torque
    sensor, 5.1 cm past the last arm joint, where the wrist wrench is measured.
``left_hand`` / ``right_hand``
    ``gripper_left_base_link`` / ``gripper_right_base_link``: the gripper
    base (palm), the point a human leads the robot by, 9.2 cm past the last
    arm joint (the right one turned 180 deg about its z, as in the URDF). The
    SRDF arm chains end at the tool flange ``wrist_*_ft_tool_link``, 2.9 cm
    closer to the wrist.
``torso``
    ``torso_2_link``: the chest, after both torso joints (the SRDF torso
    chain tip, parent of arms and head).
``base``
    ``base_link``: the waist (pelvis), the link the free flyer moves.
"""

from __future__ import annotations

import functools
import importlib.metadata
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

NQ = 39
"""Configuration size: 7 (free flyer) + 32 joints."""
NV = 38
"""Velocity size: 6 (free flyer) + 32 joints."""
NJ = 32
"""Number of actuated joints."""

GRAVITY = 9.81
"""[m/s2] gravity along -z: pinocchio's default, which the MJCF, the plant and the walking models use."""

SOLE_SIZE = (0.205, 0.122)
"""[m] the soles' length (along the sole x) and width (along y): the SRDF's foot size, the MJCF's box soles,
the support polygon of the walking reports (tests/test_talos_constants.py checks it against the SRDF)."""

WALKING_FEET_Y = 0.085
"""[m] half the distance between the soles of the walking stance (the pattern generator's initial footprints)."""

WALKING_COM_HEIGHT = 0.8767
"""[m] the walking stance's CoM height above the soles: the LIPM height z_c of the pattern generator."""

_HAND_QUAT = tuple(float(v) for v in np.array([0.10711, -0.19428, 0.11038, 0.96881])
                   / np.linalg.norm([0.10711, -0.19428, 0.11038, 0.96881]))
RIGHT_HAND_REST_IN_LEFT_SOLE = (0.11807, -0.52037, 0.78154) + _HAND_QUAT
"""The right gripper (gripper_right_base_link) at half_sitting in the left sole frame: position [m], quaternion
(w, x, y, z) -- the footstep decider's rest pose Rh_r^lf (paper 001 eq. 6); checked against pinocchio by a test."""
RIGHT_HAND_REST_IN_RIGHT_SOLE = (0.11807, -0.35037, 0.78183) + _HAND_QUAT
"""The same in the right sole frame (Rh_r^rf)."""

URDF_NAME = "talos_reduced.urdf"
SRDF_NAME = "talos.srdf"
HALF_SITTING = "half_sitting"
"""Name of the reference configuration in the SRDF."""

ACTUATED_JOINT_NAMES: tuple[str, ...] = (
    "leg_left_1_joint", "leg_left_2_joint", "leg_left_3_joint",
    "leg_left_4_joint", "leg_left_5_joint", "leg_left_6_joint",
    "leg_right_1_joint", "leg_right_2_joint", "leg_right_3_joint",
    "leg_right_4_joint", "leg_right_5_joint", "leg_right_6_joint",
    "torso_1_joint", "torso_2_joint",
    "arm_left_1_joint", "arm_left_2_joint", "arm_left_3_joint",
    "arm_left_4_joint", "arm_left_5_joint", "arm_left_6_joint",
    "arm_left_7_joint", "gripper_left_joint",
    "arm_right_1_joint", "arm_right_2_joint", "arm_right_3_joint",
    "arm_right_4_joint", "arm_right_5_joint", "arm_right_6_joint",
    "arm_right_7_joint", "gripper_right_joint",
    "head_1_joint", "head_2_joint",
)
"""The 32 actuated joints in pinocchio order (index k is q[7 + k], v[6 + k])."""

ROOT_JOINT_NAME = "root_joint"

LEFT_SOLE = "left_sole_link"
RIGHT_SOLE = "right_sole_link"
LEFT_WRIST = "wrist_left_ft_link"
RIGHT_WRIST = "wrist_right_ft_link"
LEFT_HAND = "gripper_left_base_link"
RIGHT_HAND = "gripper_right_base_link"
TORSO = "torso_2_link"
BASE = "base_link"

FRAMES: dict[str, str] = {
    "left_sole": LEFT_SOLE,
    "right_sole": RIGHT_SOLE,
    "left_hand": LEFT_HAND,
    "right_hand": RIGHT_HAND,
    "left_wrist": LEFT_WRIST,
    "right_wrist": RIGHT_WRIST,
    "torso": TORSO,
    "base": BASE,
}
"""Short key -> URDF frame name, in the order generated code lists them."""


class TalosDataNotFound(FileNotFoundError):
    """example-robot-data (Talos URDF/SRDF) is not installed."""


class JointLimits(NamedTuple):
    """Limits of the 32 actuated joints, in :data:`ACTUATED_JOINT_NAMES` order."""

    lower: np.ndarray
    """lower position limit [rad]"""
    upper: np.ndarray
    """upper position limit [rad]"""
    velocity: np.ndarray
    """maximum joint speed [rad/s]"""
    effort: np.ndarray
    """maximum joint torque [N m]"""


_DATA_SUBDIR = Path("cmeel.prefix", "share", "example-robot-data", "robots", "talos_data")


def _candidate_data_dirs() -> list[Path]:
    found: list[Path] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        dist = None
    if dist is not None:
        for rel in dist.files or ():
            if rel.name == URDF_NAME and "talos_data" in rel.parts:
                found.append(Path(dist.locate_file(rel)).parent.parent)
                break
    # Fallback: a cmeel prefix in any site-packages of this interpreter.
    for entry in sys.path:
        if entry:
            found.append(Path(entry) / _DATA_SUBDIR)
    return found


@functools.cache
def data_dir() -> Path:
    """The installed ``talos_data`` folder (holds ``robots/`` and ``srdf/``).

    Nothing is downloaded: the folder comes from the installed
    ``example-robot-data`` distribution (a cmeel wheel).
    """
    candidates = _candidate_data_dirs()
    for folder in candidates:
        if (folder / "robots" / URDF_NAME).is_file() and (folder / "srdf" / SRDF_NAME).is_file():
            return folder.resolve()
    raise TalosDataNotFound(
        f"cannot find {URDF_NAME} and {SRDF_NAME}: the example-robot-data package is not "
        f"installed for {sys.executable}. Install it into this environment "
        "(pip install example-robot-data==6.0.0) and try again."
    )


def urdf_path() -> Path:
    """Path of ``talos_reduced.urdf``."""
    return data_dir() / "robots" / URDF_NAME


def srdf_path() -> Path:
    """Path of ``talos.srdf`` (reference configurations)."""
    return data_dir() / "srdf" / SRDF_NAME


def load_model(rotor_parameters: bool = False):
    """Build a fresh pinocchio model of Talos (free-flyer root); the caller may mutate it.

    Gravity is ``(0, 0, -9.81)`` m/s^2; the SRDF reference configurations
    (``half_sitting``) are loaded into ``model.referenceConfigurations``.

    :param rotor_parameters: also load the SRDF rotor inertias and gear ratios,
        which set ``model.armature`` (reflected rotor inertia, 0.1 kg m^2 on most
        joints) that crba/rnea add to the joint diagonal. The URDF alone has none,
        and neither has :func:`model`.
    """
    import pinocchio as pin

    mdl = pin.buildModelFromUrdf(str(urdf_path()), pin.JointModelFreeFlyer())
    pin.loadReferenceConfigurations(mdl, str(srdf_path()), False)
    if rotor_parameters:
        pin.loadRotorParameters(mdl, str(srdf_path()), False)
    _check_model(mdl)
    return mdl


@functools.cache
def model():
    """The process-wide pinocchio model of Talos, built once. Do not mutate it:
    use :func:`load_model` (or ``pinocchio.Model(model())``) for a private copy."""
    return load_model()


def _check_model(mdl) -> None:
    names = tuple(mdl.names[2:])
    if (mdl.nq, mdl.nv) != (NQ, NV) or names != ACTUATED_JOINT_NAMES:
        raise RuntimeError(
            f"{urdf_path()} does not give the Talos model cosot expects "
            f"(nq={mdl.nq}, nv={mdl.nv}, joints {names}); check the example-robot-data version "
            "(cosot is tested with 6.0.0)."
        )
    for frame in FRAMES.values():
        if not mdl.existFrame(frame):
            raise RuntimeError(f"frame {frame!r} is missing from {urdf_path()}")
    if HALF_SITTING not in mdl.referenceConfigurations:
        raise RuntimeError(f"{srdf_path()} defines no {HALF_SITTING!r} configuration")


def half_sitting() -> np.ndarray:
    """The SRDF ``half_sitting`` configuration, q[39] in pinocchio convention (a copy)."""
    return np.array(model().referenceConfigurations[HALF_SITTING], dtype=float)


def joint_limits() -> JointLimits:
    """Position, velocity and effort limits of the 32 actuated joints (copies)."""
    mdl = model()
    return JointLimits(
        lower=np.array(mdl.lowerPositionLimit[7:], dtype=float),
        upper=np.array(mdl.upperPositionLimit[7:], dtype=float),
        velocity=np.array(mdl.velocityLimit[6:], dtype=float),
        effort=np.array(mdl.effortLimit[6:], dtype=float),
    )


# --- conventions -----------------------------------------------------------

def xyzw_to_wxyz(quat) -> np.ndarray:
    """pinocchio/Eigen quaternion (x, y, z, w) -> cosot (w, x, y, z); works on [..., 4]."""
    quat = np.asarray(quat, dtype=float)
    return quat[..., [3, 0, 1, 2]]


def wxyz_to_xyzw(quat) -> np.ndarray:
    """cosot quaternion (w, x, y, z) -> pinocchio/Eigen (x, y, z, w); works on [..., 4]."""
    quat = np.asarray(quat, dtype=float)
    return quat[..., [1, 2, 3, 0]]


def base_pose_from_q(q) -> np.ndarray:
    """Base pose port (x, y, z [m], qw, qx, qy, qz) from a pinocchio q[39] (or [..., 39])."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 0:3], xyzw_to_wxyz(q[..., 3:7])], axis=-1)


def q_from_base_pose(pose, joints) -> np.ndarray:
    """pinocchio q[39] from a base pose port (x, y, z, qw, qx, qy, qz) and the 32 joint angles [rad]."""
    pose = np.asarray(pose, dtype=float)
    joints = np.asarray(joints, dtype=float)
    if pose.shape[-1] != 7 or joints.shape[-1] != NJ:
        raise ValueError(f"expected a pose[7] and joints[{NJ}], got {pose.shape} and {joints.shape}")
    return np.concatenate([pose[..., 0:3], wxyz_to_xyzw(pose[..., 3:7]), joints], axis=-1)


def _rotation_xyzw(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def base_twist_world(q, v) -> np.ndarray:
    """Base twist port (linear [m/s], angular [rad/s]) in world axes from pinocchio q, v.

    pinocchio's v[0:6] is in the base frame; the port is the same twist of the
    base origin rotated into world axes (pinocchio's LOCAL_WORLD_ALIGNED).
    """
    rot = _rotation_xyzw(np.asarray(q, dtype=float)[3:7])
    v = np.asarray(v, dtype=float)
    return np.concatenate([rot @ v[0:3], rot @ v[3:6]])


def base_twist_local(q, twist_world) -> np.ndarray:
    """Inverse of :func:`base_twist_world`: world-axes base twist -> pinocchio v[0:6]."""
    rot = _rotation_xyzw(np.asarray(q, dtype=float)[3:7])
    twist_world = np.asarray(twist_world, dtype=float)
    return np.concatenate([rot.T @ twist_world[0:3], rot.T @ twist_world[3:6]])
