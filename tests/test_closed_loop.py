"""The first closed loop (paper 001 VI-A/B): configs/stand.toml and configs/walk_forward.toml, every
part a real FMU -- pattern generator, stabilizer, stack of tasks, Talos in MuJoCo -- wired by the
orchestrator, as `cosot run` runs them."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cosot.fmus.entities import COMMAND_PARSERS
from cosot.models.robot import talos
from cosot.models.robot.stance import parameter_files, standing_posture
from cosot.orchestrator.toml_config import load_toml
from cosot.orchestrator.api import load_system
from cosot.reports.walking import support_margin, walking_figures

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
SAGITTAL_END = 9.6     # s: the ten 0.2 m steps are over (0.8 s first double support + 10 x 0.88 s)


def _vec(result, name: str, size: int) -> np.ndarray:
    return np.column_stack([result[f"{name}[{i}]"] for i in range(1, size + 1)])


@pytest.fixture(scope="module")
def walk():
    result = load_system(CONFIGS / "walk_forward.toml", COMMAND_PARSERS).run()
    assert result.status == "ok", result.error
    return result


def test_stand_holds_still_for_10_s():
    result = load_system(CONFIGS / "stand.toml", COMMAND_PARSERS).run()
    assert result.status == "ok", result.error
    assert result["robot.fallen"].max() == 0.0
    base = _vec(result, "robot.base_pose", 3)
    drift = np.linalg.norm(base[:, :2] - base[0, :2], axis=1)
    print(f"\nstand: largest horizontal base drift {drift.max() * 1e3:.2f} mm, vertical "
          f"{np.ptp(base[:, 2]) * 1e3:.3f} mm")
    assert drift.max() < 1e-3 and np.ptp(base[:, 2]) < 1e-3
    zmp_error = _vec(result, "robot.zmp", 2) - _vec(result, "pg.zmp_ref", 2)
    assert np.max(np.abs(zmp_error)) < 3e-3          # the settled servo sag: about 0.7 mm behind


def test_walk_forward_walks_the_plan_without_falling(walk):
    f = walking_figures(walk.time, walk.traces)
    print(f"\nwalk_forward: {f}")
    assert not f["fell"] and walk["robot.fallen"].max() == 0.0
    assert f["steps_taken"] >= 16
    assert f["zmp_rms_x"] <= 0.02 and f["zmp_rms_y"] <= 0.02               # paper 001: about 2 cm
    assert f["worst_footprint_error"] <= 0.01 and f["worst_footprint_yaw_error"] <= 0.02
    # the plan ends 2 m ahead after the turn and the side steps; both feet are there, the walk is over
    for side in ("left", "right"):
        planned, actual = _vec(walk, f"pg.{side}_foot_ref", 2)[-1], _vec(walk, f"robot.{side}_foot_pose", 2)[-1]
        assert np.linalg.norm(actual - planned) < 0.01
    assert walk["pg.walking"][-1] == 0.0 and _vec(walk, "pg.left_foot_ref", 1)[-1, 0] > 2.0


def test_walk_forward_zmp_stays_in_the_support_polygon(walk):
    """Over the ten 0.2 m steps the measured ZMP keeps 5 mm inside the soles in contact (11 mm
    measured). In the turn and side steps it reaches a sole's edge at the start of a few single
    supports (the sole rolls on it and comes back): never outside, and for at most 100 ms in all."""
    margin = support_margin(_vec(walk, "robot.zmp", 2),
                            [_vec(walk, f"robot.{side}_foot_pose", 7) for side in ("left", "right")],
                            _vec(walk, "robot.contacts", 2))
    sagittal = walk.time < SAGITTAL_END
    rest = ~sagittal & np.isfinite(margin)
    at_edge = np.sum(margin[rest] < 2e-3) * 0.005
    print(f"\nZMP margin: sagittal steps {np.nanmin(margin[sagittal]) * 1e3:.1f} mm, turn and side steps "
          f"{np.nanmin(margin[rest]) * 1e3:.1f} mm ({at_edge * 1e3:.0f} ms within 2 mm of an edge)")
    assert np.nanmin(margin[sagittal]) > 5e-3
    assert np.nanmin(margin[rest]) > -1e-3 and at_edge <= 0.1


def test_rerunning_a_config_gives_identical_traces():
    system = load_system(CONFIGS / "walk_forward.toml", COMMAND_PARSERS)
    a, b = system.run(stop_time=2.5), system.run(stop_time=2.5)      # through the first two steps
    assert a.status == b.status == "ok"
    assert set(a.traces) == set(b.traces)
    for name in a.traces:
        assert np.array_equal(a[name], b[name]), name


def _parameters(config: Path) -> dict:
    return {c.name: c.parameters for c in load_toml(config).components}


@pytest.mark.parametrize("config", ["stand.toml", "walk_forward.toml"])
def test_the_configs_start_from_the_standing_posture(config):
    """The configs include python -m cosot.models.robot.stance's numbers (printed to 1e-9), and its files are
    what it writes now."""
    feet_y, height = talos.WALKING_FEET_Y, talos.WALKING_COM_HEIGHT
    stance = standing_posture((0, feet_y, 0), (0, -feet_y, 0), (0, 0, height))
    for name, text in parameter_files(stance, feet_y, height).items():
        assert (CONFIGS / "params" / name).read_text() == text, f"regenerate configs/params/{name}"
    params = _parameters(CONFIGS / config)
    for comp, name, want in (("robot", "q0", stance.joints), ("robot", "base_xy", stance.base_xy),
                             ("sot", "q_init", stance.joints), ("sot", "posture_ref", stance.joints),
                             ("sot", "base_pose_init", stance.base_pose),
                             ("sot", "waist_height", [stance.base_height])):
        np.testing.assert_allclose(np.atleast_1d(params[comp][name]), want, rtol=0, atol=1e-9, err_msg=name)
    assert re.search(r"base_open_loop\s*=\s*1", (CONFIGS / config).read_text())


def test_standing_posture_meets_every_task_of_the_start():
    """The solved start: soles flat at the footprints, CoM at its target, base level at the waist
    height (checked with pinocchio); the configs' start stays within 0.03 rad of half-sitting."""
    import pinocchio as pin

    from cosot.models.robot import talos

    feet = ((0.02, 0.09, 0.05), (-0.01, -0.08, -0.02))
    com = (0.005, 0.004, 0.87)
    s = standing_posture(*feet, com)
    mdl = talos.model()
    data = mdl.createData()
    pin.framesForwardKinematics(mdl, data, s.q)
    for frame, (x, y, yaw) in zip((talos.LEFT_SOLE, talos.RIGHT_SOLE), feet):
        placement = data.oMf[mdl.getFrameId(frame)]
        np.testing.assert_allclose(placement.translation, [x, y, 0.0], atol=1e-10)
        np.testing.assert_allclose(placement.rotation, pin.rpy.rpyToMatrix(0, 0, yaw), atol=1e-10)
    np.testing.assert_allclose(pin.centerOfMass(mdl, data, s.q), com, atol=1e-10)
    assert s.residual < 1e-10 and s.q[2] == talos.half_sitting()[2]
    start = standing_posture((0, 0.085, 0), (0, -0.085, 0), (0, 0, 0.8767))
    assert np.max(np.abs(start.joints - talos.half_sitting()[7:])) < 0.03
