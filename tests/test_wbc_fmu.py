"""The wbc FMU (paper 003's whole-body torque controller) through real FMI calls: validation, the FMU against
its casadi kernel, and dynamic consistency in the loop with the robot FMU (MuJoCo)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from fmpy.validation import validate_fmu

from cosot.fmus import entities
from cosot.fmus.build import build
from cosot.models.robot import talos
from cosot.models.wbc import kernel as K
from cosot.orchestrator.check import Instance, check_fmu

FREE = {"gravity": 0.0, "ground": 0.0, "settle_time": 0.0, "integrator": 1.0, "timestep": 5e-4,
        "control_mode": 1.0}
"""The robot floating: torque mode, no gravity, no ground, RK4 (docs/architecture.md)."""


@pytest.fixture(scope="module")
def wbc():
    return build(entities.spec("wbc"))


@pytest.fixture(scope="module")
def robot():
    return build(entities.spec("robot"))


@pytest.fixture(scope="module")
def desc():
    return entities.spec("wbc")


@pytest.mark.parametrize("version", [2, 3])
def test_validation(wbc, version):
    assert validate_fmu(str(wbc.fmi2 if version == 2 else wbc.fmi3)) == []


def test_cosot_check(wbc):
    """cosot check: default run, bit-identical rollback by state copy and serialization, NaN refused, reset."""
    findings = check_fmu(wbc.fmi3)
    assert all(f.ok for f in findings), [f for f in findings if not f.ok]


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_equals_the_kernel(wbc, desc, version):
    """Fifteen ticks with moving measured states and references: the generated C equals the casadi kernel."""
    k = desc.kernel
    p = desc.vector("parameters")
    x = np.asarray(k.init(p)).ravel()
    inst = Instance(wbc.fmi2 if version == 2 else wbc.fmi3)
    inst.initialize()
    rng = np.random.default_rng(4)
    start = {port.name: np.asarray(port.start, float) for port in desc.inputs}
    try:
        for n in range(15):
            values = dict(start)
            values["q"] = start["q"] + rng.normal(0, 0.05, start["q"].size)
            values["v"] = rng.normal(0, 0.3, start["v"].size)
            values["left_hand_ref"] = start["base_pose"][:3] + rng.normal(0, 0.3, 3)
            values["left_foot_support"] = np.array([float(n % 2)])
            for name in ("q", "v", "left_hand_ref", "left_foot_support"):
                inst.set(name, values[name])
            u = np.concatenate([values[port.name] for port in desc.inputs])
            x = np.asarray(k.step(inst.time, 0.001, x, u, p)).ravel()
            inst.step(0.001)
            y = np.asarray(k.output(inst.time, x, u, p)).ravel()
            ours = np.concatenate([inst.get(port.name) for port in desc.outputs])
            np.testing.assert_allclose(ours, y, rtol=1e-9, atol=1e-9)
        assert np.abs(inst.get("tau")).max() > 1.0    # it did compute something
    finally:
        inst.free()


def _exchange(robot: Instance, wbc: Instance) -> None:
    for name in ("base_pose", "base_twist", "q", "v"):
        wbc.set(name, robot.get(name))


def _pin_state(robot: Instance):
    pose, twist = robot.get("base_pose"), robot.get("base_twist")
    q = np.concatenate([pose[:3], talos.wxyz_to_xyzw(pose[3:]), robot.get("q")])
    return q, np.concatenate([talos.base_twist_local(q, twist), robot.get("v")])


def _hand_velocities(q, v):
    model = K.talos_data().model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return [pin.getFrameJacobian(model, data, model.getFrameId(K.talos_data().frames[key]),
                                 pin.LOCAL_WORLD_ALIGNED)[:3] @ v for key in ("left_hand", "right_hand")]


def test_dynamic_consistency_in_the_loop_with_mujoco(wbc, robot):
    """Floating Talos in MuJoCo under the wbc FMU (JLC, left hand, right hand, FRIC). From one state (both FMUs
    rolled back by FMU state), one 1 ms step with the right hand's level on and one with it off: the right
    hand's acceleration changes by its level's own share, the left hand's (a higher level) by at most 1 % of
    that (measured from MuJoCo's state through pinocchio's Jacobians). The model says 0; what is left is the
    1 ms integration of a changing configuration."""
    r, w = Instance(robot.fmi3, name="robot"), Instance(wbc.fmi3, name="wbc")
    h = 0.001
    try:
        r.initialize(values=FREE)
        w.initialize(values={"gravity": 0.0, "com_active": 0.0, "left_hand_relative": 1.0,
                             "right_hand_relative": 1.0})
        # both hands on their way to a goal 5 cm off, for 50 ms: a generic moving state
        w.set("left_hand_ref", [0.05, 0.0, 0.02])
        w.set("right_hand_ref", [0.0, -0.05, 0.05])
        for _ in range(50):
            _exchange(r, w)
            w.step(h)
            r.set("tau", w.get("tau"))
            r.step(h)
        _exchange(r, w)
        states, t0 = (r.get_state(), w.get_state()), r.time
        q0, v0 = _pin_state(r)
        accel = {}
        for right_on in (1.0, 0.0):
            r.set_state(states[0])
            w.set_state(states[1])
            r.time = w.time = t0
            w.set("right_hand_active", right_on)
            w.step(h)
            assert w.get("jlc_violating").any() == 0 and w.get("infeasible").max() == 0.0
            r.set("tau", w.get("tau"))
            r.step(h)
            q1, v1 = _pin_state(r)
            before, after = _hand_velocities(q0, v0), _hand_velocities(q1, v1)
            accel[right_on] = [(a - b) / h for a, b in zip(after, before)]
        left_change = np.linalg.norm(accel[1.0][0] - accel[0.0][0])
        right_change = np.linalg.norm(accel[1.0][1] - accel[0.0][1])
        print(f"left hand (higher) {left_change:.3g} m/s2, right hand (lower) {right_change:.3g} m/s2, "
              f"ratio {left_change / right_change:.2e}")
        assert right_change > 1.0, right_change            # the lower level does act [m/s2]
        assert left_change <= 0.01 * right_change, (left_change, right_change)
    finally:
        r.free()
        w.free()
