"""The pattern generator and the footstep decider as FMUs, through real FMI calls."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosot.fmus import entities
from cosot.fmus.build import build
from cosot.orchestrator.check import Instance
from cosot.models.walking import footsteps as fs
from cosot.models.walking import pg
from cosot.models.walking.parsecmd import parse_pg_commands
from cosot.models.walking.simulate import run_kernel
from cosot.orchestrator.api import load_system
from cosot.orchestrator.system import ConfigError

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "pg_walk.toml"


@pytest.fixture(scope="module")
def walking_fmus():
    return {name: build(entities.spec(name)) for name in ("pg", "footsteps")}


@pytest.mark.parametrize("name", ["pg", "footsteps"])
def test_validation_has_no_findings(walking_fmus, name):
    for fmu in (walking_fmus[name].fmi2, walking_fmus[name].fmi3):
        assert validate_fmu(str(fmu)) == []


def test_pg_fmu_walk_equals_the_kernel_and_keeps_the_lipm(walking_fmus):
    """configs/pg_walk.toml through the orchestrator (parsecmd included) equals the casadi kernel run
    tick by tick in Python, and the FMU's outputs satisfy p = c - (z_c/g) c'' at every tick."""
    result = load_system(CONFIG, entities.COMMAND_PARSERS).run()
    assert result.status == "ok", result.error
    text = load_system(CONFIG).system.component("pg").commands
    p = pg.pg_parameter_vector(**parse_pg_commands(text))
    f = pg.pattern_generator_entity("pg").kernel
    stop = lambda t, y: {"stop_request": 1.0 if t >= 8.0 - 1e-9 else 0.0}  # the config's event at 8 s
    times, Y, _ = run_kernel(f.init, f.step, f.output, p, 15.0, 0.005, pg.U, stop, pg.Y)
    ref = {name: Y[:, s] for name, s in pg.Y.slices.items()}
    n = len(times)
    for name in ("com", "com_vel", "zmp_ref", "left_foot_ref", "right_foot_ref"):
        for i in range(ref[name].shape[1]):
            ours = result[f"pg.{name}[{i + 1}]"][:n]
            np.testing.assert_allclose(ours, ref[name][:, i], rtol=0, atol=1e-12, err_msg=name)
    com = np.column_stack([result[f"pg.com[{i}]"] for i in (1, 2, 3)])
    acc = np.column_stack([result[f"pg.com_acc[{i}]"] for i in (1, 2)])
    zmp = np.column_stack([result[f"pg.zmp_ref[{i}]"] for i in (1, 2)])
    assert np.max(np.abs(zmp - (com[:, :2] - com[:, 2:3] / 9.81 * acc))) < 1e-6
    # ten steps of 0.2 m: both feet end 2 m ahead, the walk is over
    assert result["pg.left_foot_ref[1]"][-1] == pytest.approx(2.0, abs=1e-9)
    assert result["pg.right_foot_ref[1]"][-1] == pytest.approx(2.0, abs=1e-9)
    assert result["pg.walking"][-1] == 0.0 and result["pg.walking"].max() == 1.0


def test_parsecmd_errors_name_the_file_and_line(walking_fmus, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(CONFIG.read_text().replace(":stepheight 0.05", ":stepheigth 0.05"))
    with pytest.raises(ConfigError, match=r"bad\.toml:\d+: component 'pg': parsecmd: .*stepheigth"):
        load_system(bad, entities.COMMAND_PARSERS).run()
    with pytest.raises(ConfigError, match="no command parser for model 'pg'"):
        load_system(CONFIG, {}).run()  # handed no parsers, the orchestrator knows no entity's commands


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("anchor", [0.0, 1.0])
def test_footsteps_fmu_equals_its_kernel(walking_fmus, version, anchor):
    """Random hand poses and support phases through FMI give what the casadi decider gives, with the landing
    relative to the measured support foot or anchored to the plan's."""
    fmu = walking_fmus["footsteps"].fmi2 if version == 2 else walking_fmus["footsteps"].fmi3
    desc = fs.footstep_decider_entity("footsteps")
    p = fs.footsteps_parameter_vector(anchor_to_plan=anchor)
    rng = np.random.default_rng(7)
    inst = Instance(fmu)
    inst.initialize(values={"anchor_to_plan": anchor})
    try:
        for _ in range(20):
            yaw = rng.uniform(-0.5, 0.5)
            hand = [rng.uniform(0.2, 0.8), rng.uniform(-0.5, 0.2), 1.0, np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
            dx, dy = rng.uniform(-0.03, 0.03, 2)
            values = {"hand_pose": hand, "left_foot": [0, 0.085, 0, 1, 0, 0, 0], "right_foot": [0, -0.085, 0, 1, 0, 0, 0],
                      "left_foot_plan": [dx, 0.085 + dy, 0, 1, 0, 0, 0],
                      "right_foot_plan": [dx, -0.085 + dy, 0, 1, 0, 0, 0],
                      "support_phase": float(rng.integers(1, 3)), "step_begin": 1.0}
            names = [port.name for port in desc.inputs]
            assert set(values) == set(names), names
            u = np.concatenate([np.atleast_1d(values[n]) for n in names])
            for name, value in values.items():
                inst.set(name, value)
            inst.step(0.005)
            x = np.zeros(0)
            y = np.asarray(desc.kernel.output(inst.time, x, u, p)).ravel()
            ours = np.concatenate([inst.get(port.name) for port in desc.outputs])
            np.testing.assert_allclose(ours, y, atol=1e-12)
    finally:
        inst.free()
