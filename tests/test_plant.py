"""The robot plant FMU (Talos in MuJoCo) through real FMI calls."""

from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosot.fmus import entities
from cosot.fmus.build import build
from cosot.orchestrator.check import Instance, check_fmu
from cosot.fmus.tools.driver import compile_driver, parse_bench, run_driver
from cosot.models.robot import symbolic, talos
from cosot.orchestrator.api import load_system

Q0 = talos.half_sitting()[7:]
ARMS = [i for i, n in enumerate(talos.ACTUATED_JOINT_NAMES) if n.startswith("arm_")]


@pytest.fixture(scope="module")
def robot():
    return build(entities.spec("robot"))


@pytest.mark.parametrize("version", [2, 3])
def test_validation_and_cosot_check(robot, version):
    fmu = robot.fmi2 if version == 2 else robot.fmi3
    assert validate_fmu(str(fmu)) == []
    findings = check_fmu(fmu)
    assert all(f.ok for f in findings), [f for f in findings if not f.ok]


def test_standing_ten_seconds(robot, tmp_path):
    """q_des held at half-sitting for 10 s: the base drifts < 1 mm, no fall, ZMP within 5 mm of the CoM."""
    config = tmp_path / "stand.toml"
    config.write_text(f"""
[system]
stop_time = 10.0
step = 0.005
[[components]]
name = "robot"
fmu = "{robot.fmi3}"
[record]
signals = ["robot.base_pose", "robot.com", "robot.zmp", "robot.fallen", "robot.contacts"]
rerun = false
""")
    r = load_system(config).run()
    assert r.status == "ok", r.error
    base = np.column_stack([r[f"robot.base_pose[{i}]"] for i in (1, 2, 3)])
    drift = np.linalg.norm(base - base[0], axis=1).max()
    assert drift < 1e-3, drift
    zmp = np.column_stack([r["robot.zmp[1]"], r["robot.zmp[2]"]])
    com = np.column_stack([r["robot.com[1]"], r["robot.com[2]"]])
    assert np.abs(zmp - com).max() < 5e-3
    assert r["robot.fallen"].max() == 0.0 and r["robot.contacts[1]"].min() == 1.0 == r["robot.contacts[2]"].min()


def _pin_state(inst):
    pose, twist = inst.get("base_pose"), inst.get("base_twist")
    q = np.concatenate([pose[:3], talos.wxyz_to_xyzw(pose[3:]), inst.get("q")])
    return q, np.concatenate([talos.base_twist_local(q, twist), inst.get("v")])


def test_free_floating_conserves_momentum_and_follows_the_generalized_jacobian(robot):
    """Gravity and ground off, the arms swing: the centroidal momentum stays zero (1e-6 SI) and the
    base moves as paper 003 eq. 13-14 predict: v_base = S̄_base(q) q̇_joints."""
    inst = Instance(robot.fmi2)
    model, data = talos.model(), talos.model().createData()
    sbar = symbolic.talos().generalized_jacobian_function()
    try:
        inst.initialize(values={"gravity": 0.0, "ground": 0.0, "settle_time": 0.0, "integrator": 1.0,
                                "timestep": 5e-4})
        worst_momentum = worst_base = 0.0
        for k in range(400):
            target = Q0.copy()
            target[ARMS] += 0.3 * np.sin(np.pi * inst.time)
            inst.set("q_des", target)
            inst.step(0.005)
            q, v = _pin_state(inst)
            h = pin.computeCentroidalMomentum(model, data, q, v)
            worst_momentum = max(worst_momentum, np.abs(h.linear).max(), np.abs(h.angular).max())
            S = np.asarray(sbar(q)[0])
            worst_base = max(worst_base, np.abs(S[:6] @ v[6:] - v[:6]).max())
        assert worst_momentum < 1e-6, worst_momentum
        assert worst_base < 1e-6, worst_base
        assert np.abs(inst.get("v")[ARMS]).max() > 0.5  # the arms did move
    finally:
        inst.free()


def test_torque_mode_without_torques_falls(robot):
    inst = Instance(robot.fmi3)
    try:
        inst.initialize(values={"control_mode": 1.0, "settle_time": 0.0})
        for _ in range(400):
            inst.step(0.005)
        assert inst.get("fallen")[0] == 1.0
    finally:
        inst.free()


def test_contact_timeconst_stiffens_the_ground(robot):
    """Standing on its servos: the soles sink into MuJoCo's soft ground by the weight over the contact's
    stiffness, whose spring goes as 1 / timeconst^2 (solref), less the depth-dependent impedance of solimp:
    measured 0.69 mm at the default 0.02 s against 0.08 mm at 0.005 s."""
    sinks = {}
    for timeconst in (0.02, 0.005):
        inst = Instance(robot.fmi3)
        try:
            inst.initialize(values={"contact_timeconst": timeconst, "settle_time": 1.0})
            for _ in range(100):
                inst.step(0.005)
            sinks[timeconst] = -min(inst.get("left_foot_pose")[2], inst.get("right_foot_pose")[2])
            assert inst.get("fallen")[0] == 0.0
        finally:
            inst.free()
    assert sinks[0.02] > 2e-4 and 4.0 < sinks[0.02] / sinks[0.005] < 32.0, sinks


def test_hand_coupling_pulls_the_hand(robot):
    """The human's hand welded to the left hand and moved 5 cm forward: the wrist measures the pull."""
    inst = Instance(robot.fmi3)
    try:
        inst.initialize(values={"hand_coupling": [1.0, 0.0]})
        start = inst.get("left_hand_pose").copy()
        target = start.copy()
        target[0] += 0.05
        inst.set("hand_target_left", target)
        inst.step(0.005)
        assert inst.get("left_wrist_wrench")[0] > 20.0  # about 1000 N/m x 5 cm at first
        for _ in range(200):
            inst.step(0.005)
        assert inst.get("left_hand_pose")[0] > start[0] + 0.01
        assert abs(inst.get("right_wrist_wrench")[0]) < 5.0
    finally:
        inst.free()


def test_nan_q_des_is_an_error_naming_the_variable(robot):
    inst = Instance(robot.fmi2)
    try:
        inst.initialize()
        values = Q0.copy()
        values[4] = np.nan
        with pytest.raises(FMICallException):
            inst.set("q_des", values)
        assert "'q_des[5]'" in inst.last_error
        inst.step(0.005)
    finally:
        inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_a_moved_copy_runs_without_python(robot, tmp_path, version):
    """The .fmu copied elsewhere runs in a C importer: resources and libmujoco come from the FMU."""
    moved = tmp_path / "elsewhere" / "robot.fmu"
    moved.parent.mkdir()
    shutil.copy2(robot.fmi2 if version == 2 else robot.fmi3, moved)
    driver = compile_driver(tmp_path / "driver")
    proc = run_driver(driver, moved, "bench", 20, 0.005, tmp_path / "unzip")
    assert proc.returncode == 0, proc.stderr
    assert parse_bench(proc.stdout)["doStep_ns"] > 0


def test_a_fall_is_a_status_of_its_own(robot, tmp_path):
    """The robot in torque mode with no torque falls: `cosot run` ends with status "fell" and exit 3, the
    time of the fall in summary.json and a FELL line, although nothing records the `fallen` output (the
    FMU's FallIndicator annotation is what the master watches). A robot that stands ends "ok", fell null."""
    import json
    import os
    import subprocess
    import sys

    def run(name, params):
        config = tmp_path / f"{name}.toml"
        config.write_text(f"""
[system]
stop_time = 2.0
step = 0.005
[[components]]
name = "robot"
fmu = "{robot.fmi3}"
parameters = {{ {params} }}
[record]
signals = ["robot.base_pose"]
rerun = false
""")
        proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(config), "--no-build",
                               "--quiet" if name == "quiet" else "--out", *(() if name == "quiet" else
                                                                           (str(tmp_path / name),))],
                              capture_output=True, text=True, timeout=120, env={**os.environ,
                                                                               "COSOT_INIT_CACHE": "0"})
        return proc

    proc = run("falls", "control_mode = 1.0, settle_time = 0.0")
    assert proc.returncode == 3, (proc.returncode, proc.stdout, proc.stderr)
    summary = json.loads((tmp_path / "falls" / "summary.json").read_text())
    assert summary["status"] == "fell" and summary["fell"]["component"] == "robot", summary
    import pyarrow.parquet as pq

    z = np.asarray(pq.read_table(tmp_path / "falls" / "traces.parquet").column("robot.base_pose[3]"))
    t = np.arange(len(z)) * 0.005
    first = t[np.argmax(z < 0.5)]  # the plant's fallen_height, by default 0.5 m
    assert summary["fell"]["time"] == pytest.approx(first, abs=1e-9), (summary["fell"], first)
    assert f"FELL: 'robot' fell at t = {first:.3f} s" in proc.stdout, proc.stdout
    assert run("quiet", "control_mode = 1.0, settle_time = 0.0").returncode == 3

    proc = run("stands", "settle_time = 0.0")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((tmp_path / "stands" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["fell"] is None, summary
    assert "FELL" not in proc.stdout
