"""Paper 003's Fig. 2-3 in MuJoCo: configs/free_floating_reach.toml (Talos floating under the wbc FMU, JLC /
HAND / FRIC of eq. 39, the left hand on a 4 s, 0.6 m sinusoid that leaves its reach). One 6 s run (both
infeasible intervals) read back from its traces, and a short one without eq. 38."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from cosot.models.robot import talos
from cosot.models.wbc import kernel as K
from cosot.models.wbc.reference import NumpyWbc
from cosot.orchestrator.api import load_system

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "free_floating_reach.toml"
EPS = 0.005            # the hand's threshold ε of eq. 38 (the wbc's default) [1/kg]
PAPER = [(0.2, 1.55), (4.2, 5.55)]   # the paper's infeasible intervals on its 24-joint robot [s]


class Traces:
    def __init__(self, result):
        self.r = result
        self.t = np.asarray(result.time)

    def __call__(self, name: str, n: int | None = None) -> np.ndarray:
        if n is None:
            return np.asarray(self.r[name])
        return np.column_stack([np.asarray(self.r[f"{name}[{i}]"]) for i in range(1, n + 1)])


def intervals(t, flag) -> list[tuple[float, float]]:
    """(first, last) time of each run of flag = 1."""
    edges = np.flatnonzero(np.diff(np.r_[0.0, flag, 0.0]))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[0::2], edges[1::2])]


@pytest.fixture(scope="module")
def run():
    result = load_system(CONFIG).run(stop_time=6.0)
    assert result.status == "ok", result.error
    tr = Traces(result)
    tr.hand = tr("robot.left_hand_pose", 7)[:, :3]
    tr.goal = tr("wbc.left_hand_goal", 3)
    tr.err = np.linalg.norm(tr.hand - tr.goal, axis=1)
    tr.err[0] = 0.0                    # before the first tick the wbc's goal output is still zero
    tr.feas, tr.flag = tr("wbc.feasibility[2]"), tr("wbc.infeasible[2]")
    tr.spans = intervals(tr.t, tr.flag)
    return tr


def test_infeasible_intervals_are_detected(run):
    """Twice the task becomes infeasible (eq. 37: the smallest eigenvalue of Λ_{hand|JLC}⁻¹ below ε), in the
    outward half of each period, for most of a second: Talos' (the paper's 24-joint robot: 0.2-1.55 s and
    4.2-5.55 s; reported, not asserted)."""
    spans = run.spans
    print("infeasible intervals [s]:", [(round(a, 3), round(b, 3)) for a, b in spans], "paper:", PAPER)
    assert len(spans) == 2, spans
    for (a, b), lo in zip(spans, (0.0, 4.0)):
        assert lo < a < b < lo + 2.0 and b - a > 0.5, (a, b)
    # the flag follows the measure: set below ε, cleared at 2ε (the port's hysteresis); sample 0 precedes the
    # first tick
    feas, flag = run.feas[1:], run.flag[1:]
    assert feas[flag > 0.5].min() < EPS and np.all(feas[flag < 0.5] >= EPS)


def test_the_hand_tracks_while_the_task_is_feasible(run):
    """Within 1 cm wherever the task is feasible, once the hand has caught up with the goal: at the start (the
    sinusoid starts at 0.94 m/s from a hand at rest: the error peaks at about 2/k_v = 67 ms) and after each
    infeasible interval (the goal is then up to 13 cm away, caught up at v_max = 0.3 m/s). A catch-up ends
    at the first instant after its error peak with the error below 1 cm; each takes less than 0.7 s."""
    t, err = run.t, run.err
    tracked = run.flag < 0.5
    peaks = [int(np.argmax(np.where(t < 0.2, err, 0.0)))] + [int(np.searchsorted(t, b)) for _, b in run.spans]
    catch_ups = []
    for k in peaks:
        later = k + np.flatnonzero(err[k:] < 0.01)
        assert later.size and t[later[0]] - t[k] < 0.7, (t[k], t[later[0]] if later.size else None)
        tracked[k:later[0]] = False
        catch_ups.append(round(float(t[later[0]] - t[k]), 3))
    tracked[:peaks[0]] = False
    print(f"tracking error while feasible: max {err[tracked].max() * 100:.3f} cm at {t[tracked][err[tracked].argmax()]:.3f} s, "
          f"{np.percentile(err[tracked], 99) * 100:.3f} cm (99 %) over {tracked.mean():.0%} of the "
          f"run; catch-ups {catch_ups} s")
    settled = tracked.copy()
    for k in peaks:   # 0.2 s after each catch-up: the tracking itself
        later = k + np.flatnonzero(err[k:] < 0.01)
        settled[later[0]:later[0] + 200] = False
    settled &= run.feas >= 2 * EPS  # and eq. 36 in full force (not in eq. 38's ramp, ε <= measure < 2ε)
    print(f"settled (0.2 s after each catch-up, measure >= 2 eps): max {err[settled].max() * 1000:.2f} mm at "
          f"{t[settled][err[settled].argmax()]:.3f} s")
    assert tracked.mean() > 0.4 and err[tracked].max() < 0.01 and err[settled].max() < 0.003


def test_the_hand_stops_at_the_closest_reachable_point(run):
    """Where eq. 38 applies (measure below ε), the error left in the directions the level still controls (U_r
    of eq. 37, computed by the numpy + pinocchio reference at the recorded states and S_violating) is below
    1 cm: the hand is at the point nearest the goal it can reach; the rest of the error, along U_n, reaches
    the paper's 0.13 m."""
    data = K.talos_data()
    spec = K.talos_spec(data)
    ref = NumpyWbc(data.model, data.frames, spec)
    base, twist, q, v = run("robot.base_pose", 7), run("robot.base_twist", 6), run("robot.q", 32), run("robot.v", 32)
    side = run("wbc.jlc_violating", 32)
    n = q.shape[1]
    worst_r = worst_n = 0.0
    for k in np.flatnonzero(run.feas[1:] < EPS)[::25] + 1:
        qq = talos.q_from_base_pose(base[k], q[k])
        vv = np.concatenate([talos.base_twist_local(qq, twist[k]), v[k]])
        rows = list(spec.hold_joints) + list(np.flatnonzero(side[k]))
        sel = np.zeros((len(spec.hold_joints) + spec.jlc_slots, n))
        for s, j in enumerate(rows):
            sel[s, j] = 1.0
        _, solved = ref.levels(qq, vv, 0.0, data.damping, [0.0, 0.0], 0.0, sel, np.zeros(sel.shape[0]),
                               [0.0, 1.0, 0.0], np.zeros(9), [1e-4, EPS, EPS], np.zeros(n))
        values, vectors = solved[2]["eigenvalues"], solved[2]["eigenvectors"]
        e = run.goal[k] - run.hand[k]
        worst_r = max(worst_r, np.linalg.norm(vectors[:, values >= EPS].T @ e))
        worst_n = max(worst_n, np.linalg.norm(vectors[:, values < EPS].T @ e))
    print(f"eq. 38 in force: |U_r^T e| <= {worst_r * 100:.2f} cm, |U_n^T e| up to {worst_n * 100:.1f} cm "
          f"(largest error {run.err[run.flag > 0.5].max() * 100:.1f} cm; paper 13 cm)")
    assert worst_r < 0.01 and worst_n > 0.08


def test_joint_limits_hold(run):
    """No joint (the grippers included) past its URDF limit by more than 0.01 rad; in each infeasible interval
    the elbow comes within 0.1 rad of its limit (the arm stretched) and is in S_violating."""
    q = run("robot.q", 32)
    lim = talos.joint_limits()
    over = np.maximum(q - lim.upper, lim.lower - q).max()
    elbow = talos.ACTUATED_JOINT_NAMES.index("arm_left_4_joint")
    print(f"worst limit excess {over:.4f} rad; elbow closest to its limit {lim.upper[elbow] - q[:, elbow].max():.4f}")
    assert over < 0.01
    for a, b in run.spans:
        inside = (run.t >= a) & (run.t <= b)
        assert q[inside, elbow].max() > lim.upper[elbow] - 0.1
        assert run("wbc.jlc_violating", 32)[inside, elbow].max() == 1.0


def test_momentum_is_conserved(run):
    """Floating with no gravity, the centroidal momentum stays zero (pinocchio at the recorded states): no
    torque of the wbc changes it (eq. 11-12)."""
    model = K.talos_data().model
    data = model.createData()
    base, twist, q, v = run("robot.base_pose", 7), run("robot.base_twist", 6), run("robot.q", 32), run("robot.v", 32)
    worst = 0.0
    for k in range(0, run.t.size, 50):
        qq = talos.q_from_base_pose(base[k], q[k])
        hg = pin.computeCentroidalMomentum(model, data, qq, np.concatenate([talos.base_twist_local(qq, twist[k]),
                                                                           v[k]]))
        worst = max(worst, np.abs(hg.linear).max(), np.abs(hg.angular).max())
    assert worst < 1e-4, worst


def test_eq_38_keeps_the_torques_bounded(run):
    """Through the singularity the torques stay finite, within 1.1 times each joint's effort limit while eq. 38
    is in force, and their peak over the run is a quarter or less of the same reach without eq. 38 (ε = 0:
    Λ's near-singular direction is inverted, 600 N m on this machine)."""
    tau = run("wbc.tau", 32)
    lim = talos.joint_limits()
    assert np.isfinite(tau).all()
    assert (np.abs(tau[1:][run.feas[1:] < EPS]) / lim.effort).max() < 1.1
    bare = load_system(CONFIG).run(stop_time=1.2, set={"wbc.left_hand_threshold": 0.0})
    assert bare.status == "ok", bare.error
    tau_bare = np.column_stack([np.asarray(bare[f"wbc.tau[{i}]"]) for i in range(1, 33)])
    print(f"peak |tau|: {np.abs(tau).max():.0f} N m with eq. 38, {np.abs(tau_bare).max():.0f} N m without")
    assert np.abs(tau).max() < 0.25 * np.abs(tau_bare).max()


# ---- Fig. 4-5: configs/reach_shoulder_limit.toml ----------------------------------------------------------

SHOULDER_CONFIG = CONFIG.parent / "reach_shoulder_limit.toml"


@pytest.fixture(scope="module")
def shoulder():
    result = load_system(SHOULDER_CONFIG).run(stop_time=1.5)
    assert result.status == "ok", result.error
    tr = Traces(result)
    tr.hand = tr("robot.right_hand_pose", 7)[:, :3]
    tr.goal = tr("wbc.right_hand_goal", 3)
    tr.err = np.linalg.norm(tr.hand - tr.goal, axis=1)
    tr.err[0] = np.inf                 # before the first tick
    return tr


def test_the_goal_is_reached_with_the_shoulder_on_its_limit(shoulder):
    """The right shoulder's lateral joint enters S_violating first and is held at its soft limit (within 2
    mrad) from then on (in S_violating until the goal is reached: released once nothing pushes it out); the
    hand reaches its goal (within 1 cm, then 1 mm) while the shoulder sits there; the
    task never becomes infeasible (its measure stays above 2ε) and no joint passes a limit by 0.01 rad.
    Reported against the paper's: limit at 0.5 s, goal at 0.7 s."""
    tr = shoulder
    lim = talos.joint_limits()
    joint = talos.ACTUATED_JOINT_NAMES.index("arm_right_2_joint")
    q = tr("robot.q", 32)
    soft = lim.upper[joint] - 0.05                                 # the wbc's jlc_margin
    held = tr("wbc.jlc_violating", 32)[:, joint]
    k_limit = int(np.argmax(held > 0.5))
    k_goal = int(np.argmax(tr.err < 0.01))
    print(f"shoulder in S_violating at {tr.t[k_limit]:.3f} s (within 2 mrad of its soft limit from "
          f"{tr.t[np.argmax(q[:, joint] > soft - 0.002)]:.3f} s), goal within 1 cm at {tr.t[k_goal]:.3f} s "
          "(paper: 0.5 s and 0.7 s)")
    assert 0 < k_limit < k_goal and tr.err[k_goal:].max() < 0.01 and tr.err[-1] < 0.001
    settled = tr.t >= tr.t[k_limit] + 0.2
    on_the_way = settled & (tr.t < tr.t[k_goal])
    assert held[on_the_way].mean() > 0.99      # held while the hand gets there (a tick's release at most)
    assert np.abs(q[settled, joint] - soft).max() < 0.002
    assert tr("wbc.infeasible[3]").max() == 0.0 and tr("wbc.feasibility[3]")[1:].min() > 2 * EPS
    assert np.maximum(q - lim.upper, lim.lower - q).max() < 0.01
