"""The walking stabilizer as an FMU, through real FMI calls, against a plain numpy transcription of
the equations in models/walking/stabilizer.py."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu
import pinocchio as pin

from cosot.fmus import entities
from cosot.fmus.build import build
from cosot.models.walking.stabilizer import stabilizer_entity
from cosot.orchestrator.check import Instance

H = 0.005


def _quat_wxyz(R) -> np.ndarray:
    q = pin.Quaternion(R)
    return np.array([q.w, q.x, q.y, q.z])


def _rotation(q_wxyz) -> np.ndarray:
    w, x, y, z = q_wxyz / np.linalg.norm(q_wxyz)
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


@pytest.fixture(scope="module")
def fmus():
    return build(entities.spec("stabilizer"))


def test_validation_has_no_findings(fmus):
    for fmu in (fmus.fmi2, fmus.fmi3):
        assert validate_fmu(str(fmu)) == []


def _pose(rng, z=0.0):
    q = _quat_wxyz(pin.exp3(rng.normal(scale=0.2, size=3)))
    return np.r_[rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), z, q]


class Reference:
    """The stabilizer's equations, written out in numpy (explicit Euler over h)."""

    def __init__(self, p: dict):
        self.p = p
        self.dz = 0.0
        self.dc = np.zeros(2)
        self.dc_rate = np.zeros(2)
        self.bias = None
        self.last = None
        self.vel = [np.zeros(6), np.zeros(6)]
        self.com_last = np.zeros(2)
        self.com_vel = np.zeros(2)
        self.aim = np.zeros(2)

    def outputs(self, u: dict) -> dict:
        lift = np.r_[0, 0, self.dz / 2, 0, 0, 0, 0]
        return {"com_cmd": u["com_ref"] + np.r_[self.dc, 0], "com_vel_cmd": u["com_vel_ref"] + np.r_[self.dc_rate, 0],
                "left_foot_cmd": u["left_foot_ref"] + lift, "right_foot_cmd": u["right_foot_ref"] - lift,
                "left_foot_vel_cmd": self.vel[0], "right_foot_vel_cmd": self.vel[1], "com_offset": self.dc,
                "height_difference": np.r_[self.dz], "left_share": np.r_[self._alpha(u, self.p["dcm_share"] * self.aim)]}

    @staticmethod
    def _alpha(u, aim=(0.0, 0.0)):
        pl, pr = u["left_foot_ref"][:2], u["right_foot_ref"][:2]
        return float(np.clip(np.dot(u["zmp_ref"] + aim - pr, pl - pr) / np.dot(pl - pr, pl - pr), 0, 1))

    def step(self, u: dict, h: float) -> None:
        p = self.p
        fl, fr = u["left_foot_wrench"][2], u["right_foot_wrench"][2]
        load = lambda f: np.clip((f - p["min_force"]) / p["min_force"], 0, 1)
        w = min(load(fl), load(fr))
        started = self.bias is not None
        com = u["com"][:2]
        rate = (com - self.com_last) / h if started else np.zeros(2)
        self.com_vel = self.com_vel + h / (p["com_velocity_time"] + h) * (rate - self.com_vel)
        self.com_last = com.copy()
        omega = np.sqrt(9.81 / p["com_height"])
        xi_error = com + self.com_vel / omega - (u["com_ref"][:2] + u["com_vel_ref"][:2] / omega)
        self.aim = p["dcm_gain"] * xi_error if started else np.zeros(2)
        df_des = (2 * self._alpha(u, p["dcm_share"] * self.aim) - 1) * (fl + fr)
        rate = -p["force_difference_gain"] * w * (df_des - (fl - fr)) - self.dz / p["force_difference_time"]
        self.dz = float(np.clip(self.dz + h * rate, -p["force_difference_max"], p["force_difference_max"]))
        e = u["zmp"] - u["zmp_ref"] - self.aim
        if self.bias is None:
            self.bias = e.copy()
        rate = p["com_admittance"] * (e - self.bias) - self.dc / p["com_offset_time"]
        dc = np.clip(self.dc + h * rate, -p["com_offset_max"], p["com_offset_max"])
        self.dc_rate, self.dc = (dc - self.dc) / h, dc
        self.bias = self.bias + h * (e - self.bias) / p["zmp_bias_time"]
        feet = (u["left_foot_ref"], u["right_foot_ref"])
        if self.last is not None:
            for k, (now, last) in enumerate(zip(feet, self.last)):
                R1, R0 = _rotation(now[3:7]), _rotation(last[3:7])
                self.vel[k] = np.r_[(now[:3] - last[:3]) / h, pin.log3(R1 @ R0.T) / h]
        self.last = [f.copy() for f in feet]


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_equals_the_equations(fmus, version):
    """400 steps of random references and measurements (the feet loaded, unloaded and in between, the
    ZMP error large enough to hit the clamps) give, through FMI, what the numpy equations give."""
    desc = stabilizer_entity()
    rng = np.random.default_rng(11)
    params = {"force_difference_gain": 4e-3, "force_difference_time": 0.3, "force_difference_max": 0.01,
              "min_force": 40.0, "com_admittance": 6.0, "com_offset_time": 0.08, "com_offset_max": 0.02,
              "zmp_bias_time": 1.5, "dcm_gain": 0.8, "com_height": 0.9, "com_velocity_time": 0.03, "dcm_share": 0.7}
    assert set(params) == {p.name for p in desc.parameters}
    ref = Reference(params)
    inst = Instance(fmus.fmi2 if version == 2 else fmus.fmi3)
    inst.initialize(values=params)
    worst = 0.0
    try:
        left, right = _pose(rng), _pose(rng)
        for k in range(400):
            left = left + np.r_[rng.normal(scale=2e-3, size=3), np.zeros(4)]
            left[3:] = _pose(rng)[3:] if k % 50 == 0 else left[3:]
            right[0] += 1e-3
            u = {"com_ref": rng.normal(scale=0.1, size=3), "com_vel_ref": rng.normal(scale=0.1, size=3),
                 "zmp_ref": rng.normal(scale=0.08, size=2), "left_foot_ref": left.copy(), "right_foot_ref": right.copy(),
                 "zmp": rng.normal(scale=0.08, size=2), "com": rng.normal(scale=0.05, size=3),
                 "left_foot_wrench": np.r_[rng.normal(size=2), rng.uniform(0, 900), rng.normal(size=3)],
                 "right_foot_wrench": np.r_[rng.normal(size=2), rng.uniform(0, 900), rng.normal(size=3)]}
            assert set(u) == {p.name for p in desc.inputs}
            for name, value in u.items():
                inst.set(name, value)
            inst.step(H)
            ref.step(u, H)
            for name, want in ref.outputs(u).items():
                got = inst.get(name)
                worst = max(worst, float(np.max(np.abs(got - want))))
        assert abs(ref.dz) == pytest.approx(params["force_difference_max"]) or np.max(np.abs(ref.dc)) > 0.005
    finally:
        inst.free()
    assert worst < 1e-9, worst


def test_force_difference_moves_the_weight_the_right_way(fmus):
    """The reference asks for all the weight on the left sole while the right one carries it: the left
    reference goes down (a negative dz presses it), at K_z |df| per second at first."""
    inst = Instance(fmus.fmi3)
    inst.initialize(values={"com_admittance": 0.0})
    try:
        inst.set("left_foot_ref", [0, 0.085, 0, 1, 0, 0, 0])
        inst.set("right_foot_ref", [0, -0.085, 0, 1, 0, 0, 0])
        inst.set("zmp_ref", [0, 0.085])                       # alpha = 1: everything on the left sole
        inst.set("left_foot_wrench", [0, 0, 100, 0, 0, 0])
        inst.set("right_foot_wrench", [0, 0, 800, 0, 0, 0])
        inst.step(H)
        assert inst.get("left_share")[0] == pytest.approx(1.0)
        # df_des = 900, measured -700: d(dz)/dt = -2e-3 * 1600 = -3.2 m/s over 5 ms
        assert inst.get("height_difference")[0] == pytest.approx(-3.2 * H, rel=1e-12)
        assert inst.get("left_foot_cmd")[2] == pytest.approx(-1.6 * H, rel=1e-12)
        assert inst.get("right_foot_cmd")[2] == pytest.approx(1.6 * H, rel=1e-12)
        # one sole in the air: no force difference control, dz leaks back to 0
        inst.set("right_foot_wrench", [0, 0, 0, 0, 0, 0])
        before = inst.get("height_difference")[0]
        inst.step(H)
        assert inst.get("height_difference")[0] == pytest.approx(before * (1 - H / 0.5), rel=1e-12)
    finally:
        inst.free()


def test_zmp_feedback_ignores_a_constant_offset_and_follows_a_change(fmus):
    """A ZMP error present from the start (servo sag) is bias: no CoM shift. A change of the error
    then shifts the CoM the same way, towards A_c T_c times the change (less the bias' slow catch-up)."""
    inst = Instance(fmus.fmi3)
    inst.initialize(values={"force_difference_gain": 0.0})
    try:
        inst.set("zmp", [-0.004, 0.001])
        for _ in range(200):
            inst.step(H)
        assert np.max(np.abs(inst.get("com_offset"))) < 1e-15
        inst.set("zmp", [-0.004 + 0.01, 0.001])                # 1 cm more forward
        for _ in range(60):                                    # 0.3 s: a few T_c, well under T_b
            inst.step(H)
        dc = inst.get("com_offset")
        assert dc[1] == pytest.approx(0.0, abs=1e-15)
        assert 0.8 * 0.5 * 0.01 < dc[0] < 0.5 * 0.01            # A_c T_c = 0.5
        assert inst.get("com_cmd")[0] == pytest.approx(dc[0], abs=1e-15)
    finally:
        inst.free()


def test_dcm_feedback_pulls_a_com_ahead_of_its_reference_back(fmus):
    """The ZMP on its reference, the measured CoM 1 cm ahead of the CoM reference (from rest): the
    divergent component is 1 cm ahead, the ZMP aimed at is k_xi cm ahead of the reference, the measured
    ZMP is behind that, so the CoM shift goes back, towards A_c T_c k_xi cm (less what the bias has caught
    up); with k_xi = 0 nothing moves."""
    for k in (0.0, 0.5):
        inst = Instance(fmus.fmi3)
        inst.initialize(values={"force_difference_gain": 0.0, "dcm_gain": k})
        try:
            for _ in range(100):
                inst.step(H)
            inst.set("com", [0.01, 0.0, 0.9])
            for _ in range(200):     # 1 s: the velocity's transient gone (10 T_c), the bias 18 % caught up (T_b 5 s)
                inst.step(H)
            dc = inst.get("com_offset")
            assert dc[1] == pytest.approx(0.0, abs=1e-15)
            if k == 0.0:
                assert dc[0] == pytest.approx(0.0, abs=1e-15)
            else:
                assert -0.5 * k * 0.01 < dc[0] < -0.7 * 0.5 * k * 0.01   # A_c T_c = 0.5
        finally:
            inst.free()


def test_dcm_share_presses_the_sole_the_robot_leans_onto(fmus):
    """Both soles carrying the same weight, the ZMP reference between them, the measured CoM 1 cm to the left
    of its reference: with dcm_share the split aims left of the middle, so the left sole is pressed (dz < 0);
    without it the split is the plan's, the forces already match it, and dz stays 0."""
    for share in (0.0, 1.0):
        inst = Instance(fmus.fmi3)
        inst.initialize(values={"com_admittance": 0.0, "dcm_gain": 0.5, "dcm_share": share})
        try:
            inst.set("left_foot_ref", [0, 0.085, 0, 1, 0, 0, 0])
            inst.set("right_foot_ref", [0, -0.085, 0, 1, 0, 0, 0])
            inst.set("left_foot_wrench", [0, 0, 450, 0, 0, 0])
            inst.set("right_foot_wrench", [0, 0, 450, 0, 0, 0])
            for _ in range(20):
                inst.step(H)
            inst.set("com", [0.0, 0.01, 0.9])
            for _ in range(100):                               # 0.5 s: the CoM velocity's transient gone (0.8^100)
                inst.step(H)
            if share == 0.0:
                assert inst.get("height_difference")[0] == 0.0 and inst.get("left_share")[0] == 0.5
            else:
                # xi - xi_ref = 1 cm: the aim 5 mm left, alpha = 0.5 + 0.005 / 0.17
                assert inst.get("left_share")[0] == pytest.approx(0.5 + 0.005 / 0.17, rel=1e-6)
                assert inst.get("height_difference")[0] < -1e-4
        finally:
            inst.free()


def test_feet_twists_are_the_references_velocity(fmus):
    """A sole reference moving at v and turning at w gives (v, w) on its twist output from the second step."""
    inst = Instance(fmus.fmi3)
    inst.initialize()
    v, w = np.array([0.3, -0.1, 0.05]), np.array([0.2, -0.4, 1.0])
    try:
        for k in range(5):
            t = k * H
            q = _quat_wxyz(pin.exp3(w * t) @ pin.exp3(np.array([0.1, 0, 0.3])))
            inst.set("left_foot_ref", np.r_[v * t + [0.1, 0.1, 0], q])
            inst.step(H)
            twist = inst.get("left_foot_vel_cmd")
            if k == 0:
                assert np.all(twist == 0.0)
            else:
                np.testing.assert_allclose(twist, np.r_[v, w], rtol=0, atol=1e-9)
        assert np.all(inst.get("right_foot_vel_cmd") == 0.0)
    finally:
        inst.free()
