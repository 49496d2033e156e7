"""reports/walking.py on traces made by hand: the figures are what they should be."""

from __future__ import annotations

import numpy as np

from cosot.reports.walking import walking_figures


def _traces(offset=(0.0, 0.0), yaw=0.0):
    t = np.arange(0, 2.0, 0.005)
    n = len(t)
    tr = {}
    phase = np.where((t > 0.5) & (t < 1.0), 2.0, np.where((t > 1.2) & (t < 1.7), 1.0, 0.0))
    tr["pg.support_phase"] = phase
    zmp = np.column_stack([0.1 * t, 0.02 * np.sin(t)])
    for i in range(2):
        tr[f"pg.zmp_ref[{i + 1}]"] = zmp[:, i]
        tr[f"robot.zmp[{i + 1}]"] = zmp[:, i] + offset[i]
    for side, y in (("left", 0.085), ("right", -0.085)):
        planned = np.tile([0.0, y, 0.0, 1.0, 0.0, 0.0, 0.0], (n, 1))
        actual = planned.copy()
        actual[:, 0] += 0.004
        actual[:, 3], actual[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
        for i in range(7):
            tr[f"pg.{side}_foot_ref[{i + 1}]"] = planned[:, i]
            tr[f"robot.{side}_foot_pose[{i + 1}]"] = actual[:, i]
    tr["robot.fallen"] = np.zeros(n)
    # the swing foot is off the ground in single support; the right sole also unloads 50 ms early on (a weight
    # transfer's flicker, no step)
    tr["robot.contacts[1]"] = (phase != 2).astype(float)
    tr["robot.contacts[2]"] = ((phase != 1) & ~((t > 0.2) & (t < 0.25))).astype(float)
    return t, tr


def test_figures_of_hand_made_traces():
    t, tr = _traces(offset=(0.01, -0.02), yaw=0.03)
    f = walking_figures(t, tr)
    assert f["steps_taken"] == 2 and f["steps_planned"] == 2 and f["fell"] is False and f["fell_at"] is None
    assert abs(f["zmp_rms_x"] - 0.01) < 1e-12 and abs(f["zmp_rms_y"] - 0.02) < 1e-12
    assert abs(f["worst_footprint_error"] - 0.004) < 1e-12
    assert abs(f["worst_footprint_yaw_error"] - 0.03) < 1e-9


def test_no_figures_without_a_robot():
    t, tr = _traces()
    del tr["robot.fallen"]
    assert walking_figures(t, tr) is None


def test_support_margin_of_hand_made_soles():
    """Two 0.2 x 0.1 m soles 0.2 m apart (centres at y = +-0.1): the double-support polygon is their
    hull; one sole up, only the other counts; a yawed sole turns its rectangle."""
    from cosot.reports.walking import support_margin

    feet = [np.array([[0.0, 0.1, 0.0, 1.0, 0.0, 0.0, 0.0]] * 4), np.array([[0.0, -0.1, 0.0, 1.0, 0.0, 0.0, 0.0]] * 4)]
    zmp = np.array([[0.0, 0.0], [0.0, 0.0], [0.09, 0.1], [0.0, 0.3]])
    contacts = np.array([[1, 1], [1, 0], [1, 0], [0, 0]])
    m = support_margin(zmp, feet, contacts, sole=(0.2, 0.1))
    assert m[0] == np.float64(0.1)                         # the hull's x edges at +-0.1
    assert abs(m[1] + 0.05) < 1e-12                         # outside the left sole, 5 cm below its edge
    assert abs(m[2] - 0.01) < 1e-12                         # 1 cm behind the left sole's front edge
    assert np.isnan(m[3])
    yawed = [np.array([[0.0, 0.0, 0.0, np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]]), feet[1][:1]]
    # turned by 90 degrees the sole is 0.1 long along x: a point 0.06 ahead is 1 cm outside
    assert abs(support_margin(np.array([[0.06, 0.0]]), yawed, np.array([[1, 0]]), sole=(0.2, 0.1))[0] + 0.01) < 1e-12


def test_support_margin_all_at_once_equals_sample_by_sample():
    """support_margin works on every sample at once; each value is the per-sample hull and margin's
    (_hull, _margin) bit for bit: random stances, one or both soles down, ZMPs inside and outside,
    and the degenerate case of soles side by side at the same x and yaw (collinear corners)."""
    from cosot.reports.walking import TALOS_SOLE, _hull, _margin, _yaw, support_margin

    rng = np.random.default_rng(7)
    n = 600
    feet = []
    for y in (0.09, -0.09):
        pose = np.zeros((n, 7))
        pose[:, 0] = rng.uniform(-0.15, 0.15, n)
        pose[:, 1] = y + rng.uniform(-0.03, 0.03, n)
        yaw = rng.uniform(-0.3, 0.3, n)
        pose[:, 3], pose[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
        feet.append(pose)
    feet[1][:50, [0, 3, 6]] = feet[0][:50, [0, 3, 6]]        # side by side: corners exactly collinear
    feet[1][:50, 3], feet[1][:50, 6] = 1.0, 0.0
    feet[0][:50, 3], feet[0][:50, 6] = 1.0, 0.0
    contacts = rng.integers(0, 2, (n, 2))
    contacts[:100] = 1
    zmp = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.25, 0.25, n)])
    got = support_margin(zmp, feet, contacts)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * np.array(TALOS_SOLE) / 2
    for k in range(n):
        pts = []
        for foot, on in zip(feet, contacts[k]):
            if on:
                c, s = np.cos(_yaw(foot[k:k + 1, 3:]))[0], np.sin(_yaw(foot[k:k + 1, 3:]))[0]
                pts.append(foot[k, :2] + np.column_stack([c * half[:, 0] - s * half[:, 1], s * half[:, 0] + c * half[:, 1]]))
        want = _margin(zmp[k], _hull(np.vstack(pts))) if pts else np.nan
        assert (np.isnan(want) and np.isnan(got[k])) or got[k] == want, k


def test_steps_are_counted_from_the_contacts_until_a_fall():
    """Taken, not planned: a robot that falls after its first step took one step; without contacts in the traces
    the count is unknown (None), the plan's count stays."""
    t, tr = _traces()
    tr["robot.fallen"] = (t >= 1.1).astype(float)
    f = walking_figures(t, tr)
    assert f["steps_taken"] == 1 and f["steps_planned"] == 2 and f["fell"] and abs(f["fell_at"] - 1.1) < 1e-9
    del tr["robot.contacts[1]"], tr["robot.contacts[2]"]
    f = walking_figures(t, tr)
    assert f["steps_taken"] is None and f["steps_planned"] == 2
