"""The frame entities of the led walk (models/interaction/frames.py) through real FMI calls, against numpy.

The references below are written from the module docstring's equations with scipy-free numpy:
quaternions (w, x, y, z), the rotation vector's exponential by Rodrigues' formula.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosot.fmus import entities
from cosot.fmus.build import build
from cosot.orchestrator.check import Instance

RNG = np.random.default_rng(20261216)


def quat_mul(a, b):
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return np.r_[aw * bw - av @ bv, aw * bv + bw * av + np.cross(av, bv)]


def quat_exp(phi):
    angle = np.linalg.norm(phi)
    axis = phi / angle if angle > 0 else np.zeros(3)
    return np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]


def rotation(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def random_pose():
    q = RNG.normal(size=4)
    return np.r_[RNG.uniform(-1, 1, 3), q / np.linalg.norm(q)]


def same_rotation(q1, q2):
    return np.allclose(rotation(q1), rotation(q2), atol=1e-12)


@pytest.fixture(scope="module")
def fmus():
    return {name: build(entities.spec(name)) for name in ("hand_reference", "grip")}


@pytest.mark.parametrize("name", ["hand_reference", "grip"])
@pytest.mark.parametrize("version", [2, 3])
def test_validation_has_no_findings(fmus, name, version):
    fmu = fmus[name].fmi2 if version == 2 else fmus[name].fmi3
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("version", [2, 3])
def test_hand_reference_is_rest_moved_by_the_displacement(fmus, version):
    rest = random_pose()
    inst = Instance(fmus["hand_reference"].fmi2 if version == 2 else fmus["hand_reference"].fmi3)
    try:
        inst.initialize(values={"rest": rest})
        for _ in range(5):
            d, v = np.r_[RNG.uniform(-0.5, 0.5, 3), RNG.uniform(-1.5, 1.5, 3)], RNG.normal(size=6)
            inst.set("displacement", d)
            inst.set("velocity", v)
            inst.step(0.005)
            pose, twist = inst.get("pose"), inst.get("twist")
            np.testing.assert_allclose(pose[:3], rest[:3] + d[:3], atol=1e-12)
            assert same_rotation(pose[3:], quat_mul(quat_exp(d[3:]), rest[3:]))
            np.testing.assert_allclose(twist, v, atol=1e-15)
    finally:
        inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_grip_holds_the_pose_turned_with_the_hand(fmus, version):
    grip = random_pose()
    inst = Instance(fmus["grip"].fmi2 if version == 2 else fmus["grip"].fmi3)
    try:
        inst.initialize(values={"grip": grip})
        for _ in range(5):
            hand, twist = random_pose(), RNG.normal(size=6)
            inst.set("hand_pose", hand)
            inst.set("hand_twist", twist)
            inst.step(0.005)
            pose, out_twist = inst.get("pose"), inst.get("twist")
            arm = rotation(hand[3:]) @ grip[:3]
            np.testing.assert_allclose(pose[:3], hand[:3] + arm, atol=1e-12)
            assert same_rotation(pose[3:], quat_mul(hand[3:], grip[3:]))
            np.testing.assert_allclose(out_twist, np.r_[twist[:3] + np.cross(twist[3:], arm), twist[3:]], atol=1e-12)
    finally:
        inst.free()
