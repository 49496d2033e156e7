"""The symbolic Talos (casadi SX and its generated C) against pinocchio, the ground truth.

Checks at 100 seeded random states (joints uniform within their limits, a random
unit quaternion, a random base position, Gaussian velocities/accelerations):
placements, LOCAL_WORLD_ALIGNED frame Jacobians, CoM and its Jacobian, CRBA,
RNEA, gravity and nonlinear effects; Jacobians also against central finite
differences on the configuration manifold; the generalized Jacobian of paper 003
(eq. 3, 6, 12-14) by its definitions and by a zero-gravity free-floating
simulation; and the generated C, compiled with gcc, against pinocchio.
"""

from __future__ import annotations

import shutil

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from cosot.models.robot import codegen, symbolic, talos
from cosot.models.robot.tree import UnsupportedJoint

N_SAMPLES = 100
LWA = pin.LOCAL_WORLD_ALIGNED


def random_states(mdl, n: int, seed: int):
    """n (q, v, a): joints uniform in their limits, unit quaternion, base in a 4 m cube."""
    rng = np.random.default_rng(seed)
    lower, upper = mdl.lowerPositionLimit[7:], mdl.upperPositionLimit[7:]
    states = []
    for _ in range(n):
        quat = rng.normal(size=4)
        q = np.concatenate([rng.uniform(-2.0, 2.0, 3), quat / np.linalg.norm(quat), rng.uniform(lower, upper)])
        states.append((q, rng.normal(size=mdl.nv), rng.normal(size=mdl.nv)))
    return states


def as_np(x) -> np.ndarray:
    return np.array(cs.DM(x))


@pytest.fixture(scope="module")
def mdl():
    return talos.model()


@pytest.fixture(scope="module")
def robot():
    return symbolic.talos()


@pytest.fixture(scope="module")
def funcs(robot):
    return robot.functions()


@pytest.fixture(scope="module")
def states(mdl):
    return random_states(mdl, N_SAMPLES, seed=20240531)


@pytest.fixture(scope="module")
def frame_ids(mdl):
    return {key: mdl.getFrameId(name) for key, name in talos.FRAMES.items()}


def full_crba(mdl, data, q) -> np.ndarray:
    upper = pin.crba(mdl, data, q)
    return np.triu(upper) + np.triu(upper, 1).T


# --- the pinocchio model ------------------------------------------------------

def test_talos_model_matches_the_port_conventions(mdl):
    assert (mdl.nq, mdl.nv, mdl.njoints - 2) == (talos.NQ, talos.NV, talos.NJ) == (39, 38, 32)
    assert tuple(mdl.names[2:]) == talos.ACTUATED_JOINT_NAMES
    assert talos.model() is mdl, "the model is built once per process"
    assert talos.load_model() is not mdl
    q0 = talos.half_sitting()
    assert q0.shape == (39,) and np.isclose(np.linalg.norm(q0[3:7]), 1.0)
    limits = talos.joint_limits()
    assert np.all(limits.lower <= q0[7:]) and np.all(q0[7:] <= limits.upper)
    assert np.all(limits.velocity > 0) and np.all(limits.effort > 0)
    assert talos.urdf_path().name == "talos_reduced.urdf" and talos.srdf_path().is_file()


def test_data_dir_error_says_what_to_install(monkeypatch):
    monkeypatch.setattr(talos, "_candidate_data_dirs", lambda: [])
    talos.data_dir.cache_clear()
    try:
        with pytest.raises(talos.TalosDataNotFound, match="pip install example-robot-data"):
            talos.data_dir()
    finally:
        monkeypatch.undo()
        talos.data_dir.cache_clear()
    assert talos.data_dir().is_dir()


def test_quaternion_and_twist_conventions(mdl, states):
    q, v, _ = states[0]
    pose = talos.base_pose_from_q(q)
    assert np.allclose(pose[3:7], [q[6], q[3], q[4], q[5]])   # (w, x, y, z)
    assert np.array_equal(talos.q_from_base_pose(pose, q[7:]), q)
    assert np.allclose(pin.Quaternion(talos.wxyz_to_xyzw(pose[3:7])).matrix(), pin.Quaternion(q[3:7]).matrix())
    data = mdl.createData()
    pin.forwardKinematics(mdl, data, q, v)
    pin.updateFramePlacements(mdl, data)
    twist = pin.getFrameVelocity(mdl, data, mdl.getFrameId(talos.BASE), LWA).vector
    assert np.allclose(talos.base_twist_world(q, v), twist, atol=1e-12)
    assert np.allclose(talos.base_twist_local(q, twist), v[0:6], atol=1e-12)


# --- symbolic against pinocchio -------------------------------------------------

def test_placements_and_jacobians_match_pinocchio(mdl, funcs, states, frame_ids):
    data = mdl.createData()
    kin = funcs["kinematics"]
    err_pos = err_rot = err_jac = 0.0
    for q, _, _ in states:
        out = kin.call({"q": q})
        pin.computeJointJacobians(mdl, data, q)
        pin.updateFramePlacements(mdl, data)
        for key, fid in frame_ids.items():
            err_pos = max(err_pos, np.abs(as_np(out[f"{key}_pos"]).ravel() - data.oMf[fid].translation).max())
            err_rot = max(err_rot, np.abs(as_np(out[f"{key}_rot"]) - data.oMf[fid].rotation).max())
            err_jac = max(err_jac, np.abs(as_np(out[f"{key}_jac"]) - pin.getFrameJacobian(mdl, data, fid, LWA)).max())
    assert max(err_pos, err_rot, err_jac) <= 1e-9, (err_pos, err_rot, err_jac)


def test_fk_and_jacobian_functions_agree_with_kinematics(funcs, states):
    q = states[1][0]
    kin = funcs["kinematics"].call({"q": q})
    for name in ("fk", "frame_jacobians", "com"):
        for out, val in funcs[name].call({"q": q}).items():
            assert np.array_equal(as_np(val), as_np(kin[out])), (name, out)


def test_com_and_its_jacobian_match_pinocchio(mdl, funcs, states):
    data = mdl.createData()
    err_com = err_jac = 0.0
    for q, _, _ in states:
        out = funcs["com"].call({"q": q})
        jcom = pin.jacobianCenterOfMass(mdl, data, q)
        err_com = max(err_com, np.abs(as_np(out["com"]).ravel() - data.com[0]).max())
        err_jac = max(err_jac, np.abs(as_np(out["com_jac"]) - jcom).max())
    assert err_com <= 1e-9 and err_jac <= 1e-9, (err_com, err_jac)


def relative(err: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(err).max() / max(np.abs(ref).max(), 1.0))


def test_crba_rnea_gravity_nle_match_pinocchio(mdl, funcs, states):
    data = mdl.createData()
    worst = dict.fromkeys(("crba", "rnea", "gravity", "nle"), 0.0)
    for q, v, a in states:
        mass = as_np(funcs["crba"](q))
        assert np.array_equal(mass, mass.T)
        ref = full_crba(mdl, data, q)
        worst["crba"] = max(worst["crba"], relative(mass - ref, ref))
        ref = pin.rnea(mdl, data, q, v, a)
        worst["rnea"] = max(worst["rnea"], relative(as_np(funcs["rnea"](q, v, a)).ravel() - ref, ref))
        ref = pin.computeGeneralizedGravity(mdl, data, q)
        worst["gravity"] = max(worst["gravity"], relative(as_np(funcs["gravity"](q)).ravel() - ref, ref))
        ref = pin.nonLinearEffects(mdl, data, q, v)
        worst["nle"] = max(worst["nle"], relative(as_np(funcs["nle"](q, v)).ravel() - ref, ref))
    assert max(worst.values()) <= 1e-8, worst


def test_mass_matrix_does_not_depend_on_the_base_pose(robot):
    # built in the base frame: no trace of q[0:7] in M (the base pose only turns gravity)
    assert not any(cs.depends_on(robot.mass_matrix(), robot.q[k]) for k in range(7))
    assert cs.depends_on(robot.rnea(robot.v, robot.a), robot.q[3:7])


# --- finite differences on the configuration manifold ------------------------------

FD_STEP = 1e-5
# Central differences: truncation h^2/6 |d3 x| ~ 2e-11 (lever arms ~ 1 m) and
# rounding ~ 1e-16 * |x| / h ~ 2e-11 (base positions up to 2 m); 6e-11 is what
# 100 configurations give. 1e-8 keeps a 100x margin while a wrong column is > 1e-3.
FD_TOL = 1e-8


def test_jacobians_match_central_differences_on_the_manifold(mdl, funcs, states):
    fk_many = funcs["fk"].map(2 * mdl.nv)
    com_many = funcs["com"].map(2 * mdl.nv)
    err = 0.0
    for q, _, _ in states:
        steps = np.hstack([FD_STEP * np.eye(mdl.nv), -FD_STEP * np.eye(mdl.nv)])
        qs = np.column_stack([pin.integrate(mdl, q, steps[:, k]) for k in range(2 * mdl.nv)])
        moved = fk_many.call({"q": qs})
        at_q = funcs["kinematics"].call({"q": q})
        for key in talos.FRAMES:
            pos = as_np(moved[f"{key}_pos"])
            rot = as_np(moved[f"{key}_rot"])
            fd = np.zeros((6, mdl.nv))
            for k in range(mdl.nv):
                plus, minus = rot[:, 3 * k:3 * k + 3], rot[:, 3 * (mdl.nv + k):3 * (mdl.nv + k) + 3]
                fd[0:3, k] = (pos[:, k] - pos[:, mdl.nv + k]) / (2 * FD_STEP)
                fd[3:6, k] = pin.log3(plus @ minus.T) / (2 * FD_STEP)   # world-axes angular velocity
            err = max(err, np.abs(fd - as_np(at_q[f"{key}_jac"])).max())
        com = as_np(com_many.call({"q": qs})["com"])
        fd_com = (com[:, :mdl.nv] - com[:, mdl.nv:]) / (2 * FD_STEP)
        err = max(err, np.abs(fd_com - as_np(at_q["com_jac"])).max())
    assert err <= FD_TOL, err


# --- the generalized Jacobian, paper 003 ------------------------------------------------

def floating_blocks(mdl, data, q):
    mass = full_crba(mdl, data, q)
    return mass, mass[:6, :6], mass[:6, 6:], mass[6:, 6:]


def test_selection_bar_follows_eq_3_6_14(mdl, funcs, states):
    data = mdl.createData()
    for q, _, _ in states[:20]:
        out = funcs["generalized_jacobian"].call({"q": q})
        sbar = as_np(out["Sbar"])
        mass, a_bb, a_br, a_rr = floating_blocks(mdl, data, q)
        assert np.array_equal(sbar[6:], np.eye(32))
        # eq. 14: the upper block is -A_bb^-1 A_br
        assert np.allclose(sbar[:6], -np.linalg.solve(a_bb, a_br), rtol=0, atol=1e-9)
        # eq. 3: S̄_q = A_sys^-1 S_q^T A, A = (S_q A_sys^-1 S_q^T)^-1 ...
        s_q = np.hstack([np.zeros((32, 6)), np.eye(32)])
        inv_sys = np.linalg.inv(mass)
        a_joint = np.linalg.inv(s_q @ inv_sys @ s_q.T)
        assert np.allclose(inv_sys @ s_q.T @ a_joint, sbar, rtol=0, atol=1e-7)
        # ... whose A is the Schur complement of A_bb (eq. 6), = S̄_q^T A_sys S̄_q (eq. 4)
        schur = a_rr - a_br.T @ np.linalg.solve(a_bb, a_br)
        assert np.allclose(a_joint, schur, rtol=0, atol=1e-8 * np.abs(schur).max())
        assert np.allclose(sbar.T @ mass @ sbar, schur, rtol=0, atol=1e-8 * np.abs(schur).max())


def test_generalized_jacobian_is_eq_13(mdl, funcs, states, frame_ids):
    data = mdl.createData()
    err = 0.0
    for q, _, _ in states:
        out = funcs["generalized_jacobian"].call({"q": q})
        _, a_bb, a_br, _ = floating_blocks(mdl, data, q)
        pin.computeJointJacobians(mdl, data, q)
        pin.updateFramePlacements(mdl, data)
        for key, fid in frame_ids.items():
            jac = pin.getFrameJacobian(mdl, data, fid, LWA)
            jbar = jac[:, 6:] - jac[:, :6] @ np.linalg.solve(a_bb, a_br)    # eq. 13
            err = max(err, np.abs(as_np(out[f"{key}_gjac"]) - jbar).max())
    assert err <= 1e-9, err


def test_with_zero_momentum_task_velocity_is_jbar_times_joint_rates(mdl, funcs, states, frame_ids):
    """Eq. 12 with a zero constant and eq. 13-14: pick any joint rates, let the base
    move so the spatial momentum is zero; every frame then moves at J̄ q̇."""
    data = mdl.createData()
    for q, v, _ in states[:20]:
        out = funcs["generalized_jacobian"].call({"q": q})
        joint_rates = v[6:]
        v_sys = as_np(out["Sbar"]) @ joint_rates
        assert np.array_equal(v_sys[6:], joint_rates)
        momentum = pin.computeCentroidalMomentum(mdl, data, q, v_sys).vector
        assert np.abs(momentum).max() <= 1e-9
        pin.forwardKinematics(mdl, data, q, v_sys)
        pin.updateFramePlacements(mdl, data)
        for key, fid in frame_ids.items():
            twist = pin.getFrameVelocity(mdl, data, fid, LWA).vector
            assert np.allclose(twist, as_np(out[f"{key}_gjac"]) @ joint_rates, rtol=0, atol=1e-9), key
        # the centre of mass of a robot with no momentum does not move
        assert np.abs(pin.jacobianCenterOfMass(mdl, data, q) @ v_sys).max() <= 1e-10


def test_free_floating_motion_in_zero_gravity_keeps_to_jbar(mdl, funcs, states, frame_ids):
    """Simulate the free-floating robot (pinocchio's ABA, joint servos, unactuated
    base, zero gravity) from zero momentum: at every instant the base velocity must be
    S̄_q's and the hands' twists J̄ q̇ (paper 003, eq. 11-14; the setting of Fig. 2-5)."""
    space = pin.Model(mdl)
    space.gravity = pin.Motion.Zero()
    data = space.createData()
    q0 = talos.half_sitting()
    gjac = funcs["generalized_jacobian"]
    # joint servos at 10 rad/s tracking 0.3 rad sinusoids (stiffness scaled by each joint's inertia)
    inertia = np.diag(full_crba(space, data, q0))[6:]
    stiffness, damping = 100.0 * inertia, 20.0 * inertia
    phase = np.arange(32)

    def accel(q, v, t):
        q_ref = q0[7:] + 0.3 * np.sin(2 * np.pi * t + phase)
        tau = np.concatenate([np.zeros(6), stiffness * (q_ref - q[7:]) - damping * v[6:]])
        return pin.aba(space, data, q, v, tau)

    q = q0.copy()
    v = np.zeros(38)   # at rest: zero momentum
    dt, worst_base, worst_task, worst_drift, peak_rate, peak_momentum = 2.5e-4, 0.0, 0.0, 0.0, 0.0, 0.0
    for step in range(1000):   # RK4 on the manifold, 0.25 s
        t = step * dt
        k1v, k1a = v, accel(q, v, t)
        q2, v2 = pin.integrate(space, q, 0.5 * dt * k1v), v + 0.5 * dt * k1a
        k2v, k2a = v2, accel(q2, v2, t + 0.5 * dt)
        q3, v3 = pin.integrate(space, q, 0.5 * dt * k2v), v + 0.5 * dt * k2a
        k3v, k3a = v3, accel(q3, v3, t + 0.5 * dt)
        q4, v4 = pin.integrate(space, q, dt * k3v), v + dt * k3a
        k4v, k4a = v4, accel(q4, v4, t + dt)
        q = pin.integrate(space, q, dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))
        v = v + dt / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        peak_rate = max(peak_rate, np.abs(v[6:]).max())
        out = gjac.call({"q": q})
        mass = full_crba(space, data, q)
        momentum = mass[:6] @ v     # base-frame spatial momentum, zero but for the integrator's drift
        worst_drift = max(worst_drift, np.abs(momentum).max())
        peak_momentum = max(peak_momentum, np.abs(mass[:6, 6:] @ v[6:]).max())   # the joints' share
        # eq. 12: A_bb v_b + A_br q̇ = h, so v_b = S̄_top q̇ + A_bb^-1 h exactly
        base = as_np(out["Sbar"])[:6] @ v[6:] + np.linalg.solve(mass[:6, :6], momentum)
        worst_base = max(worst_base, np.abs(base - v[:6]).max())
        pin.forwardKinematics(space, data, q, v)
        pin.updateFramePlacements(space, data)
        for key in ("left_hand", "right_hand", "left_sole"):
            twist = pin.getFrameVelocity(space, data, frame_ids[key], LWA).vector
            worst_task = max(worst_task, np.abs(twist - as_np(out[f"{key}_gjac"]) @ v[6:]).max())
    assert peak_rate > 0.5, "the joints must really move for the test to mean anything"
    # RK4 at 0.25 ms keeps the momentum at zero to ~6e-9 of the joints' own share (the
    # exact dynamics conserve it); that drift alone moves the hands by J_b A_bb^-1 h
    # ~ 4e-9 m/s off J̄ q̇, and it is accounted for exactly in the base check
    assert worst_drift <= 5e-8 * peak_momentum, (worst_drift, peak_momentum)
    assert worst_base <= 1e-12 and worst_task <= 5e-8, (worst_base, worst_task)


# --- generic models, joint types, armature -------------------------------------

def small_arm(root_free: bool):
    """Three links: RZ, an unaligned revolute, RY, with a tool frame; optionally floating."""
    mdl = pin.Model()
    parent = 0
    if root_free:
        parent = mdl.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
        mdl.appendBodyToJoint(parent, pin.Inertia.FromBox(3.0, 0.3, 0.2, 0.1), pin.SE3.Identity())
    rng = np.random.default_rng(11)
    for k, joint in enumerate((pin.JointModelRZ(), pin.JointModelRevoluteUnaligned(0.3, -0.5, 0.8),
                               pin.JointModelRY())):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.2)
        parent = mdl.addJoint(parent, joint, placement, f"j{k}")
        spread = rng.normal(size=(3, 3))
        body = pin.Inertia(rng.uniform(0.5, 2.0), rng.normal(size=3) * 0.1, spread @ spread.T * 0.01 + 0.01 * np.eye(3))
        mdl.appendBodyToJoint(parent, body, pin.SE3.Identity())
    mdl.addFrame(pin.Frame("tool", parent, 0, pin.SE3(pin.exp3(rng.normal(size=3)), np.ones(3) * 0.1),
                           pin.FrameType.OP_FRAME))
    mdl.armature[mdl.nv - 3:] = [0.05, 0.1, 0.2]
    return mdl


@pytest.mark.parametrize("root_free", [False, True])
def test_small_models_match_pinocchio(root_free):
    mdl = small_arm(root_free)
    data = mdl.createData()
    rob = symbolic.SymbolicRobot(mdl, ["tool"], prefix="arm")
    fs = rob.functions()
    assert ("generalized_jacobian" in fs) == root_free
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, mdl.nq)
        if root_free:
            q[3:7] /= np.linalg.norm(q[3:7])
        v, a = rng.normal(size=mdl.nv), rng.normal(size=mdl.nv)
        pin.computeJointJacobians(mdl, data, q)
        pin.updateFramePlacements(mdl, data)
        fid = mdl.getFrameId("tool")
        kin = fs["kinematics"].call({"q": q})
        assert np.allclose(as_np(kin["tool_pos"]).ravel(), data.oMf[fid].translation, atol=1e-12)
        assert np.allclose(as_np(kin["tool_jac"]), pin.getFrameJacobian(mdl, data, fid, LWA), atol=1e-12)
        assert np.allclose(as_np(kin["com_jac"]), pin.jacobianCenterOfMass(mdl, data, q), atol=1e-12)
        assert np.allclose(as_np(fs["crba"](q)), full_crba(mdl, data, q), atol=1e-12)
        assert np.allclose(as_np(fs["rnea"](q, v, a)).ravel(), pin.rnea(mdl, data, q, v, a), atol=1e-11)


def test_gravity_can_be_overridden(mdl, states):
    space = pin.Model(mdl)
    space.gravity = pin.Motion.Zero()
    data = space.createData()
    rob = symbolic.SymbolicRobot(mdl, [], prefix="talos_space", gravity=[0.0, 0.0, 0.0])
    assert np.array_equal(as_np(rob.gravity_function()(states[0][0])), np.zeros((38, 1)))
    q, v, _ = states[0]
    ref = pin.nonLinearEffects(space, data, q, v)
    assert relative(as_np(rob.nle_function()(q, v)).ravel() - ref, ref) <= 1e-12


def test_armature_from_the_srdf_rotor_parameters_enters_crba_and_rnea(states):
    mdl = talos.load_model(rotor_parameters=True)
    assert mdl.armature.max() > 0 and talos.model().armature.max() == 0
    data = mdl.createData()
    rob = symbolic.SymbolicRobot(mdl, {"torso": talos.TORSO}, prefix="talos_rotor")
    crba, rnea = rob.crba_function(), rob.rnea_function()
    for q, v, a in states[:10]:
        ref = full_crba(mdl, data, q)
        assert relative(as_np(crba(q)) - ref, ref) <= 1e-12
        ref = pin.rnea(mdl, data, q, v, a)
        assert relative(as_np(rnea(q, v, a)).ravel() - ref, ref) <= 1e-12


def test_unsupported_joints_are_rejected_with_a_clear_error():
    mdl = pin.Model()
    joint = mdl.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slider")
    mdl.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    with pytest.raises(UnsupportedJoint, match="'slider' is a JointModelPX"):
        symbolic.SymbolicRobot(mdl, [], prefix="bad")


def test_unknown_frames_and_bad_names_are_rejected(mdl):
    with pytest.raises(ValueError, match="not in the pinocchio model"):
        symbolic.SymbolicRobot(mdl, ["no_such_link"], prefix="talos")
    with pytest.raises(ValueError, match="C identifier"):
        symbolic.SymbolicRobot(mdl, [], prefix="talos-2")


# --- generated C -------------------------------------------------------------------

@pytest.fixture(scope="module")
def compiled(funcs, tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is needed to compile the generated C")
    folder = tmp_path_factory.mktemp("talos_c")
    generated = codegen.generate_c(funcs, folder, "talos_robot")
    lib = codegen.compile_shared(generated, folder / "libtalos_robot.so", flags=("-O2",))
    return generated, lib


def test_generated_c_matches_pinocchio(mdl, funcs, compiled, states, frame_ids):
    generated, lib = compiled
    assert set(generated.functions) == {f.name() for f in funcs.values()}
    ext = {name: cs.external(f.name(), str(lib.path)) for name, f in funcs.items()}
    data = mdl.createData()
    worst = dict.fromkeys(("placement", "jacobian", "com", "crba", "rnea", "gravity", "nle", "gjac"), 0.0)
    for q, v, a in states[:25]:
        kin = ext["kinematics"].call({"q": q})
        pin.computeJointJacobians(mdl, data, q)
        pin.updateFramePlacements(mdl, data)
        for key, fid in frame_ids.items():
            worst["placement"] = max(worst["placement"],
                                     np.abs(as_np(kin[f"{key}_pos"]).ravel() - data.oMf[fid].translation).max(),
                                     np.abs(as_np(kin[f"{key}_rot"]) - data.oMf[fid].rotation).max())
            worst["jacobian"] = max(worst["jacobian"], np.abs(
                as_np(kin[f"{key}_jac"]) - pin.getFrameJacobian(mdl, data, fid, LWA)).max())
        worst["com"] = max(worst["com"], np.abs(as_np(kin["com_jac"]) - pin.jacobianCenterOfMass(mdl, data, q)).max(),
                           np.abs(as_np(kin["com"]).ravel() - data.com[0]).max())
        ref = full_crba(mdl, data, q)
        worst["crba"] = max(worst["crba"], relative(as_np(ext["crba"](q)) - ref, ref))
        ref = pin.rnea(mdl, data, q, v, a)
        worst["rnea"] = max(worst["rnea"], relative(as_np(ext["rnea"](q, v, a)).ravel() - ref, ref))
        ref = pin.computeGeneralizedGravity(mdl, data, q)
        worst["gravity"] = max(worst["gravity"], relative(as_np(ext["gravity"](q)).ravel() - ref, ref))
        ref = pin.nonLinearEffects(mdl, data, q, v)
        worst["nle"] = max(worst["nle"], relative(as_np(ext["nle"](q, v)).ravel() - ref, ref))
        mass = full_crba(mdl, data, q)
        pin.computeJointJacobians(mdl, data, q)
        gj = ext["generalized_jacobian"].call({"q": q})
        for key, fid in frame_ids.items():
            jac = pin.getFrameJacobian(mdl, data, fid, LWA)
            jbar = jac[:, 6:] - jac[:, :6] @ np.linalg.solve(mass[:6, :6], mass[:6, 6:])
            worst["gjac"] = max(worst["gjac"], np.abs(as_np(gj[f"{key}_gjac"]) - jbar).max())
        for name in ("fk", "frame_jacobians", "com"):
            for out, val in ext[name].call({"q": q}).items():
                assert np.array_equal(as_np(val), as_np(kin[out])), (name, out)
    tolerances = {"crba": 1e-8, "rnea": 1e-8, "gravity": 1e-8, "nle": 1e-8}
    for key, err in worst.items():
        assert err <= tolerances.get(key, 1e-9), (key, err)


def test_generation_is_deterministic_and_rewrites_only_changes(funcs, compiled, tmp_path):
    generated, _ = compiled
    again = codegen.generate_c(funcs, tmp_path, "talos_robot")
    assert again.source.read_bytes() == generated.source.read_bytes()
    assert again.header.read_bytes() == generated.header.read_bytes()
    stamp = again.source.stat().st_mtime_ns
    codegen.generate_c(funcs, tmp_path, "talos_robot")
    assert again.source.stat().st_mtime_ns == stamp
    assert sorted(p.name for p in tmp_path.iterdir()) == ["talos_robot.c", "talos_robot.h"]
    header = generated.header.read_text()
    for name in generated.functions:
        assert f"int {name}(const casadi_real** arg" in header


def test_generation_refuses_the_source_tree(funcs):
    from pathlib import Path

    source_tree = Path(symbolic.__file__).resolve().parent
    with pytest.raises(ValueError, match="source tree"):
        codegen.generate_c([funcs["com"]], source_tree / "generated", "talos_com")
    assert not (source_tree / "generated").exists()
