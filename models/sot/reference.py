"""A plain numpy + pinocchio implementation of the ``sot`` kernel: the test and benchmark reference.

The features are computed from pinocchio's own kinematics (forward kinematics,
``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)``, ``centerOfMass``,
``jacobianCenterOfMass``, ``log3``, ``Jlog3``, ``integrate``, ``crba``) and the
hierarchy by :mod:`cosot.models.sot.reference_hierarchy` (explicit projectors).
Nothing here is shared with the casadi implementation except the stack
description (which tasks, features and sources).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import reference_hierarchy as rh
from .features import (ComFeature, JointLimitsFeature, PoseFeature, PostureFeature, RelativePoseFeature,
                       WaistFeature)
from .stack import StackOfTasks


def random_configurations(model, n: int, seed: int, spread: float = 0.15, tilt: float = 0.3,
                          around: np.ndarray | None = None) -> list[np.ndarray]:
    """n seeded configurations [nq] near ``around`` (default: the model's half_sitting):
    joints perturbed by N(0, spread^2) [rad] and kept 2 % of their range inside the limits,
    the base moved by N(0, 0.05^2) [m] and turned by a rotation vector of norm <= tilt [rad]."""
    rng = np.random.default_rng(seed)
    q0 = np.array(model.referenceConfigurations["half_sitting"] if around is None else around, float)
    lower, upper = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    pad = 0.02 * (upper - lower)
    out = []
    for _ in range(n):
        q = q0.copy()
        q[7:] = np.clip(q0[7:] + rng.normal(scale=spread, size=model.nv - 6), lower + pad, upper - pad)
        q[0:3] += rng.normal(scale=0.05, size=3)
        axis = rng.normal(size=3)
        rot = pin.exp3(axis / np.linalg.norm(axis) * rng.uniform(0, tilt)) @ pin.Quaternion(q0[6], *q0[3:6]).matrix()
        quat = pin.Quaternion(rot)
        q[3:7] = [quat.x, quat.y, quat.z, quat.w]
        out.append(q)
    return out


def rotation_wxyz(quat) -> np.ndarray:
    w, x, y, z = np.asarray(quat, float) / np.linalg.norm(quat)
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


@dataclass
class NumpyTask:
    error: np.ndarray
    jacobian: np.ndarray
    rate: np.ndarray


class PinocchioFeatures:
    """Every feature kind of :mod:`cosot.models.sot.features`, computed with pinocchio.

    :param model: the pinocchio model the SymbolicRobot was built from.
    :param frames: the SymbolicRobot's frames {key: pinocchio frame name}.
    """

    def __init__(self, model, frames: dict[str, str]):
        self.model = model
        self.data = model.createData()
        self.frame_ids = {key: model.getFrameId(name) for key, name in frames.items()}

    def kinematics(self, q: np.ndarray) -> None:
        """Joint Jacobians and frame placements at q [nq]; call before :meth:`feature`."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def _frame(self, key: str):
        fid = self.frame_ids[key]
        placement = self.data.oMf[fid]
        jac = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        return placement.translation.copy(), placement.rotation.copy(), jac

    # --- features -------------------------------------------------------------------

    def feature(self, feature, q, reference, velocity=None):
        """(e, J, feed-forward) of one feature at q, the kinematics already computed, mask applied."""
        e, jac, ff = self._feature_full(feature, q, np.asarray(reference, float),
                                        None if velocity is None else np.asarray(velocity, float))
        rows = list(feature.mask)
        return e[rows], jac[rows], ff[rows]

    def _feature_full(self, f, q, ref, vel):
        nv = self.model.nv
        if isinstance(f, PoseFeature):
            pos, rot, jac = self._frame(f.frame)
            err_rot = rot @ rotation_wxyz(ref[3:7]).T
            e_rot = pin.log3(err_rot)
            left_inv = pin.Jlog3(err_rot).T      # J_l^-1(e) = J_r^-1(e)^T, pinocchio's Jlog3 = J_r^-1
            e = np.concatenate([pos - ref[0:3], e_rot])
            jac = np.vstack([jac[0:3], left_inv @ jac[3:6]])
            ff = np.zeros(6) if vel is None else np.concatenate([vel[0:3], pin.Jlog3(err_rot) @ vel[3:6]])
            return e, jac, ff
        if isinstance(f, RelativePoseFeature):
            pa, ra, ja = self._frame(f.frame)
            pb, rb, jb = self._frame(f.reference_frame)
            rel = pin.SE3(rb, pb).actInv(pin.SE3(ra, pa))
            err_rot = rel.rotation @ rotation_wxyz(ref[3:7]).T
            d = pa - pb
            lin = rb.T @ (ja[0:3] - jb[0:3] + pin.skew(d) @ jb[3:6])
            ang = pin.Jlog3(err_rot).T @ rb.T @ (ja[3:6] - jb[3:6])
            return (np.concatenate([rel.translation - ref[0:3], pin.log3(err_rot)]), np.vstack([lin, ang]),
                    np.zeros(6))
        if isinstance(f, ComFeature):
            com = pin.centerOfMass(self.model, self.data, q)
            jcom = pin.jacobianCenterOfMass(self.model, self.data, q)
            return com - ref, jcom, np.zeros(3) if vel is None else vel
        if isinstance(f, WaistFeature):
            pos, rot, jac = self._frame(f.frame)
            zb = rot[:, 2]
            w = jac[3:6]
            e = np.array([pos[2] - ref[0], -zb[1], zb[0]])
            jrows = np.vstack([jac[2], zb[2] * w[0] - zb[0] * w[2], zb[2] * w[1] - zb[1] * w[2]])
            ff = np.zeros(3) if vel is None else np.array([vel[0], 0.0, 0.0])
            return e, jrows, ff
        if isinstance(f, PostureFeature):
            idx = self._joint_indices(f.rows)
            jac = np.zeros((len(idx), nv))
            jac[np.arange(len(idx)), [self.model.joints[j].idx_v for j in idx]] = 1.0
            value = np.array([q[self.model.joints[j].idx_q] for j in idx])
            return value - ref, jac, np.zeros(len(idx)) if vel is None else vel
        if isinstance(f, JointLimitsFeature):
            idx = self._joint_indices(f.rows)
            n = len(idx)
            lo, hi = ref[:n], ref[n:]
            e, jac = np.zeros(n), np.zeros((n, nv))
            for k, j in enumerate(idx):
                qk = q[self.model.joints[j].idx_q]
                span = hi[k] - lo[k]
                pen = qk - min(max(qk, lo[k] + f.margin * span), hi[k] - f.margin * span)
                x = abs(pen) / (f.width * span)
                xc = min(x, 1.0)
                sig = xc * xc * (3 - 2 * xc)
                dsig = 6 * xc * (1 - xc) if x < 1 else 0.0
                e[k] = pen * sig
                jac[k, self.model.joints[j].idx_v] = sig + x * dsig
            return e, jac, np.zeros(n)
        raise TypeError(f"no numpy reference for the {f.kind} feature")

    def _joint_indices(self, names):
        return [self.model.getJointId(n) for n in names]


class NumpyStack(PinocchioFeatures):
    """The stack of a :class:`StackOfTasks`, evaluated with pinocchio and numpy."""

    def __init__(self, stack: StackOfTasks, model):
        super().__init__(model, stack.robot.frames)
        self.stack = stack

    def tasks(self, q, values: dict, gains) -> list[NumpyTask]:
        """Each task's e, J and de*/dt at q [nq] (values: source name -> value)."""
        self.kinematics(q)
        out = []
        for st, gain in zip(self.stack.tasks, gains):
            parts = [self.feature(f, q, values[b.reference.name],
                                  None if b.velocity is None else values[b.velocity.name])
                     for f, b in zip(st.task.features, st.bindings)]
            e = np.concatenate([p[0] for p in parts])
            jac = np.vstack([p[1] for p in parts])
            ff = np.concatenate([p[2] for p in parts])
            out.append(NumpyTask(e, jac, -gain * e + ff))
        return out

    def control(self, q, values: dict, gains, active, damping: float, projector_damping: float,
                task_damping: dict | None = None):
        """(dq [nv], tasks) at the configuration q [nq]; task_damping: task name -> its own mu."""
        tasks = self.tasks(q, values, gains)
        inertia = pin.crba(self.model, self.data, q) if self.stack.uses_inertia else None
        if inertia is not None:
            inertia = np.triu(inertia) + np.triu(inertia, 1).T
        task_damping = task_damping or {}
        levels = [rh.NumpyLevel(t.jacobian, t.rate, bool(a > 0.5), st.task.weighting,
                                st.task.selection(self.stack.robot), task_damping.get(st.task.name))
                  for t, st, a in zip(tasks, self.stack.tasks, active)]
        return rh.solve(levels, damping, projector_damping, inertia), tasks

    def step(self, entity, x, u, p, h: float) -> np.ndarray:
        """The kernel's step, written with pinocchio.integrate (see :mod:`cosot.models.sot.kernel`)."""
        X, U, P = (entity.extra[k] for k in ("state_layout", "input_layout", "parameter_layout"))
        xs, us, ps = X.view(np.asarray(x, float)), U.view(np.asarray(u, float)), P.view(np.asarray(p, float))
        base_open = ps["base_open_loop"][0] > 0.5
        measured = ps["close_loop"][0] > 0.5 or (xs["started"][0] < 0.5 and not base_open)
        joints = us["q"] if measured else xs["q_cmd"]
        base = xs["base_cmd"] if base_open else us["base_pose"]
        quat = base[3:7] / np.linalg.norm(base[3:7])
        q = np.concatenate([base[0:3], quat[[1, 2, 3, 0]], joints])
        values = {s.name: (us[s.name] if s.name in us else ps[s.name])
                  for kind in ("input", "parameter") for s in self.stack.sources(kind)}
        names = self.stack.task_names
        gains = [ps[f"{n}_gain"][0] for n in names]
        active = [us[f"{n}_active"][0] for n in names]
        own = {n: ps[f"{n}_damping"][0] for n in self.stack.damped_tasks}
        dq, tasks = self.control(q, values, gains, active, ps["damping"][0], ps["projector_damping"][0], own)
        if ps["scale_to_velocity_limits"][0] > 0.5:
            dq = dq / max(1.0, float(np.max(np.abs(dq[6:]) / ps["velocity_limits"])))
        q_next = pin.integrate(self.model, q, dq * h)
        joints_next = q_next[7:]
        if ps["clamp_joint_limits"][0] > 0.5:
            joints_next = np.clip(joints_next, ps["joint_lower"], ps["joint_upper"])
        base_next = np.concatenate([q_next[0:3], q_next[[6, 3, 4, 5]]])
        error = np.concatenate([t.error for t in tasks])
        norms = np.array([np.linalg.norm(t.error) for t in tasks])
        return X.pack(xs, base_cmd=base_next, q_cmd=joints_next, dq=dq, task_errors=norms, error=error,
                      started=np.ones(1))
