"""SoT features (paper 000 III-B.4, eq. 5-7) and their SO(3)/SE(3) helpers, against pinocchio.

At seeded random configurations: every feature's e and J against the
pinocchio + numpy reference (:mod:`cosot.models.sot.reference`), J against
central finite differences of e on the configuration manifold
(pinocchio.integrate), masks, feed-forward terms, and the rotation helpers
(log map, inverse SO(3) Jacobians, the free-flyer integration) against
pinocchio's log3, Jlog3 and integrate.
"""

from __future__ import annotations

import zlib

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from cosot.models.robot import symbolic, talos
from cosot.models.robot import so3
from cosot.models.sot.features import (ComFeature, JointLimitsFeature, PoseFeature, PostureFeature,
                                       RelativePoseFeature, WaistFeature)
from cosot.models.sot.integrate import integrate_base
from cosot.models.sot.reference import PinocchioFeatures, random_configurations
from cosot.models.sot.task import Task

N_CONFIGS = 12
FD_STEP = 1e-6


@pytest.fixture(scope="module")
def mdl():
    return talos.model()


@pytest.fixture(scope="module")
def robot():
    return symbolic.talos()


@pytest.fixture(scope="module")
def pinocchio_features(mdl, robot):
    return PinocchioFeatures(mdl, robot.frames)


def _limits_feature(robot):
    names = ["leg_left_4_joint", "torso_2_joint", "arm_right_4_joint", "head_1_joint"]
    lim = talos.joint_limits()
    idx = [talos.ACTUATED_JOINT_NAMES.index(n) for n in names]
    return JointLimitsFeature(names, lim.lower[idx], lim.upper[idx], margin=0.1, width=0.05)


def _features(robot):
    return {
        "pose_hand": PoseFeature("left_hand"),
        "pose_foot_masked": PoseFeature("right_sole", mask=["rz", "x", "z"]),
        "relative_feet": RelativePoseFeature("left_sole", "right_sole"),
        "relative_hands": RelativePoseFeature("right_hand", "torso", mask=["y", "rx"]),
        "com": ComFeature(),
        "com_xy": ComFeature(mask=["x", "y"]),
        "waist": WaistFeature("base"),
        "waist_torso": WaistFeature("torso"),
        "posture": PostureFeature.of(robot),
        "posture_arms": PostureFeature.of(robot, mask=[n for n in talos.ACTUATED_JOINT_NAMES if "arm" in n]),
        "joint_limits": _limits_feature(robot),
    }


def _random_reference(feature, robot, q, rng):
    """A reference near the current value (rotations within about 1 rad of it)."""
    ref = feature.current_reference(robot, q).copy()
    if feature.kind in ("pose", "relative_pose"):
        ref[0:3] += rng.normal(scale=0.1, size=3)
        rot = pin.Quaternion(*ref[3:7]).matrix() @ pin.exp3(rng.normal(scale=0.5, size=3))
        quat = pin.Quaternion(rot)
        ref[3:7] = [quat.w, quat.x, quat.y, quat.z]
    elif feature.kind == "joint_limits":
        pass
    else:
        ref = ref + rng.normal(scale=0.05, size=ref.size)
    return ref


def _function(feature, robot):
    ref = cs.SX.sym("ref", feature.reference_size)
    vel = cs.SX.sym("vel", feature.velocity_size) if feature.velocity_size else None
    val = feature.evaluate(robot, ref, vel)
    args = [robot.q, ref] + ([vel] if vel is not None else [])
    return cs.Function("feature", args, [cs.densify(val.error), cs.densify(val.jacobian),
                                         cs.densify(val.feedforward)])


def _configs(mdl, name, seed):
    if name == "joint_limits":
        # push the guarded joints into their buffers (both sides), within the activation ramp and beyond
        out = []
        rng = np.random.default_rng(seed)
        lim = talos.joint_limits()
        feature_joints = ["leg_left_4_joint", "torso_2_joint", "arm_right_4_joint", "head_1_joint"]
        for q in random_configurations(mdl, N_CONFIGS, seed):
            for n in feature_joints:
                k = talos.ACTUATED_JOINT_NAMES.index(n)
                span = lim.upper[k] - lim.lower[k]
                depth = rng.uniform(0.005, 0.09) * span
                q[7 + k] = lim.lower[k] + 0.1 * span - depth if rng.uniform() < 0.5 else lim.upper[k] - 0.1 * span + depth
            out.append(q)
        return out
    return random_configurations(mdl, N_CONFIGS, seed, spread=0.4, tilt=1.0)


@pytest.mark.parametrize("name", list(_features(symbolic.talos())))
def test_feature_matches_pinocchio_and_finite_differences(name, mdl, robot, pinocchio_features):
    feature = _features(robot)[name]
    fn = _function(feature, robot)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    worst_ref = worst_fd = 0.0
    for q in _configs(mdl, name, seed=7):
        ref = _random_reference(feature, robot, q, rng)
        vel = rng.normal(size=feature.velocity_size) if feature.velocity_size else None
        e, jac, ff = (np.array(v) for v in fn(q, ref, *([vel] if vel is not None else [])))
        e = e.ravel()
        pinocchio_features.kinematics(q)
        e_ref, jac_ref, ff_ref = pinocchio_features.feature(feature, q, ref, vel)
        worst_ref = max(worst_ref, np.abs(e - e_ref).max(), np.abs(jac - jac_ref).max(),
                        np.abs(ff.ravel() - ff_ref).max())
        # de/dt = J v along the manifold (central differences, pinocchio.integrate)
        v = rng.normal(size=mdl.nv)
        plus = np.array(fn(pin.integrate(mdl, q, FD_STEP * v), ref, *([vel] if vel is not None else []))[0]).ravel()
        minus = np.array(fn(pin.integrate(mdl, q, -FD_STEP * v), ref, *([vel] if vel is not None else []))[0]).ravel()
        fd = (plus - minus) / (2 * FD_STEP)
        worst_fd = max(worst_fd, np.abs(fd - jac @ v).max() / max(1.0, np.abs(jac @ v).max()))
    assert e.size == feature.dim and jac.shape == (feature.dim, mdl.nv)
    assert worst_ref < 1e-12, f"{name}: casadi vs pinocchio reference differ by {worst_ref:.2e}"
    assert worst_fd < 1e-7, f"{name}: J v vs finite differences differ by {worst_fd:.2e} (relative)"


def test_pose_error_is_zero_at_the_current_pose_and_masks_select_rows(mdl, robot):
    q = random_configurations(mdl, 1, seed=3, spread=0.4)[0]
    full, masked = PoseFeature("left_hand"), PoseFeature("left_hand", mask=["rz", "y"])
    ref = full.current_reference(robot, q)
    e_full, j_full, _ = (np.array(v) for v in _function(full, robot)(q, ref, np.zeros(6)))
    assert np.abs(e_full).max() < 1e-12
    ref2 = ref + np.array([0.1, -0.2, 0.3, 0, 0, 0, 0])
    e_full, j_full, _ = (np.array(v) for v in _function(full, robot)(q, ref2, np.zeros(6)))
    e_m, j_m, _ = (np.array(v) for v in _function(masked, robot)(q, ref2, np.zeros(6)))
    assert masked.dim == 2 and masked.mask == (1, 5)      # kept in the feature's own row order
    np.testing.assert_allclose(e_full.ravel(), [-0.1, 0.2, -0.3, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(e_m.ravel(), e_full.ravel()[[1, 5]], atol=0)
    np.testing.assert_allclose(j_m, j_full[[1, 5]], atol=0)


def test_posture_is_a_selection_and_waist_tilt_ignores_yaw(mdl, robot):
    posture = PostureFeature.of(robot)
    assert posture.selection(robot) == tuple(range(6, 38))
    assert PoseFeature("left_hand").selection(robot) is None
    waist = WaistFeature()
    fn = _function(waist, robot)
    q = talos.half_sitting()
    for yaw in (0.0, 0.7, -2.5):
        quat = pin.Quaternion(pin.exp3(np.array([0, 0, yaw])))
        q[3:7] = [quat.x, quat.y, quat.z, quat.w]
        e = np.array(fn(q, [0.9], [0.0])[0]).ravel()
        np.testing.assert_allclose(e[1:], 0.0, atol=1e-15)
        # a small roll about the waist's own x axis shows up rotated by the yaw, of norm ~ the roll
        quat = pin.Quaternion(pin.exp3(np.array([0, 0, yaw])) @ pin.exp3(np.array([0.01, 0, 0])))
        q[3:7] = [quat.x, quat.y, quat.z, quat.w]
        e = np.array(fn(q, [0.9], [0.0])[0]).ravel()
        assert abs(np.linalg.norm(e[1:]) - np.sin(0.01)) < 1e-12


def test_joint_limits_rows_vanish_in_the_safe_interior(mdl, robot):
    feature = _limits_feature(robot)
    fn = _function(feature, robot)
    q = talos.half_sitting()
    e, jac, _ = (np.array(v) for v in fn(q, feature.current_reference(robot, q)))
    assert not e.any() and not jac.any()


def test_task_stacks_features_and_applies_the_gain(robot, mdl):
    q = random_configurations(mdl, 1, seed=5)[0]
    com, hand = ComFeature(), PoseFeature("right_hand")
    task = Task("both", [com, hand], gain=3.0)
    refs = [cs.SX.sym("r1", 3), cs.SX.sym("r2", 7)]
    vels = [cs.SX.sym("v1", 3), None]
    tv = task.evaluate(robot, refs, vels, cs.SX(3.0))
    fn = cs.Function("t", [robot.q, *refs, vels[0]], [tv.error, tv.rate, cs.densify(tv.jacobian)])
    r1 = com.current_reference(robot, q) + 0.01
    r2 = hand.current_reference(robot, q)
    v1 = np.array([0.1, 0.2, 0.3])
    e, rate, jac = (np.array(v) for v in fn(q, r1, r2, v1))
    assert task.dim == 9 and jac.shape == (9, 38)
    np.testing.assert_allclose(e.ravel()[:3], -0.01, atol=1e-12)
    np.testing.assert_allclose(rate.ravel(), -3.0 * e.ravel() + np.concatenate([v1, np.zeros(6)]), atol=1e-15)


@pytest.mark.parametrize("bad, message", [
    (dict(gain=0.0), "gain"), (dict(gain=float("nan")), "gain"), (dict(gain=-1.0), "gain"),
    (dict(name="two words"), "identifier"), (dict(weighting="mass"), "weighting"),
])
def test_tasks_reject_bad_settings(bad, message):
    kwargs = dict(name="t", features=[ComFeature()], gain=1.0) | bad
    with pytest.raises(ValueError, match=message):
        Task(**kwargs)


def test_features_reject_bad_masks_and_frames(robot):
    with pytest.raises(ValueError, match="mask"):
        ComFeature(mask=["w"])
    with pytest.raises(ValueError, match="no frame 'elbow'"):
        PoseFeature("elbow").evaluate(robot, cs.SX.sym("r", 7))
    with pytest.raises(ValueError, match="7 expected"):
        PoseFeature("left_hand").evaluate(robot, cs.SX.sym("r", 3))
    with pytest.raises(ValueError, match="margin"):
        JointLimitsFeature(["head_1_joint"], [-1.0], [1.0], margin=0.6)


# --- rotations and the free-flyer integration ---------------------------------------------------

def _rotations(rng, n):
    angles = np.concatenate([[0.0, 1e-12, 1e-8, 1e-5, 1e-3, 0.0099, 0.0101, 1.0, 2.0, 3.0, np.pi - 1e-4],
                             rng.uniform(0, np.pi - 1e-3, n)])
    for a in angles:
        axis = rng.normal(size=3)
        yield a * axis / np.linalg.norm(axis)


def test_log3_and_inverse_jacobians_match_pinocchio():
    rng = np.random.default_rng(11)
    w = cs.SX.sym("w", 3)
    rot = cs.SX.sym("R", 3, 3)
    log = cs.Function("log", [rot], [so3.log3(rot)])
    jl = cs.Function("jl", [w], [so3.left_jacobian_inverse(w), so3.right_jacobian_inverse(w)])
    for vec in _rotations(rng, 50):
        mat = pin.exp3(vec)
        e = np.array(log(mat)).ravel()
        tol = 1e-7 if np.linalg.norm(vec) > np.pi - 1e-3 else 1e-12
        np.testing.assert_allclose(e, pin.log3(mat), atol=tol)
        left, right = (np.array(v) for v in jl(vec))
        # pinocchio's Jlog3(R) is J_r^-1(log R); J_l^-1 = (J_r^-1)^T
        np.testing.assert_allclose(right, pin.Jlog3(mat), atol=1e-10)
        np.testing.assert_allclose(left, pin.Jlog3(mat).T, atol=1e-10)


def test_free_flyer_integration_matches_pinocchio_integrate(mdl):
    rng = np.random.default_rng(12)
    pose, twist, h = cs.SX.sym("pose", 7), cs.SX.sym("twist", 6), cs.SX.sym("h")
    fn = cs.Function("ib", [pose, twist, h], [integrate_base(pose, twist, h)])
    for q in random_configurations(mdl, 20, seed=13, tilt=3.0):
        for scale in (0.0, 1e-9, 1e-3, 1.0, 20.0):
            v = rng.normal(size=6) * scale
            expected = pin.integrate(mdl, q, np.concatenate([v, np.zeros(32)]) * 0.005)
            got = np.array(fn(talos.base_pose_from_q(q), v, 0.005)).ravel()
            np.testing.assert_allclose(got[0:3], expected[0:3], atol=1e-14)
            quat = talos.xyzw_to_wxyz(expected[3:7])
            assert min(np.abs(got[3:7] - quat).max(), np.abs(got[3:7] + quat).max()) < 1e-14
