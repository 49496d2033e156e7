"""The sot FMU (the walking stack of paper 001 VI-A) through real FMI calls."""

from __future__ import annotations

import fmpy
import fmpy.util
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosot.fmus import entities
from cosot.fmus.build import build
from cosot.models.sot import walking_entity
from cosot.orchestrator.check import Instance


@pytest.fixture(scope="module")
def sot():
    return build(entities.spec("sot"))


def test_validation(sot):
    assert validate_fmu(str(sot.fmi2)) == [] and validate_fmu(str(sot.fmi3)) == []


def test_runs_in_fmpy_alone_with_inputs_from_a_csv(sot, tmp_path):
    """FMPy alone, the right-hand reference from a CSV moving 5 cm forward at 0.1 s. Nothing moves the
    measured base here (in the loop the robot does), so only the first instants follow eq. 4: the hand
    error starts decaying at its gain, lambda = 5/s; the outputs stay finite throughout."""
    desc = walking_entity("sot")
    hand0 = np.asarray(next(p for p in desc.inputs if p.name == "right_hand_ref").start, float)
    t = np.arange(0.0, 1.0001, 0.005)
    names = [f"right_hand_ref[{i + 1}]" for i in range(7)]
    rows = [(ti, *(hand0 + np.r_[0.05 if ti >= 0.1 - 1e-9 else 0.0, np.zeros(6)])) for ti in t]
    csv = tmp_path / "hand.csv"
    fmpy.util.write_csv(str(csv), np.array(rows, dtype=[("time", float)] + [(n, float) for n in names]))
    res = fmpy.simulate_fmu(str(sot.fmi2), input=fmpy.util.read_csv(str(csv)), stop_time=1.0, step_size=0.005,
                            output_interval=0.005)
    hand = res["task_errors[5]"]  # priority order: feet, CoM, waist, right hand, left hand, posture
    a, b = (np.searchsorted(res["time"], tt) for tt in (0.105, 0.125))
    assert hand[a] == pytest.approx(0.05, rel=1e-6)
    assert hand[b] / hand[a] == pytest.approx(np.exp(-5.0 * 0.02), rel=0.02)
    assert all(np.isfinite(res[n]).all() for n in res.dtype.names)


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_equals_the_kernel(sot, version):
    """Twenty ticks with moving references: the generated C in the FMU equals the casadi kernel in Python."""
    desc = walking_entity("sot")
    k = desc.kernel
    p = desc.vector("parameters")
    x = np.asarray(k.init(p)).ravel()
    inst = Instance(sot.fmi2 if version == 2 else sot.fmi3)
    inst.initialize()
    rng = np.random.default_rng(3)
    start = {port.name: np.asarray(port.start, float) for port in desc.inputs}
    try:
        for n in range(20):
            values = dict(start)
            values["com_ref"] = start["com_ref"] + rng.normal(0, 0.01, 3)
            values["q"] = start["q"] + rng.normal(0, 0.01, 32)
            for name in ("com_ref", "q"):
                inst.set(name, values[name])
            u = np.concatenate([values[port.name] for port in desc.inputs])
            x = np.asarray(k.step(inst.time, 0.005, x, u, p)).ravel()
            inst.step(0.005)
            y = np.asarray(k.output(inst.time, x, u, p)).ravel()
            ours = np.concatenate([inst.get(port.name) for port in desc.outputs])
            np.testing.assert_allclose(ours, y, rtol=1e-9, atol=1e-12)
    finally:
        inst.free()
