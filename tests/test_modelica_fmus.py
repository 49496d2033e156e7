"""The Modelica entities as FMUs, through real FMI calls, against their closed forms."""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosot.orchestrator.check import Instance

WRENCH = np.array([10.0, -4.0, 2.5, 0.8, -0.3, 0.05])  # N, N.m


@pytest.mark.parametrize("version", [2, 3])
def test_admittance_step_response_is_the_mass_damper_closed_form(admittance_fmus, version):
    """Paper 000 eq. 11 per axis, M r'' + B r' = f from rest: r = (f/B)(t - (M/B)(1 - e^{-Bt/M}))."""
    fmu = admittance_fmus.fmi2 if version == 2 else admittance_fmus.fmi3
    assert validate_fmu(str(fmu)) == []
    inst = Instance(fmu)
    M = np.array([8.0, 6.0, 10.0, 1.0, 0.5, 2.0])
    B = np.array([80.0, 30.0, 50.0, 10.0, 4.0, 3.0])
    try:
        inst.initialize(values={"M": M, "B": B, "substep": 1e-3, "wrench": WRENCH})
        h, worst = 0.005, 0.0
        for k in range(1, 401):
            inst.step(h)
            t = k * h
            tau = M / B
            r = WRENCH / B * (t - tau * (1.0 - np.exp(-t / tau)))
            v = WRENCH / B * (1.0 - np.exp(-t / tau))
            worst = max(worst, np.max(np.abs(inst.get("displacement") - r) / np.abs(r)),
                        np.max(np.abs(inst.get("velocity") - v) / np.abs(v)))
        assert worst <= 1e-6, worst
    finally:
        inst.free()


def test_admittance_substep_parameter_sets_the_internal_step(admittance_fmus):
    """A coarser sub-step gives a visibly larger (but still small) RK4 error: the parameter is used."""
    errors = []
    for substep in (1e-3, 5e-3):
        inst = Instance(admittance_fmus.fmi2)
        inst.initialize(values={"substep": substep, "wrench": WRENCH, "M": 1.0, "B": 50.0})
        for _ in range(20):
            inst.step(0.005)
        t, tau = 0.1, 1.0 / 50.0
        v = WRENCH / 50.0 * (1.0 - math.exp(-t / tau))
        errors.append(np.max(np.abs(inst.get("velocity") - v) / np.abs(v)))
        inst.free()
    assert errors[1] > 10 * errors[0]


def _human_expected(t_end: float, p: dict) -> tuple[float, float, float]:
    """Pose at the end of each segment, from the segments' closed form: a segment of duration D
    with ramps r at both ends moves speed * (D - r)."""
    x, y, yaw = p["x0"], p["y0"], p["yaw0"]
    segments = [("stand", p["T_stand_begin"]), ("forward", p["T_forward"]), ("sideways", p["T_sideways"]),
                ("turn", p["T_turn"]), ("backward", p["T_backward"]), ("stand", p["T_stand_end"])]
    t, r = 0.0, p["ramp"]
    for kind, duration in segments:
        if t + duration > t_end + 1e-12:
            break
        travel = duration - r
        if kind == "forward":
            x, y = x + p["v_forward"] * travel * math.cos(yaw), y + p["v_forward"] * travel * math.sin(yaw)
        elif kind == "sideways":
            x, y = x - p["v_sideways"] * travel * math.sin(yaw), y + p["v_sideways"] * travel * math.cos(yaw)
        elif kind == "turn":
            yaw += p["turn_rate"] * travel
        elif kind == "backward":
            x, y = x - p["v_backward"] * travel * math.cos(yaw), y - p["v_backward"] * travel * math.sin(yaw)
        t += duration
    return x, y, yaw


@pytest.mark.parametrize("version", [2, 3])
def test_human_operator_follows_its_analytic_segments(human_fmus, version):
    fmu = human_fmus.fmi2 if version == 2 else human_fmus.fmi3
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    starts = {}
    for v in md.modelVariables:
        if v.causality == "parameter":
            starts[v.name] = float(v.start)
    inst = Instance(fmu)
    try:
        inst.initialize()
        h = 0.005
        ends = np.cumsum([starts[k] for k in ("T_stand_begin", "T_forward", "T_sideways", "T_turn",
                                              "T_backward", "T_stand_end")])
        k = 0
        for t_end in ends:
            while (k + 1) * h <= t_end + 1e-9:
                inst.step(h)
                k += 1
            pose = inst.get("hand_pose")
            x, y, yaw = _human_expected(t_end, starts)
            assert pose[0] == pytest.approx(x, abs=1e-6) and pose[1] == pytest.approx(y, abs=1e-6), t_end
            assert pose[2] == pytest.approx(starts["z0"], abs=1e-12)
            assert pose[3] == pytest.approx(math.cos(yaw / 2), abs=1e-6)
            assert pose[6] == pytest.approx(math.sin(yaw / 2), abs=1e-6)
            assert np.linalg.norm(pose[3:]) == pytest.approx(1.0, abs=1e-12)
    finally:
        inst.free()


@pytest.mark.parametrize("name", ["admittance", "human"])
def test_simulates_with_fmpy(admittance_fmus, human_fmus, name):
    result = admittance_fmus if name == "admittance" else human_fmus
    for fmu in (result.fmi2, result.fmi3):
        res = fmpy.simulate_fmu(str(fmu), stop_time=1.0, step_size=0.005)
        assert len(res) > 100 and all(np.isfinite(res[n]).all() for n in res.dtype.names)
