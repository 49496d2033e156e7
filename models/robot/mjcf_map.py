"""Pinocchio (q, v) <-> MuJoCo (qpos, qvel) for the Talos MJCF of :mod:`.mjcf`.

The generated model lists its bodies in pinocchio's joint order, so the 32 hinge joints sit at the
same indices in both: q[7 + k] = qpos[7 + k] and v[6 + k] = qvel[6 + k] for the k-th actuated joint of
talos.ACTUATED_JOINT_NAMES, and actuator k drives that joint. :class:`JointMap` holds these index
arrays, read from joint names so a test (or the C plant) can check them on any compiled model.

What differs is the floating base:
- quaternion: pinocchio q[3:7] = (x, y, z, w); MuJoCo qpos[3:7] = (w, x, y, z);
- velocity: pinocchio v[0:3] is the base origin's linear velocity in the base frame, MuJoCo
  qvel[0:3] the same velocity in world axes; both give the angular velocity in the base frame
  (v[3:6] = qvel[3:6]). Hence qvel = T(q) v with T = blockdiag(R_base, I_3, I_32) (:func:`velocity_map`);
  generalized forces map the other way, tau_pin = T^T tau_mj, and M_pin = T^T M_mj T.
"""

from __future__ import annotations

import dataclasses
import functools

import mujoco
import numpy as np

from . import talos

FREE_NQ, FREE_NV = 7, 6


@dataclasses.dataclass(frozen=True)
class JointMap:
    """Index arrays for the 32 actuated joints, in pinocchio order (talos.ACTUATED_JOINT_NAMES).

    For joint k: q[q_index[k]] = qpos[qpos_index[k]], v[v_index[k]] = qvel[qvel_index[k]], and
    ctrl[actuator_index[k]] commands it.
    """

    joint_names: tuple[str, ...]
    q_index: np.ndarray
    v_index: np.ndarray
    qpos_index: np.ndarray
    qvel_index: np.ndarray
    actuator_index: np.ndarray

    @classmethod
    def from_mujoco(cls, mj_model: mujoco.MjModel, joint_names=talos.ACTUATED_JOINT_NAMES) -> JointMap:
        """Read the map off a compiled model by joint and actuator names (actuator name = joint name)."""
        qpos, qvel, act = [], [], []
        for name in joint_names:
            jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            aid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if jid < 0 or aid < 0:
                raise KeyError(f"the MuJoCo model has no joint and actuator named {name!r}")
            if mj_model.actuator_trnid[aid, 0] != jid:
                raise ValueError(f"actuator {name!r} does not drive joint {name!r}")
            qpos.append(mj_model.jnt_qposadr[jid])
            qvel.append(mj_model.jnt_dofadr[jid])
            act.append(aid)
        n = len(joint_names)
        return cls(
            tuple(joint_names),
            FREE_NQ + np.arange(n),
            FREE_NV + np.arange(n),
            np.array(qpos),
            np.array(qvel),
            np.array(act),
        )


@functools.cache
def talos_joint_map() -> JointMap:
    """The map of every model :func:`.mjcf.build_mjcf` writes: identity on the joints."""
    n = len(talos.ACTUATED_JOINT_NAMES)
    joints = np.arange(n)
    return JointMap(
        talos.ACTUATED_JOINT_NAMES, FREE_NQ + joints, FREE_NV + joints, FREE_NQ + joints, FREE_NV + joints, joints
    )


def mujoco_from_pinocchio_q(q_pin, joint_map: JointMap | None = None) -> np.ndarray:
    """MuJoCo qpos[39] from a pinocchio q[39]: base position [m], quaternion reordered, joints [rad]."""
    jm = joint_map or talos_joint_map()
    q_pin = _vector(q_pin, FREE_NQ + len(jm.joint_names), "q_pin")
    qpos = np.empty_like(q_pin)
    qpos[0:3] = q_pin[0:3]
    qpos[3:7] = q_pin[[6, 3, 4, 5]]  # (x, y, z, w) -> (w, x, y, z)
    qpos[jm.qpos_index] = q_pin[jm.q_index]
    return qpos


def pinocchio_from_mujoco_q(qpos, joint_map: JointMap | None = None) -> np.ndarray:
    """Pinocchio q[39] from a MuJoCo qpos[39] (inverse of :func:`mujoco_from_pinocchio_q`)."""
    jm = joint_map or talos_joint_map()
    qpos = _vector(qpos, FREE_NQ + len(jm.joint_names), "qpos")
    q_pin = np.empty_like(qpos)
    q_pin[0:3] = qpos[0:3]
    q_pin[3:7] = qpos[[4, 5, 6, 3]]  # (w, x, y, z) -> (x, y, z, w)
    q_pin[jm.q_index] = qpos[jm.qpos_index]
    return q_pin


def velocity_map(q_pin, joint_map: JointMap | None = None) -> np.ndarray:
    """T (38 x 38) with qvel = T @ v_pin at configuration q_pin; T is orthogonal (T^-1 = T^T)."""
    jm = joint_map or talos_joint_map()
    q_pin = _vector(q_pin, FREE_NQ + len(jm.joint_names), "q_pin")
    nv = FREE_NV + len(jm.joint_names)
    t = np.zeros((nv, nv))
    t[0:3, 0:3] = _rotation_xyzw(q_pin[3:7])
    t[3:6, 3:6] = np.eye(3)
    t[jm.qvel_index, jm.v_index] = 1.0
    return t


def mujoco_from_pinocchio_v(q_pin, v_pin, joint_map: JointMap | None = None) -> np.ndarray:
    """MuJoCo qvel[38] from pinocchio v[38] at q_pin: base linear velocity rotated to world axes."""
    t = velocity_map(q_pin, joint_map)
    return t @ _vector(v_pin, t.shape[0], "v_pin")


def pinocchio_from_mujoco_v(qpos, qvel, joint_map: JointMap | None = None) -> np.ndarray:
    """Pinocchio v[38] from MuJoCo qpos, qvel (inverse of :func:`mujoco_from_pinocchio_v`)."""
    t = velocity_map(pinocchio_from_mujoco_q(qpos, joint_map), joint_map)
    return t.T @ _vector(qvel, t.shape[0], "qvel")


def pinocchio_from_mujoco_a(qpos, qvel, qacc, joint_map: JointMap | None = None) -> np.ndarray:
    """Pinocchio's acceleration a = dv/dt [m/s^2, rad/s^2] from MuJoCo's qpos, qvel, qacc.

    v[0:3] = R^T qvel[0:3] turns with the base, so a[0:3] = R^T qacc[0:3] - omega x v[0:3].
    """
    t = velocity_map(pinocchio_from_mujoco_q(qpos, joint_map), joint_map)
    a = t.T @ _vector(qacc, t.shape[0], "qacc")
    v = t.T @ _vector(qvel, t.shape[0], "qvel")
    a[0:3] -= np.cross(v[3:6], v[0:3])
    return a


def _rotation_xyzw(quat: np.ndarray) -> np.ndarray:
    rot = np.empty(9)
    wxyz = quat[[3, 0, 1, 2]]
    mujoco.mju_quat2Mat(rot, wxyz / np.linalg.norm(wxyz))
    return rot.reshape(3, 3)


def _vector(x, size: int, what: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (size,):
        raise ValueError(f"{what} must be a vector of {size} reals, got shape {x.shape}")
    return x
