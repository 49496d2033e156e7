"""The footstep decider (paper 001 V): eq. 6 and the SafeArea clip."""

from __future__ import annotations

import numpy as np
import pytest

from cosot.models.robot import talos
from cosot.models.walking import footsteps as fs
from cosot.models.walking import reference
from cosot.models.walking.safe_area import DEFAULT_POLYGON_RIGHT, DEFAULT_THETA_RIGHT, check_polygon

LEFT = np.array([0.0, 0.085, 0.0, 1, 0, 0, 0])
RIGHT = np.array([0.0, -0.085, 0.0, 1, 0, 0, 0])


@pytest.fixture(scope="module")
def decide():
    f = fs.build_functions()
    p = fs.footsteps_parameter_vector()

    def call(hand, left, right, phase, begin, params=p, plan=None):
        plan_left, plan_right = plan if plan is not None else (left, right)
        u = np.concatenate([hand, left, right, plan_left, plan_right, [phase], [begin]])
        y = np.asarray(f.output(0.0, np.zeros(0), u, params)).ravel()
        return y[:3], y[3]
    return call


def _hand_at_rest(foot, rest):
    return reference.homogeneous(foot) @ reference.homogeneous(rest)


def _pose(H):
    from cosot.models.walking.pose import quaternion_yaw  # noqa: F401  (keeps the import graph honest)
    R = H[:3, :3]
    w = np.sqrt(max(1e-12, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    q = np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])
    return np.concatenate([H[:3, 3], q / np.linalg.norm(q)])


def test_hand_at_rest_steps_on_the_spot(decide):
    # standing still, the hand is at rest relative to both feet (the parameters are Talos' half-sitting)
    hand = _pose(_hand_at_rest(LEFT, np.array(talos.RIGHT_HAND_REST_IN_LEFT_SOLE)))
    fp, req = decide(hand, LEFT, RIGHT, 1.0, 1.0)           # left support: where the right foot goes
    np.testing.assert_allclose(fp, [0.0, -0.17, 0.0], atol=1e-4)
    assert req == 1.0
    fp, req = decide(hand, LEFT, RIGHT, 2.0, 0.0)           # right support, not a decision tick
    np.testing.assert_allclose(fp, [0.0, 0.17, 0.0], atol=1e-4)
    assert req == 0.0
    _, req = decide(hand, LEFT, RIGHT, 0.0, 1.0)            # no decision in double support
    assert req == 0.0


def test_hand_moved_forward_and_turned(decide):
    rest = np.array(talos.RIGHT_HAND_REST_IN_RIGHT_SOLE)
    # the hand pulled 0.05 m forward and turned 0.1 rad: the right foot follows (left support; inside the
    # SafeArea, which reaches 0.08 m forward at the stance's y)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(0.1), -np.sin(0.1), 0], [np.sin(0.1), np.cos(0.1), 0], [0, 0, 1]]
    T[0, 3] = 0.05
    target = reference.homogeneous([0.0, -0.17, 0.0, 1, 0, 0, 0]) @ T        # wanted right foot in left frame
    hand = _pose(reference.homogeneous(LEFT) @ target @ reference.homogeneous(rest))
    fp, _ = decide(hand, LEFT, RIGHT, 1.0, 1.0)
    np.testing.assert_allclose(fp, [0.05, -0.17, 0.1], atol=1e-4)


def _inside(p, V, tol=1e-9):
    for i in range(len(V)):
        a, b = V[i], V[(i + 1) % len(V)]
        if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) < -tol:
            return False
    return True


def test_clip_is_a_projection(decide):
    """Inside the SafeArea, idempotent, inside points unchanged, nearest point for outside ones."""
    rng = np.random.default_rng(3)
    V = np.array(DEFAULT_POLYGON_RIGHT)
    lo, hi = DEFAULT_THETA_RIGHT
    boundary = np.vstack([V[i] + s * (V[(i + 1) % len(V)] - V[i]) for i in range(len(V))
                          for s in np.linspace(0, 1, 400)])
    rest = np.array(talos.RIGHT_HAND_REST_IN_RIGHT_SOLE)
    n_in = n_out = 0
    for _ in range(150):
        target = [rng.uniform(-0.3, 0.4), rng.uniform(-0.45, -0.05), rng.uniform(-0.8, 0.8)]
        H = reference.homogeneous(LEFT) @ reference.homogeneous([target[0], target[1], 0, np.cos(target[2] / 2),
                                                                 0, 0, np.sin(target[2] / 2)]) \
            @ reference.homogeneous(rest)
        fp, _ = decide(_pose(H), LEFT, RIGHT, 1.0, 1.0)
        assert _inside(fp[:2], V) and lo - 1e-12 <= fp[2] <= hi + 1e-12
        if _inside(target[:2], V):
            n_in += 1
            np.testing.assert_allclose(fp[:2], target[:2], atol=1e-9)
        else:
            n_out += 1
            nearest = np.min(np.hypot(*(boundary - np.array(target[:2])).T))
            assert np.hypot(*(fp[:2] - target[:2])) <= nearest + 1e-9
        np.testing.assert_allclose(fp[2], np.clip(target[2], lo, hi), atol=1e-9)
        # idempotent: clipping the clipped footprint again keeps it
        H2 = reference.homogeneous(LEFT) @ reference.homogeneous([fp[0], fp[1], 0, np.cos(fp[2] / 2), 0, 0,
                                                                  np.sin(fp[2] / 2)]) @ reference.homogeneous(rest)
        fp2, _ = decide(_pose(H2), LEFT, RIGHT, 1.0, 1.0)
        np.testing.assert_allclose(fp2, fp, atol=1e-9)
    assert n_in > 10 and n_out > 10


def test_left_and_right_are_mirror_images(decide):
    rng = np.random.default_rng(11)
    # symmetric rest poses: a hand straight in front of the feet
    rest_l = np.array([0.3, -0.085, 0.9, 1, 0, 0, 0])
    rest_r = np.array([0.3, 0.085, 0.9, 1, 0, 0, 0])
    p = fs.footsteps_parameter_vector(hand_rest_in_left=rest_l, hand_rest_in_right=rest_r)
    mirror = np.array([1, -1, 1, 1, -1, 1, -1])      # y -> -y; yaw -> -yaw (quaternion x, z flip)
    for _ in range(40):
        th = rng.uniform(-0.6, 0.6)
        hand = np.array([rng.uniform(-0.1, 0.5), rng.uniform(-0.4, 0.4), 0.9, np.cos(th / 2), 0, 0, np.sin(th / 2)])
        lf = np.array([rng.uniform(-0.1, 0.1), 0.085 + rng.uniform(-0.02, 0.02), 0, 1, 0, 0, 0])
        rf = np.array([rng.uniform(-0.1, 0.1), -0.085 + rng.uniform(-0.02, 0.02), 0, 1, 0, 0, 0])
        a, _ = decide(hand, lf, rf, 1.0, 1.0, p)
        b, _ = decide(hand * mirror, rf * mirror, lf * mirror, 2.0, 1.0, p)
        np.testing.assert_allclose(b, a * [1, -1, -1], atol=1e-9)


def test_matches_numpy_reference(decide):
    rng = np.random.default_rng(5)
    p = fs.footsteps_parameter_vector()
    P = fs.PARAM.view(p)
    for _ in range(50):
        q = rng.normal(size=4)
        hand = np.concatenate([rng.uniform(-0.5, 0.5, 3), q / np.linalg.norm(q)])
        th = rng.uniform(-1, 1)
        lf = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0, np.cos(th / 2), 0, 0, np.sin(th / 2)])
        rf = np.concatenate([lf[:3] + [0.02, -0.17, 0], lf[3:]])
        phase = float(rng.integers(0, 3))
        got, req = decide(hand, lf, rf, phase, 1.0)
        want, wreq = reference.decide_footstep(hand, lf, rf, phase, 1.0, P["hand_rest_in_left"],
                                               P["hand_rest_in_right"], np.reshape(P["safe_area"], (-1, 2)),
                                               P["theta_limits"])
        np.testing.assert_allclose(got, want, atol=1e-9)
        assert req == wreq


def test_parameter_checks():
    with pytest.raises(ValueError, match="convex"):
        fs.footsteps_parameter_vector(safe_area=np.ravel(DEFAULT_POLYGON_RIGHT[::-1]))
    with pytest.raises(ValueError, match="no parameter named"):
        fs.footsteps_parameter_vector(safearea=0)
    check_polygon(DEFAULT_POLYGON_RIGHT)
    e = fs.footstep_decider_entity()
    assert e.nx == 0 and e.kernel.output.name() == "footsteps_output"


def test_anchored_to_the_plan_the_landing_is_where_the_measured_foot_says(decide):
    """anchor_to_plan: the landing decided from the measured support foot, given relative to the planned one,
    lands at the same world footprint; and with the plan where the robot is, it is the plain decision."""
    from cosot.models.walking.pose import compose, quaternion_yaw, relative

    rng = np.random.default_rng(12)
    p0 = fs.footsteps_parameter_vector()
    p1 = fs.footsteps_parameter_vector(anchor_to_plan=1.0)

    def fp(pose):
        return [pose[0], pose[1], quaternion_yaw(pose[3:7])]

    for _ in range(30):
        th, dth = rng.uniform(-1, 1), rng.uniform(-0.05, 0.05)
        lf = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), 0, np.cos(th / 2), 0, 0, np.sin(th / 2)])
        rf = np.concatenate([lf[:3] + [0.02, -0.17, 0], lf[3:]])
        # the plan: the feet 3 cm and a few hundredths of a radian from where the robot really is
        slip = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0,
                         np.cos((th + dth) / 2), 0, 0, np.sin((th + dth) / 2)])
        plan = (np.r_[lf[:3] + slip[:3], slip[3:]], np.r_[rf[:3] + slip[:3], slip[3:]])
        q = rng.normal(size=4)
        hand = np.concatenate([lf[:3] + rng.uniform(-0.3, 0.3, 3), q / np.linalg.norm(q)])
        for phase, support, planned in ((1.0, lf, plan[0]), (2.0, rf, plan[1])):
            plain, _ = decide(hand, lf, rf, phase, 1.0, p0)
            anchored, _ = decide(hand, lf, rf, phase, 1.0, p1, plan=plan)
            world = compose(fp(support), plain)
            np.testing.assert_allclose(compose(fp(planned), anchored), world, atol=1e-9)
            np.testing.assert_allclose(anchored, relative(fp(planned), world), atol=1e-9)
            same, _ = decide(hand, lf, rf, phase, 1.0, p1)          # the plan where the robot is
            np.testing.assert_allclose(same, plain, atol=1e-12)
