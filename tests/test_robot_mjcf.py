"""The MuJoCo view of Talos (models/robot/mjcf.py) against pinocchio, the reference."""

from __future__ import annotations

import shutil

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cosot.models.robot import mjcf, talos
from cosot.models.robot.mjcf import (
    FT_SENSORS,
    HUMAN_HANDS,
    SITE_FRAMES,
    JointMap,
    build_mjcf,
    mujoco_from_pinocchio_q,
    mujoco_from_pinocchio_v,
    pinocchio_from_mujoco_q,
    pinocchio_from_mujoco_v,
    velocity_map,
)

SEED = 20240611


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    return build_mjcf(tmp_path_factory.mktemp("talos_position")).parent


@pytest.fixture(scope="module")
def mj_model(model_dir):
    return mujoco.MjModel.from_xml_path(str(model_dir / mjcf.MODEL_FILE))


@pytest.fixture(scope="module")
def pin_model():
    return talos.model()  # URDF only: no armature, as crba is compared without it


def random_configurations(model: pin.Model, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Joints uniform within their limits; base anywhere in a 2 m cube, any orientation."""
    configurations = []
    for _ in range(count):
        q = np.empty(model.nq)
        q[0:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(model.lowerPositionLimit[7:], model.upperPositionLimit[7:])
        configurations.append(q)
    return configurations


def full_mass_matrix(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    dense = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, dense)
    return dense


def constraint_jacobian(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    if d.efc_J.size == d.nefc * m.nv:
        return d.efc_J.reshape(d.nefc, m.nv).copy()
    dense = np.zeros((d.nefc, m.nv))
    mujoco.mju_sparse2dense(dense, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind)
    return dense


def test_kinematics_com_and_inertia_agree_with_pinocchio(mj_model, pin_model):
    m, d = mj_model, mujoco.MjData(mj_model)
    pd = pin_model.createData()
    root = m.body("base_link").id
    worst = {"position": 0.0, "orientation": 0.0, "com": 0.0, "mass_matrix": 0.0}
    for q in random_configurations(pin_model, 100, np.random.default_rng(SEED)):
        d.qpos[:] = mujoco_from_pinocchio_q(q)
        mujoco.mj_forward(m, d)
        pin.framesForwardKinematics(pin_model, pd, q)
        for site, frame in SITE_FRAMES.items():
            pose = pd.oMf[pin_model.getFrameId(frame)]
            worst["position"] = max(worst["position"], np.abs(d.site(site).xpos - pose.translation).max())
            worst["orientation"] = max(worst["orientation"],
                                       np.abs(d.site(site).xmat.reshape(3, 3) - pose.rotation).max())
        com = pin.centerOfMass(pin_model, pd, q)
        worst["com"] = max(worst["com"], np.abs(d.subtree_com[root] - com).max())

        m_pin = pin.crba(pin_model, pd, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        m_mj = full_mass_matrix(m, d) - np.diag(m.dof_armature)
        t = velocity_map(q)  # qvel = T v, so M_pin = T^T M_mj T
        worst["mass_matrix"] = max(worst["mass_matrix"], np.abs(t.T @ m_mj @ t - m_pin).max() / np.abs(m_pin).max())
    print("worst pinocchio/MuJoCo differences over 100 configurations:", worst)
    assert worst["position"] < 1e-6 and worst["orientation"] < 1e-6 and worst["com"] < 1e-6, worst
    assert worst["mass_matrix"] < 1e-9, worst

    robot_mass = sum(m.body_mass[b] for b in range(m.nbody) if m.body_rootid[b] == root)
    assert abs(robot_mass - pin.computeTotalMass(pin_model)) <= 1e-9 * pin.computeTotalMass(pin_model)
    assert np.all(m.body_mass[[m.body(b).id for b in HUMAN_HANDS.values()]] == 0.0)


def test_armature_is_the_srdf_rotor_inertia(mj_model):
    names = talos.ACTUATED_JOINT_NAMES
    armature = np.array([mj_model.dof_armature[mj_model.joint(n).dofadr[0]] for n in names])
    expected = np.array([0.0 if n.startswith("gripper") else 1e-5 * 100.0**2 for n in names])
    np.testing.assert_allclose(armature, expected, rtol=1e-12)


def test_joint_order_limits_and_actuators_follow_pinocchio(mj_model, pin_model):
    m = mj_model
    assert (m.nq, m.nv, m.nu) == (talos.NQ, talos.NV, talos.NJ)
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.joint(0).name == talos.ROOT_JOINT_NAME
    read = JointMap.from_mujoco(m)
    default = mjcf.talos_joint_map()
    for field in ("q_index", "v_index", "qpos_index", "qvel_index", "actuator_index"):
        np.testing.assert_array_equal(getattr(read, field), getattr(default, field), err_msg=field)
    for k, name in enumerate(talos.ACTUATED_JOINT_NAMES):
        jid = m.actuator_trnid[k, 0]
        assert m.joint(jid).name == name == pin_model.names[2 + k]
        assert m.jnt_limited[jid]
        np.testing.assert_array_equal(
            m.jnt_range[jid], [pin_model.lowerPositionLimit[7 + k], pin_model.upperPositionLimit[7 + k]])
        np.testing.assert_array_equal(m.actuator_ctrlrange[k], m.jnt_range[jid])  # position servos
        np.testing.assert_array_equal(m.actuator_forcerange[k], [-pin_model.effortLimit[6 + k],
                                                                 pin_model.effortLimit[6 + k]])


def test_configuration_and_velocity_maps_round_trip(mj_model, pin_model):
    m, d = mj_model, mujoco.MjData(mj_model)
    rng = np.random.default_rng(SEED + 1)
    for q in random_configurations(pin_model, 20, rng):
        qpos = mujoco_from_pinocchio_q(q)
        np.testing.assert_array_equal(qpos[3:7], q[[6, 3, 4, 5]])
        np.testing.assert_array_equal(pinocchio_from_mujoco_q(qpos), q)
        v = rng.normal(size=pin_model.nv)
        qvel = mujoco_from_pinocchio_v(q, v)
        np.testing.assert_allclose(pinocchio_from_mujoco_v(qpos, qvel), v, atol=1e-14)

        # the same motion seen by both: velocity of the left hand and the kinetic energy
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        pd = pin_model.createData()
        pin.forwardKinematics(pin_model, pd, q, v)
        pin.updateFramePlacements(pin_model, pd)
        frame = pin_model.getFrameId(SITE_FRAMES["left_hand"])
        twist = pin.getFrameVelocity(pin_model, pd, frame, pin.LOCAL_WORLD_ALIGNED)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, m.site("left_hand").id)
        np.testing.assert_allclose(jp @ qvel, twist.linear, atol=1e-9)
        np.testing.assert_allclose(jr @ qvel, twist.angular, atol=1e-9)
        m_mj = full_mass_matrix(m, d) - np.diag(m.dof_armature)
        energy = pin.computeKineticEnergy(pin_model, pd, q, v)
        assert 0.5 * qvel @ m_mj @ qvel == pytest.approx(energy, rel=1e-9)

    # actuator k commands pinocchio joint k: a servo target on one joint moves that joint only
    jm = JointMap.from_mujoco(m)
    d.qpos[:] = mujoco_from_pinocchio_q(talos.half_sitting())
    d.qvel[:] = 0.0
    k = talos.ACTUATED_JOINT_NAMES.index("arm_left_4_joint")
    d.ctrl[:] = d.qpos[jm.qpos_index]
    d.ctrl[jm.actuator_index[k]] -= 0.2
    mujoco.mj_forward(m, d)
    moved = np.abs(d.qfrc_actuator[jm.qvel_index]) > 1.0
    assert moved.tolist() == [name == "arm_left_4_joint" for name in talos.ACTUATED_JOINT_NAMES]

    with pytest.raises(ValueError, match="39"):
        mujoco_from_pinocchio_q(np.zeros(38))


def test_only_the_soles_touch_anything_at_half_sitting(mj_model):
    m, d = mj_model, mujoco.MjData(mj_model)
    mujoco.mj_resetDataKeyframe(m, d, m.key("half_sitting").id)
    mujoco.mj_forward(m, d)
    pairs = {tuple(sorted((m.geom(c.geom1).name, m.geom(c.geom2).name))) for c in d.contact[: d.ncon]}
    assert pairs == {("floor", "left_sole"), ("floor", "right_sole")}


def test_standing_at_half_sitting_with_position_servos(mj_model):
    m, d = mj_model, mujoco.MjData(mj_model)
    mujoco.mj_resetDataKeyframe(m, d, m.key("half_sitting").id)
    np.testing.assert_array_equal(d.ctrl, d.qpos[7:])
    height0 = d.qpos[2]
    soles = {m.geom("left_sole").id, m.geom("right_sole").id}
    floor = m.geom("floor").id
    worst_drop = 0.0
    for step in range(int(round(2.0 / m.opt.timestep))):
        mujoco.mj_step(m, d)
        worst_drop = max(worst_drop, abs(d.qpos[2] - height0))
        if step % 10 == 9:
            touching = {c.geom1 if c.geom2 == floor else c.geom2 for c in d.contact[: d.ncon]
                        if floor in (c.geom1, c.geom2)}
            assert touching == soles, f"at t = {d.time:.3f} s the floor touches {touching}"
    assert worst_drop < 0.02
    assert np.abs(d.qvel).max() < 1e-2  # settled

    # ankle sensors: MuJoCo reports the force the robot applies to the sole body, i.e. minus the
    # ground reaction (plus the 0.01 kg sole plate); together they carry the robot's weight
    total = np.zeros(3)
    for side in ("left", "right"):
        rot = d.site(f"{side}_ankle_ft").xmat.reshape(3, 3)
        total += rot @ d.sensor(f"{side}_ankle_force").data
    weight = (mujoco.mj_getTotalmass(m) - 0.02) * 9.81
    np.testing.assert_allclose(-total, [0.0, 0.0, weight], atol=0.01 * weight)


def test_hand_weld_is_the_requested_spring(tmp_path):
    stiffness, damping, radius = 800.0, 40.0, 0.1
    path = build_mjcf(tmp_path, gravity=False, ground=False, hand_coupling=(stiffness, damping),
                      hand_coupling_radius=radius)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    assert not np.any(m.opt.gravity) and "floor" not in [m.geom(g).name for g in range(m.ngeom)]
    weld = m.equality("human_hand_left_weld").id
    site = m.site("left_hand").id

    def weld_wrench() -> np.ndarray:
        """The weld's pull on the robot, as a wrench (world axes) at the hand site."""
        mujoco.mj_forward(m, d)
        rows = [i for i in range(d.nefc) if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
                and d.efc_id[i] == weld]
        generalized = constraint_jacobian(m, d)[rows].T @ d.efc_force[rows]
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, site)
        return np.linalg.lstsq(np.vstack([jp, jr]).T, generalized, rcond=None)[0]

    mujoco.mj_resetDataKeyframe(m, d, m.key("half_sitting").id)
    np.testing.assert_allclose(weld_wrench(), 0.0, atol=1e-9)  # the human starts on the robot hand
    offset = np.array([0.01, -0.02, 0.005])
    d.mocap_pos[0] += offset
    np.testing.assert_allclose(weld_wrench(), np.r_[stiffness * offset, 0, 0, 0], rtol=1e-3, atol=1e-3)

    mujoco.mj_resetDataKeyframe(m, d, m.key("half_sitting").id)
    angle, axis = 0.01, np.array([0.0, 0.0, 1.0])
    turn = np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, axis, angle)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, turn, d.mocap_quat[0].copy())  # turn about world z
    d.mocap_quat[0] = quat
    np.testing.assert_allclose(weld_wrench()[3:], stiffness * radius**2 * angle * axis, rtol=1e-2, atol=1e-4)

    loose = mujoco.MjModel.from_xml_path(str(build_mjcf(tmp_path / "loose", hand_coupling=(0.0, 0.0))))
    assert not loose.eq_active0.any()


def test_torque_mode_forward_dynamics_match_pinocchio(tmp_path):
    """Torque motors, no ground: MuJoCo's qacc is pinocchio's ABA with the same armature and damping."""
    m = mujoco.MjModel.from_xml_path(str(build_mjcf(tmp_path, control="torque", ground=False,
                                                    hand_coupling=(0.0, 0.0))))
    effort = talos.joint_limits().effort
    assert np.all(m.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE)
    np.testing.assert_array_equal(m.actuator_gainprm[:, 0], 1.0)
    np.testing.assert_array_equal(m.actuator_ctrlrange, np.c_[-effort, effort])
    assert "floor" not in [m.geom(g).name for g in range(m.ngeom)]
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("half_sitting").id)
    np.testing.assert_array_equal(d.ctrl, 0.0)

    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # random postures cross the limbs
    reference = talos.load_model()
    reference.armature[:] = m.dof_armature
    damping = m.dof_damping.copy()
    pd = reference.createData()
    rng = np.random.default_rng(SEED + 2)
    worst = 0.0
    for q in random_configurations(reference, 10, rng):
        v = rng.normal(size=reference.nv)
        tau = rng.uniform(-0.5, 0.5, talos.NJ) * effort
        d.qpos[:], d.qvel[:], d.ctrl[:] = mujoco_from_pinocchio_q(q), mujoco_from_pinocchio_v(q, v), tau
        mujoco.mj_forward(m, d)
        assert d.nefc == 0  # joints strictly inside their limits, hand welds off
        a_mj = mjcf.pinocchio_from_mujoco_a(d.qpos, d.qvel, d.qacc)
        a_pin = pin.aba(reference, pd, q, v, np.r_[np.zeros(6), tau] - damping * v)
        worst = max(worst, np.abs(a_mj - a_pin).max() / np.abs(a_pin).max())
    print("worst relative forward-dynamics difference:", worst)
    assert worst < 1e-8, worst


def test_model_folder_is_relocatable(tmp_path, mj_model):
    built = build_mjcf(tmp_path / "built").parent
    text = (built / mjcf.MODEL_FILE).read_text()
    assert str(built) not in text and str(talos.data_dir()) not in text
    moved = tmp_path / "elsewhere" / "resources"
    shutil.move(built, moved)  # nothing is left where it was written
    m = mujoco.MjModel.from_xml_path(str(moved / mjcf.MODEL_FILE))
    assert (m.nq, m.nv, m.nu, m.nmesh, m.nsensor) == (mj_model.nq, mj_model.nv, mj_model.nu, mj_model.nmesh,
                                                      mj_model.nsensor)
    np.testing.assert_array_equal(m.mesh_vert, mj_model.mesh_vert)
    assert [m.sensor(i).name for i in range(m.nsensor)] == [
        f"{prefix}_{kind}" for prefix in FT_SENSORS for kind in ("force", "torque")]


def test_per_joint_values_are_checked(tmp_path):
    names = talos.ACTUATED_JOINT_NAMES
    gains = mjcf.per_joint({"leg": 1.0, "leg_left_4": 2.0, "": 3.0}, names, "kp")
    assert gains[names.index("leg_left_4_joint")] == 2.0 and gains[names.index("leg_right_4_joint")] == 1.0
    assert gains[names.index("head_1_joint")] == 3.0
    with pytest.raises(ValueError, match="no entry"):
        mjcf.per_joint({"leg": 1.0}, names, "kp")
    with pytest.raises(ValueError, match="one value per joint"):
        mjcf.per_joint([1.0, 2.0], names, "kv")
    with pytest.raises(ValueError, match=">= 0"):
        mjcf.per_joint(-1.0, names, "damping")
    with pytest.raises(ValueError, match="position"):
        build_mjcf(tmp_path, control="velocity")
