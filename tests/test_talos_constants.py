"""models/robot/talos.py's numbers against where they come from: the SRDF, pinocchio, the MJCF and the stance."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from cosot.models.robot import talos
from cosot.models.robot.mjcf_tree import _srdf_sole_size
from cosot.models.robot.stance import standing_posture


def test_sole_size_is_the_srdf_foot():
    assert talos.SOLE_SIZE == _srdf_sole_size(str(talos.srdf_path()))


def test_gravity_is_pinocchio_s():
    assert np.array_equal(talos.model().gravity.linear, [0.0, 0.0, -talos.GRAVITY])


def test_joint_counts():
    model = talos.model()
    assert (model.nq, model.nv, talos.NJ) == (talos.NQ, talos.NV, len(talos.ACTUATED_JOINT_NAMES))


def test_hand_rest_poses_are_the_half_sitting_gripper_in_each_sole_frame():
    """The footstep decider's rest poses Rh_r^lf, Rh_r^rf (paper 001 eq. 6): the right gripper at half-sitting,
    in each sole frame, to the 5 decimals they are written with (5e-6 m; 1e-5 on the quaternion)."""
    model = talos.model()
    data = model.createData()
    pin.framesForwardKinematics(model, data, talos.half_sitting())
    hand = data.oMf[model.getFrameId(talos.RIGHT_HAND)]
    for sole, rest in ((talos.LEFT_SOLE, talos.RIGHT_HAND_REST_IN_LEFT_SOLE),
                       (talos.RIGHT_SOLE, talos.RIGHT_HAND_REST_IN_RIGHT_SOLE)):
        rel = data.oMf[model.getFrameId(sole)].actInv(hand)
        np.testing.assert_allclose(rel.translation, rest[:3], atol=5e-6)
        quat = pin.Quaternion(rel.rotation)
        want = np.array(rest[3:])
        got = np.array([quat.w, quat.x, quat.y, quat.z])
        assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-5


def test_the_walking_stance_exists():
    """The walking stance (feet at +-WALKING_FEET_Y, CoM at WALKING_COM_HEIGHT) is reachable: every task holds."""
    s = standing_posture((0, talos.WALKING_FEET_Y, 0), (0, -talos.WALKING_FEET_Y, 0), (0, 0, talos.WALKING_COM_HEIGHT))
    assert s.residual < 1e-9
