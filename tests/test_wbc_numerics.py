"""The wbc's math (paper 003 eq. 13-40) in casadi against a numpy + pinocchio reference, at seeded random
configurations.

pinocchio gives M(q) (crba, with the plant's rotor armature), J(q) (LOCAL_WORLD_ALIGNED frame Jacobians,
the CoM Jacobian), the nonlinear effects (nle) and the classical accelerations at zero acceleration;
numpy forms everything else explicitly (inv(M), S̄_q, N_s, the projectors of eq. 33, eigh for eq. 38):
``cosot.models.wbc.reference``. Tolerance 1e-9 relative to each quantity's own size: the two agree to
about 1e-14, and a wrong sign, index or missing term moves them by 1e-3 or more.
"""

from __future__ import annotations

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from cosot.models.sot.reference import random_configurations
from cosot.models.wbc import controller as ctl
from cosot.models.wbc import hierarchy as hi
from cosot.models.wbc import kernel as K
from cosot.models.wbc.reference import NumpyWbc

TOL = 1e-9
N_CONFIGS = 4


@pytest.fixture(scope="module")
def setup():
    data = K.talos_data()
    spec = K.talos_spec(data)
    fns = K.control_function(data, spec, "t")
    return data, spec, fns, NumpyWbc(data.model, data.frames, spec)


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float).reshape(np.shape(a))
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def _cases(spec, seed):
    """(supports, gravity) variants and random arguments of the levels function."""
    rng = np.random.default_rng(seed)
    nt, nh = len(spec.tasks), len(spec.hold_joints)
    ns = nh + spec.jlc_slots
    for k, q in enumerate(random_configurations(K.talos_data().model, N_CONFIGS, seed=seed)):
        supports, gravity = [((0.0, 0.0), 0.0), ((1.0, 0.0), 1.0), ((1.0, 1.0), 1.0), ((0.0, 1.0), 0.0)][k % 4]
        n = q.size - 7
        sel = np.zeros((ns, n))
        for s, j in enumerate(spec.hold_joints):
            sel[s, j] = 1.0
        for s, j in enumerate(rng.choice(spec.jlc_joints, 2, replace=False)):
            sel[nh + s, j] = 1.0
        yield dict(q=q, v=rng.normal(scale=0.5, size=n + 6), gravity=gravity,
                   joint_damping=rng.uniform(0.0, 1.0, size=n), supports=list(supports),
                   damping=2.0, selection=sel, jlc_ref=rng.normal(size=ns), active=np.ones(nt),
                   refs=rng.normal(size=3 * nt), thresholds=np.full(nt, 1e-6), low=rng.normal(size=n))


def test_free_floating_dynamics_equal_pinocchio(setup):
    """A⁻¹ (joint block of M⁻¹, eq. 3-6), u = M⁻¹ h, S̄_q (eq. 14), a hand's generalized Jacobian
    J = J_sys S̄_q (eq. 13) and drift J̇ν − J_sys u, with and without gravity."""
    data, spec, fns, ref = setup
    rob = K._robot(data, ctl.Spec(tasks=("left_hand", "com"), soles=()), "d")
    g = cs.SX.sym("g")
    dyn = K.Dynamics(rob, g, data.model.gravity.linear)
    hand, com = dyn.frame_task("left_hand"), dyn.com_task()
    f = cs.Function("f", [rob.q, rob.v, g], [dyn.inv_inertia, dyn.drift_solve, dyn.sbar, hand.jac, hand.drift,
                                             com.jac, com.drift])
    rng = np.random.default_rng(11)
    for q in random_configurations(data.model, N_CONFIGS, seed=12):
        v = rng.normal(size=data.model.nv)
        for gravity in (0.0, 1.0):
            inv, u, sbar, jac, drift, cjac, cdrift = [np.array(o) for o in f(q, v, gravity)]
            mass, h, inv_r, u_r, sbar_r = ref.dynamics(q, v, gravity)
            tasks = ref.tasks(q, v, u_r, sbar_r, ["left_hand", "com"])
            assert _rel(inv, inv_r) < TOL and _rel(u, u_r) < TOL and _rel(sbar, sbar_r) < TOL
            assert _rel(jac, tasks["left_hand"].jac) < TOL and _rel(drift, tasks["left_hand"].drift) < TOL
            assert _rel(cdrift, tasks["com"].drift) < TOL
            # free floating: the CoM does not move with the joints (eq. 12 with zero momentum)
            assert np.abs(cjac).max() < 1e-12


def test_hierarchy_equals_the_numpy_reference(setup):
    """Per level: J_k, d_k, J_{k|prev} (eq. 30), Λ⁻¹ and Λ (eq. 31), ẍ_{k|bias} and μ + p (eq. 34-36),
    Γ_{k|prev} (eq. 36), N_prev(k) and J̄_{k|prev} (eq. 33), and N_Kᵀ of a lowest-level torque; free
    floating, one sole and both soles in support, with and without gravity."""
    data, spec, fns, ref = setup
    for args in _cases(spec, 21):
        ours = [np.array(o) for o in fns.levels(*args.values())]
        theirs, _ = ref.levels(*args.values())
        names = ["A^-1", "u"] + [f"{lv}.{k}" for lv in ["jlc", *spec.tasks] for k in K.LEVEL_OUTPUTS] + ["N^T low"]
        errors = {name: _rel(a, b) for name, a, b in zip(names, ours, theirs)}
        assert max(errors.values()) < TOL, {k: e for k, e in errors.items() if e >= TOL}


def test_robust_law_of_eq_38(setup):
    """A threshold between a level's eigenvalues: Λ̃ = U_r Σ_r⁻¹ U_rᵀ (eq. 38) and the infeasible flag, equal
    to numpy's eigh, and the level still controls its feasible directions: U_rᵀ ẍ = U_rᵀ ẍ_ref."""
    data, spec, fns, ref = setup
    args = next(_cases(spec, 31))
    _, solved = ref.levels(*args.values())
    values = solved[2]["eigenvalues"]                        # the left hand (level 3: JLC, CoM, left hand)
    args["thresholds"] = np.array([1e-6, np.sqrt(values[0] * values[1]), 1e-6])
    ours = [np.array(o) for o in fns.levels(*args.values())]
    theirs, solved = ref.levels(*args.values())
    per = len(K.LEVEL_OUTPUTS)
    lam = ours[2 + 2 * per + K.LEVEL_OUTPUTS.index("inertia")]
    assert _rel(lam, theirs[2 + 2 * per + K.LEVEL_OUTPUTS.index("inertia")]) < TOL
    assert np.linalg.matrix_rank(lam, tol=1e-9 * np.abs(lam).max()) == 2
    assert solved[2]["infeasible"] == 1.0
    assert max(_rel(a, b) for a, b in zip(ours, theirs)) < TOL


def test_jacobi_eigendecomposition():
    """The unrolled Jacobi of eq. 37 against numpy's eigh: random SPD, repeated and zero eigenvalues."""
    a = cs.SX.sym("a", 3, 3)
    values, vectors = hi.jacobi_eigh(0.5 * (a + a.T))
    f = cs.Function("eig", [a], [cs.vertcat(*values), vectors])
    rng = np.random.default_rng(5)
    mats = [np.eye(3), np.diag([2.0, 2.0, 1e-9]), np.zeros((3, 3))]
    for _ in range(20):
        b = rng.normal(size=(3, 3))
        mats.append(b @ b.T * 10.0 ** rng.uniform(-4, 2))
    for m in mats:
        w, v = (np.array(o) for o in f(m))
        w = w.ravel()
        assert np.allclose(np.sort(w), np.linalg.eigvalsh(m), rtol=0, atol=1e-12 * max(1, np.abs(m).max()))
        assert np.allclose(v @ np.diag(w) @ v.T, m, atol=1e-12 * max(1, np.abs(m).max()))
        assert np.allclose(v.T @ v, np.eye(3), atol=1e-12)


def _constrained_accelerations(data, args, tau, soles):
    """ν̇ and the soles' reaction from the KKT system of the supported robot, solved by numpy from pinocchio's
    M, nle and J (independent of both implementations): [M −J_sᵀ; J_s 0] (ν̇, F) = (S_qᵀτ − h, a_s − J̇_s ν)."""
    model = data.model
    d = model.createData()
    q, v = args["q"], args["v"]
    mass = pin.crba(model, d, q).copy()
    mass = np.triu(mass) + np.triu(mass, 1).T
    h = pin.nle(model, d, q, v) - (1.0 - args["gravity"]) * pin.computeGeneralizedGravity(model, d, q)
    h[6:] += args["joint_damping"] * v[6:]
    pin.forwardKinematics(model, d, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, d, q)
    pin.updateFramePlacements(model, d)
    rows, rhs = [], []
    for (_, key), on in zip(soles, args["supports"]):
        if on:
            fid = model.getFrameId(data.frames[key])
            jac = pin.getFrameJacobian(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
            acc = pin.getFrameClassicalAcceleration(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
            rows.append(jac)
            rhs.append(-args["damping"] * (jac @ v) - np.concatenate([acc.linear, acc.angular]))
    nv, k = model.nv, 6 * len(rows)
    kkt = np.zeros((nv + k, nv + k))
    kkt[:nv, :nv] = mass
    force = np.concatenate([np.zeros(6), tau]) - h
    if rows:
        js = np.vstack(rows)
        kkt[:nv, nv:], kkt[nv:, :nv] = -js.T, js
        force = np.concatenate([force, np.concatenate(rhs)])
    return np.linalg.solve(kkt, force)[:nv]


def ref_free_fall(args) -> np.ndarray:
    """The CoM acceleration of a floating robot: gravity's, whatever the torques."""
    return K.talos_data().model.gravity.linear * args["gravity"]


def test_dynamic_consistency_in_the_model(setup):
    """Torques of a lower level give no acceleration to a higher level's task (eq. 32): J_i A⁻¹ Γ_{k|prev} = 0
    for i < k, and J_i A⁻¹ N_Kᵀ Γ_low = 0 for every level; and with the whole torque the robot (its KKT
    dynamics with the soles' constraint, from pinocchio) gives every feasible level ẍ_k = ẍ_ref(k)."""
    data, spec, fns, ref = setup
    model = data.model
    for args in _cases(spec, 41):
        out = [np.array(o) for o in fns.levels(*args.values())]
        inv = out[0]
        per = len(K.LEVEL_OUTPUTS)
        levels = [{k: out[2 + i * per + j] for j, k in enumerate(K.LEVEL_OUTPUTS)} for i in range(1 + len(spec.tasks))]
        low = out[-1].ravel()
        for i, hi_level in enumerate(levels):
            jac = hi_level["jac"]
            own = np.abs(jac @ inv @ levels[i]["torque"]).max()
            for lo_level in levels[i + 1:]:
                assert np.abs(jac @ inv @ lo_level["torque"]).max() <= TOL * max(own, 1.0)
            assert np.abs(jac @ inv @ low).max() <= TOL * max(np.abs(jac @ inv @ args["low"]).max(), 1.0)
        tau = sum(lv["torque"].ravel() for lv in levels) + low
        acc = _constrained_accelerations(data, args, tau, spec.soles)
        d = model.createData()
        pin.forwardKinematics(model, d, args["q"], args["v"], acc)
        pin.updateFramePlacements(model, d)
        refs = [args["jlc_ref"]] + [args["refs"][3 * i:3 * i + 3] for i in range(len(spec.tasks))]
        sel = args["selection"]
        achieved = [sel @ acc[6:]]
        for name in spec.tasks:
            if name == "com":
                pin.centerOfMass(model, d, args["q"], args["v"], acc)
                achieved.append(d.acom[0].copy())
            else:
                fid = model.getFrameId(data.frames[name])
                achieved.append(pin.getFrameClassicalAcceleration(model, d, fid, pin.LOCAL_WORLD_ALIGNED).linear)
        active_slots = sel.sum(axis=1)
        assert _rel(active_slots * achieved[0], active_slots * refs[0]) < TOL
        _, solved = ref.levels(*args.values())
        checked = 0
        for name, a, r, rec in zip(spec.tasks, achieved[1:], refs[1:], solved[1:]):
            if rec["infeasible"]:   # the CoM of a floating robot: J = J_sys S̄ = 0 (eq. 12), it cannot move
                assert name == "com" and not any(args["supports"]) and np.abs(a - ref_free_fall(args)).max() < TOL
                continue
            assert _rel(a, r) < TOL, (name, a, r)
            checked += 1
        assert checked >= 2


def test_the_tick_equals_the_numpy_reference():
    """The kernel's step (state conversion, references of eq. 44-45, S_violating with its hold and release,
    the hierarchy, FRIC) against the reference's, over ticks with moving inputs: free floating (JLC, both
    hands, FRIC) with relative goals and a narrow threshold, so that joints enter S_violating and eq. 38
    applies."""
    from cosot.models.robot import talos

    data = K.talos_data()
    spec = K.talos_spec(data, tasks=("left_hand", "right_hand"), soles=())
    ent = K.build_entity(data, spec, "s")
    ref = NumpyWbc(data.model, data.frames, spec)
    U, X = ent.extra["input_layout"], ent.extra["state_layout"]
    p = ent.vector("parameters", left_hand_relative=1.0, right_hand_threshold=0.03, gravity=0.0,
                   posture_gain=10.0, posture_compensation=1.0)
    x = np.array(ent.kernel.init(p)).ravel()
    rng = np.random.default_rng(7)
    seen_sides, seen_infeasible = set(), 0.0
    for k, q in enumerate(random_configurations(data.model, 8, seed=8, spread=0.4)):
        u = ent.vector("inputs")
        view = U.view(u)
        view["base_pose"][:] = talos.base_pose_from_q(q)
        view["q"][:] = q[7:]
        view["v"][:] = rng.normal(scale=0.5, size=q.size - 7)
        view["base_twist"][:] = rng.normal(scale=0.2, size=6)
        view["left_hand_ref"][:] = rng.normal(scale=0.1, size=3)
        view["right_hand_ref"][:] = q[:3] + rng.normal(scale=0.3, size=3)
        view["right_hand_ref_vel"][:] = rng.normal(size=3)
        view["right_hand_active"][:] = float(k != 3)
        ours = np.array(ent.kernel.step(0.0, 0.001, x, u, p)).ravel()
        theirs = ref.step(ent, x, u, p)
        for name in X.slices:
            assert _rel(X.view(ours)[name], X.view(theirs)[name]) < TOL, name
        seen_sides |= set(np.flatnonzero(X.view(ours)["side"]))
        seen_infeasible = max(seen_infeasible, X.view(ours)["infeasible"].max())
        x = ours
    assert len(seen_sides) >= 3 and seen_infeasible == 1.0   # the logic was exercised, not skipped


def test_the_standing_tick_equals_the_numpy_reference():
    """The registered spec's tick (both soles, CoM, both hands) with gravity, the torque limit and the internal
    wrench removed, against the reference's: the hands' share (torque_scale) is whole at some ticks and cut
    at others, part-way at one at least; the removal changes the torque, except on one sole."""
    from cosot.models.robot import talos

    data = K.talos_data()
    spec = K.talos_spec(data)
    ent = K.build_entity(data, spec, "st")
    ref = NumpyWbc(data.model, data.frames, spec)
    U, X = ent.extra["input_layout"], ent.extra["state_layout"]
    base = dict(left_hand_relative=1.0, right_hand_relative=1.0, com_relative=1.0, posture_gain=100.0,
                fric_gain=20.0, posture_compensation=1.0, support_damping=5.0, torque_limit=8.0)
    p = ent.vector("parameters", internal_forces=1.0, **base)
    p_off = ent.vector("parameters", internal_forces=0.0, **base)
    x = np.array(ent.kernel.init(p)).ravel()
    assert X.view(x)["torque_scale"][0] == 1.0                     # before the first tick: nothing cut
    rng = np.random.default_rng(21)
    scales, moved = [], 0.0
    for k, q in enumerate(random_configurations(data.model, 6, seed=22, spread=0.3)):
        u = ent.vector("inputs")
        view = U.view(u)
        view["base_pose"][:] = talos.base_pose_from_q(q)
        view["q"][:] = q[7:]
        view["v"][:] = rng.normal(scale=0.3, size=q.size - 7)
        view["base_twist"][:] = rng.normal(scale=0.1, size=6)
        view["left_hand_ref"][:] = rng.normal(scale=0.3 * (k % 3), size=3)
        view["right_hand_ref"][:] = rng.normal(scale=0.1, size=3)
        view["left_foot_support"][:] = 1.0
        view["right_foot_support"][:] = float(k != 2)               # one tick on one sole: nothing internal
        ours = np.array(ent.kernel.step(0.0, 0.001, x, u, p)).ravel()
        theirs = ref.step(ent, x, u, p)
        for name in X.slices:
            assert _rel(X.view(ours)[name], X.view(theirs)[name]) < TOL, name
        off = np.array(ent.kernel.step(0.0, 0.001, x, u, p_off)).ravel()
        change = np.abs(X.view(ours)["tau"] - X.view(off)["tau"]).max()
        if k == 2:
            assert change < 1e-9
        moved = max(moved, change)
        scales.append(float(X.view(ours)["torque_scale"][0]))
        x = ours
    assert any(0.0 < sc < 0.99 for sc in scales) and max(scales) == 1.0 and moved > 1e-3


def test_removing_the_internal_wrench_changes_only_the_internal_wrench():
    """With both soles held (pinocchio's constrained forward dynamics, its own KKT solve), the torque of
    ``internal_torque`` gives the same accelerations, the same net wrench on the base, and sole wrenches of
    least Σ|f|² + |m|²/ℓ² (ℓ = INTERNAL_LENGTH) among those with that net wrench."""
    from cosot.models.wbc.dynamics import INTERNAL_LENGTH, contact_forces, internal_torque

    data = K.talos_data()
    spec = K.talos_spec(data, tasks=("com",))
    rob = K._robot(data, spec, "i")
    dyn = K.Dynamics(rob, cs.SX(1.0), data.model.gravity.linear)
    on = [cs.SX(1.0), cs.SX(1.0)]
    model = ctl.build_model(dyn, spec, on, cs.SX(0.0))
    tau = cs.SX.sym("tau", dyn.n)
    forces = contact_forces(model.support, dyn, tau)
    f = cs.Function("f", [rob.q, rob.v, tau], [forces, internal_torque(model.support, forces, on)])
    pm, pd = data.model, data.model.createData()
    frames = [pm.getFrameId(data.frames[key]) for _, key in spec.soles]
    rng = np.random.default_rng(5)
    weight = np.tile([1.0] * 3 + [INTERNAL_LENGTH ** 2] * 3, 2)
    for q in random_configurations(pm, 3, seed=6, spread=0.3):
        v = rng.normal(scale=0.3, size=pm.nv)
        t0 = rng.normal(scale=20.0, size=dyn.n)
        f0, dt = (np.array(o).ravel() for o in f(q, v, t0))
        pin.computeJointJacobians(pm, pd, q)
        pin.forwardKinematics(pm, pd, q, v, np.zeros(pm.nv))
        pin.updateFramePlacements(pm, pd)
        js = np.vstack([pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED) for fid in frames])
        drift = np.concatenate([np.r_[a.linear, a.angular] for a in
                                (pin.getFrameClassicalAcceleration(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)
                                 for fid in frames)])

        def solve(torque):
            acc = pin.forwardDynamics(pm, pd, q, v, np.r_[np.zeros(6), torque], js, drift, 0.0)
            return acc.copy(), pd.lambda_c.copy()

        a0, l0 = solve(t0)
        a1, l1 = solve(t0 + dt)
        assert _rel(l0, f0) < 1e-8                       # F_s of the model = pinocchio's contact wrench
        assert _rel(a1, a0) < 1e-8                       # the same motion
        w = js[:, :6].T
        assert _rel(w @ l1, w @ l0) < 1e-8               # the same net wrench on the base
        # least weighted norm: l1 is orthogonal (in 1/weight) to every internal wrench (the null space of W)
        _, sv, vt = np.linalg.svd(w)
        internal = vt[np.sum(sv > 1e-9 * sv[0]):].T
        assert np.abs(internal.T @ (l1 / weight)).max() < 1e-8 * max(1.0, np.abs(l1).max())
        assert np.abs(internal.T @ (l0 / weight)).max() > 1e-3     # and l0 was not
