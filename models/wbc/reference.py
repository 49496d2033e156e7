"""A plain numpy + pinocchio implementation of the ``wbc`` kernel: the test and benchmark reference.

The robot's quantities come from pinocchio (``crba`` for M(q), ``nle`` and ``computeGeneralizedGravity``
for the nonlinear effects, ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` and ``jacobianCenterOfMass`` for
J(q), the classical accelerations at ν̇ = 0 for J̇ν), everything else is dense numpy written from the
paper's equations as they stand: A⁻¹ as the joint block of inv(M), S̄_q of eq. 14, N_s of the support,
the null-space projectors N_prev(k) of eq. 33 formed explicitly, Λ by ``inv`` and eq. 38 by ``eigh``.
Nothing is shared with the casadi implementation but the entity's layout (which tasks, which inputs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .controller import DEMAND_DAMPING, Spec
from .dynamics import INTERNAL_LENGTH


@dataclass
class TaskModel:
    position: np.ndarray
    jac_sys: np.ndarray
    jac: np.ndarray
    drift: np.ndarray
    rate: np.ndarray


class NumpyWbc:
    """The reference for one robot model and :class:`~cosot.models.wbc.controller.Spec`."""

    def __init__(self, model, frames: dict, spec: Spec):
        self.model = model
        self.data = model.createData()
        self.frames = frames
        self.spec = spec
        self.nv = model.nv
        self.n = model.nv - 6
        self.ids = {k: model.getFrameId(frames[k]) for k in frames}

    # --- the robot (section II) ---------------------------------------------------------------------

    def dynamics(self, q, v, gravity: float, joint_damping=None):
        """M, h, A⁻¹, u = M⁻¹ h, S̄_q (eq. 1-14); h with the joints' viscous damping."""
        model, data = self.model, self.data
        mass = pin.crba(model, data, q).copy()
        mass = np.triu(mass) + np.triu(mass, 1).T
        h = pin.nle(model, data, q, v).copy() - (1.0 - gravity) * pin.computeGeneralizedGravity(model, data, q)
        if joint_damping is not None:
            h[6:] += np.asarray(joint_damping, float) * v[6:]
        minv = np.linalg.inv(mass)
        sbar = np.vstack([-np.linalg.solve(mass[:6, :6], mass[:6, 6:]), np.eye(self.n)])
        return mass, h, minv[6:, 6:], np.linalg.solve(mass, h), sbar

    def tasks(self, q, v, u, sbar, names) -> dict[str, TaskModel]:
        """Free-floating task models: x, J_sys, J = J_sys S̄, d = J̇ν − J_sys u, ẋ (3 rows; soles 6)."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        out = {}
        for name in names:
            if name == "com":
                jac = pin.jacobianCenterOfMass(model, data, q).copy()
                pin.centerOfMass(model, data, q, v, np.zeros(self.nv))
                x, classical = data.com[0].copy(), data.acom[0].copy()
            else:
                fid = self.ids[name]
                six = name in dict((k, s) for s, k in self.spec.soles)
                jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED).copy()
                acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
                classical = np.concatenate([acc.linear, acc.angular])
                x = data.oMf[fid].translation.copy()
                if not six:
                    jac, classical = jac[:3], classical[:3]
            out[name] = TaskModel(x, jac, jac @ sbar, classical - jac @ u, jac @ v)
        return out

    def support(self, soles: dict[str, TaskModel], active, damping, mass, u, sbar):
        """N_s, and what it changes: J -> J_sys N_s S̄, d -> d + J_sys M⁻¹ J_sᵀ Λ_s (a_s − J̇_s ν + J_s u)."""
        js = np.vstack([a * soles[k].jac_sys for (_, k), a in zip(self.spec.soles, active)])
        classical = np.concatenate([a * (soles[k].drift + soles[k].jac_sys @ u)
                                    for (_, k), a in zip(self.spec.soles, active)])
        acc_ref = np.concatenate([a * (-damping * soles[k].rate) for (_, k), a in zip(self.spec.soles, active)])
        minv = np.linalg.inv(mass)
        gram = js @ minv @ js.T + np.diag(np.repeat([1.0 - a for a in active], 6))
        lam = np.linalg.inv(gram)
        null = np.eye(self.nv) - minv @ js.T @ lam @ js                  # N_s
        corr = lam @ (acc_ref - classical + js @ u)
        return null, minv @ js.T, corr, js, lam, minv

    def supported(self, task: TaskModel, sup, sbar) -> TaskModel:
        if sup is None:
            return task
        null, solved, corr = sup[:3]
        return TaskModel(task.position, task.jac_sys, task.jac_sys @ null @ sbar,
                         task.drift + task.jac_sys @ solved @ corr, task.rate)

    # --- the hierarchy (section III) ----------------------------------------------------------------

    def hierarchy(self, levels, inv_inertia):
        """levels: (J, d, ẍ_ref, active rows, robust, ε); returns per level a dict of every quantity."""
        n = self.n
        null = np.eye(n)
        total = np.zeros(n)
        out = []
        for jac, drift, ref, active, robust, eps in levels:
            act = np.asarray(active, float)
            jac, drift, ref = act[:, None] * jac, act * drift, act * ref
            ext = jac @ null                                              # eq. 30
            lam_inv = ext @ inv_inertia @ ext.T + np.diag(1.0 - act)      # eq. 31
            bias = jac @ inv_inertia @ total
            rec = {"jac": jac, "drift": drift, "extended": ext, "inertia_inv": lam_inv, "null": null.copy()}
            if robust:
                values, vectors = np.linalg.eigh(0.5 * (lam_inv + lam_inv.T))
                keep = values >= eps
                lam = (vectors[:, keep] / values[keep]) @ vectors[:, keep].T  # eq. 38 (Λ when all kept)
                ramp = np.clip((values - eps) / max(eps, 1e-300), 0.0, 1.0)
                weight = ramp * ramp * (3 - 2 * ramp) / np.maximum(values, 1e-300)
                lam_force = (vectors * weight) @ vectors.T                    # ramped between ε and 2ε
                rec["feasibility"] = values.min()
                rec["infeasible"] = float(values.min() < eps)
                rec["eigenvalues"], rec["eigenvectors"] = values, vectors
            else:
                lam = lam_force = np.linalg.inv(lam_inv)
            inverse = inv_inertia @ ext.T @ lam                           # J̄_{k|prev}
            mu_p = -lam_force @ drift
            force = lam_force @ (ref - bias) + mu_p
            torque = ext.T @ force                                        # eq. 36
            rec.update(inertia=lam, inverse=inverse, bias=bias, mu_p=mu_p, force=force, torque=torque)
            out.append(rec)
            total = total + torque
            null = null - inverse @ ext                                   # eq. 33
        return out, null

    def levels(self, q, v, gravity, joint_damping, supports, damping, selection, jlc_ref, active, refs, thresholds,
               low):
        """What :func:`cosot.models.wbc.kernel.levels_function` returns, in the same order."""
        spec = self.spec
        mass, h, inv, u, sbar = self.dynamics(q, v, gravity, joint_damping)
        sole_keys = [k for _, k in spec.soles]
        models = self.tasks(q, v, u, sbar, list(spec.tasks) + sole_keys)
        sup = self.support({k: models[k] for k in sole_keys}, supports, damping, mass, u, sbar) if spec.soles \
            else None
        lv = []
        if spec.jlc:
            sel = np.asarray(selection, float)
            jsys = np.hstack([np.zeros((sel.shape[0], 6)), sel])
            joint = self.supported(TaskModel(sel @ q[7:], jsys, sel, -sel @ u[6:], sel @ v[6:]), sup, sbar)
            lv.append((joint.jac, joint.drift, np.asarray(jlc_ref, float), sel.sum(axis=1), False, 0.0))
        for i, name in enumerate(spec.tasks):
            t = self.supported(models[name], sup, sbar)
            lv.append((t.jac, t.drift, np.asarray(refs[3 * i:3 * i + 3], float), [active[i]] * 3, True,
                       thresholds[i]))
        solved, null = self.hierarchy(lv, inv)
        out = [inv, u]
        for rec in solved:
            out += [rec[k] for k in ("jac", "drift", "extended", "inertia_inv", "inertia", "bias", "mu_p", "torque",
                                     "null", "inverse")]
        out.append(null.T @ low)
        return out, solved

    # --- the whole tick (what the kernel's step computes) ---------------------------------------------

    def control(self, q, v, p: dict, side_prev, goals, goal_vel, goal_acc, active, supports, infeasible_prev=None):
        """tau, feasibility, infeasible, side (per joint), task positions: the kernel's control function,
        with p the entity's parameters by name (numpy arrays)."""
        spec, n = self.spec, self.n
        mass, h, inv, u, sbar = self.dynamics(q, v, float(p["gravity"][0]), p["joint_damping"])
        sole_keys = [k for _, k in spec.soles]
        models = self.tasks(q, v, u, sbar, list(spec.tasks) + sole_keys)
        sup = self.support({k: models[k] for k in sole_keys}, supports, float(p["support_damping"][0]), mass, u,
                           sbar) if spec.soles else None
        tasks = {name: self.supported(models[name], sup, sbar) for name in spec.tasks}
        refs = []
        for i, name in enumerate(spec.tasks):
            t = tasks[name]
            kp, kv, vmax = (float(p[f"{name}_{k}"][0]) for k in ("kp", "kv", "vmax"))
            pull = kp / kv * (goals[i] - t.position)
            nu = min(1.0, vmax / max(np.linalg.norm(pull), 1e-12))
            refs.append(goal_acc[i] - kv * (t.rate - goal_vel[i] - nu * pull))
        qj, qd = q[7:], v[6:]
        joints = self.supported(TaskModel(qj, np.hstack([np.zeros((n, 6)), np.eye(n)]), np.eye(n), -u[6:], qd),
                                sup, sbar)
        kpost, kf = float(p["posture_gain"][0]), float(p["fric_gain"][0])
        push = kpost * (p["posture_ref"] - qj)
        for i, name in enumerate(spec.tasks):
            t = tasks[name]
            gram = t.jac @ inv @ t.jac.T + DEMAND_DAMPING * np.eye(3)
            push = push + active[i] * inv @ t.jac.T @ np.linalg.solve(gram, refs[i] - t.drift)
        rows = list(spec.jlc_joints) if spec.jlc_joints is not None else list(range(n))
        margin, look = float(p["jlc_margin"][0]), float(p["jlc_lookahead"][0])
        upper, lower = p["joint_upper"] - margin, p["joint_lower"] + margin
        jkp, jkv, jvmax = (float(p[k][0]) for k in ("jlc_kp", "jlc_kv", "jlc_vmax"))
        on = float(p["jlc"][0]) > 0.5
        side = np.zeros(n)
        chosen = []
        for j in rows:
            pred = qj[j] + look * qd[j]
            up = on and (pred > upper[j] or (side_prev[j] > 0.5 and push[j] > 0))
            lo = on and not up and (pred < lower[j] or (side_prev[j] < -0.5 and push[j] < 0))
            if up or lo:
                if len(chosen) < spec.jlc_slots:
                    side[j] = 1.0 if up else -1.0
                    target = upper[j] if up else lower[j]
                    des = jkp / jkv * (target - qj[j])
                    nu = min(1.0, jvmax / max(abs(des), 1e-12))
                    chosen.append((j, -jkv * (qd[j] - nu * des)))
        lv = []
        if spec.jlc:
            hold = list(spec.hold_joints)
            sel = np.zeros((len(hold) + spec.jlc_slots, n))
            ref = np.zeros(len(hold) + spec.jlc_slots)
            for s, j in enumerate(hold):
                at = min(max(p["posture_ref"][j], lower[j]), upper[j])      # inside the soft limits
                des = jkp / jkv * (at - qj[j])
                nu = min(1.0, jvmax / max(abs(des), 1e-12))
                sel[s, j], ref[s] = 1.0, -jkv * (qd[j] - nu * des)
            for s, (j, r) in enumerate(chosen):
                sel[len(hold) + s, j], ref[len(hold) + s] = 1.0, r
            jsys = np.hstack([np.zeros((sel.shape[0], 6)), sel])
            joint = self.supported(TaskModel(sel @ qj, jsys, sel, -sel @ u[6:], sel @ qd), sup, sbar)
            lv.append((joint.jac, joint.drift, ref, sel.sum(axis=1), False, 0.0))
        for i, name in enumerate(spec.tasks):
            lv.append((tasks[name].jac, tasks[name].drift, refs[i], [active[i]] * 3, True,
                       float(p[f"{name}_threshold"][0])))
        solved, null = self.hierarchy(lv, inv)
        acc = kpost * (p["posture_ref"] - qj) - kf * qd - float(p["posture_compensation"][0]) * joints.drift
        low = (mass @ (sbar @ acc))[6:]                                    # A acc
        ops = solved[1:] if spec.jlc else solved
        names = (["jlc"] if spec.jlc else []) + list(spec.tasks)
        scaled = sum((rec["torque"] for name, rec in zip(names, solved) if name in spec.torque_scaled), np.zeros(n))
        fixed = sum((rec["torque"] for name, rec in zip(names, solved) if name not in spec.torque_scaled),
                    np.zeros(n)) + null.T @ low
        ratio = float(p["torque_limit"][0])
        scale = 1.0
        if ratio > 0:
            limit = ratio * p["joint_effort"]
            for j in range(n):
                if abs(scaled[j]) > 1e-12:
                    room = max(limit[j], abs(fixed[j])) - np.sign(scaled[j]) * fixed[j]
                    scale = min(scale, min(max(room / abs(scaled[j]), 0.0), 1.0))
        tau = fixed + scale * scaled
        if spec.soles and float(p["internal_forces"][0]) > 0:
            _, _, corr, js, lam, minv = sup
            forces = corr - lam @ js @ minv @ np.r_[np.zeros(6), tau]          # F_s for Γ
            w = js[:, :6].T
            d = np.diag(np.tile([1.0] * 3 + [INTERNAL_LENGTH ** 2] * 3, len(spec.soles)))
            gram = w @ d @ w.T + (1.0 - max(supports)) * np.eye(6)
            kept = d @ w.T @ np.linalg.solve(gram, w @ forces)
            tau = tau + float(p["internal_forces"][0]) * js[:, 6:].T @ (forces - kept)
        feas = np.array([rec["feasibility"] for rec in ops])
        prev = np.zeros(len(ops)) if infeasible_prev is None else infeasible_prev
        eps = [float(p[f"{name}_threshold"][0]) for name in spec.tasks]
        infeasible = np.array([a * float(rec["feasibility"] < e or (pr > 0.5 and rec["feasibility"] < 2 * e))
                               for a, rec, e, pr in zip(active, ops, eps, prev)])
        x = np.concatenate([tasks[name].position for name in spec.tasks])
        return tau, feas, infeasible, side, x, scale

    def step(self, entity, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The kernel's step(t, h, x, u, p) in numpy: the next state."""
        X, U, P = (entity.extra[k] for k in ("state_layout", "input_layout", "parameter_layout"))
        xs, us, ps = X.view(np.asarray(x, float)), U.view(np.asarray(u, float)), P.view(np.asarray(p, float))
        spec = self.spec
        pose, twist = us["base_pose"], us["base_twist"]
        quat = pose[3:7] / np.linalg.norm(pose[3:7])
        rot = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).toRotationMatrix()
        q = np.concatenate([pose[0:3], quat[[1, 2, 3, 0]], us["q"]])
        v = np.concatenate([rot.T @ twist[0:3], rot.T @ twist[3:6], us["v"]])
        started = xs["started"][0] > 0.5
        if started:
            anchor = xs["anchor"]
        else:
            self.tasks(q, v, np.zeros(self.nv), np.zeros((self.nv, self.n)), [t for t in spec.tasks])
            model, data = self.model, self.data
            pin.centerOfMass(model, data, q)
            anchor = np.concatenate([data.com[0] if t == "com" else data.oMf[self.ids[t]].translation
                                     for t in spec.tasks])
        goals = [us[f"{t}_ref"] + ps[f"{t}_relative"][0] * anchor[3 * i:3 * i + 3] for i, t in enumerate(spec.tasks)]
        tau, feas, infeasible, side, xpos, scale = self.control(
            q, v, ps, xs["side"], goals, [us[f"{t}_ref_vel"] for t in spec.tasks],
            [us[f"{t}_ref_acc"] for t in spec.tasks], [us[f"{t}_active"][0] for t in spec.tasks],
            [us[f"{s}_support"][0] for s, _ in spec.soles], xs["infeasible"])
        return X.pack(xs, tau=tau, feasibility=feas, infeasible=infeasible, side=side, torque_scale=[scale], x=xpos,
                      goal=np.concatenate(goals), anchor=anchor, started=[1.0])
