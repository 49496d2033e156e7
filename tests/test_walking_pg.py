"""The pattern generator pg (paper 001 III): closed form, window, modification, correction, feet."""

from __future__ import annotations

import numpy as np
import pytest

from cosot.models.walking import parse_pg_commands, reference
from cosot.models.walking import pg
from cosot.models.walking.pose import compose
from cosot.models.walking.preview import PreviewFilter, cart_table, preview_gains
from cosot.models.walking.simulate import run_kernel

TICK = 0.005
W2 = 9.81 / pg.TALOS_COM_HEIGHT

# ten steps with turns and side steps, each relative to its support foot
TEN_STEPS = [
    (0.15, -0.17, 0.0), (0.15, 0.17, 0.1), (0.15, -0.19, 0.1), (0.10, 0.20, 0.15), (0.05, -0.21, 0.0),
    (0.0, 0.17, -0.1), (0.0, -0.25, -0.1), (0.0, 0.17, 0.0), (0.0, -0.25, 0.0), (-0.1, 0.17, 0.0),
]
FORWARD = [(0.2, -0.17, 0.0), (0.2, 0.17, 0.0)] * 3


@pytest.fixture(scope="module")
def fns():
    return pg.build_functions()


def run(fns, duration, commands=None, **params):
    p = pg.pg_parameter_vector(**params)
    t, Y, X = run_kernel(fns.init, fns.step, fns.output, p, duration, TICK, pg.U, commands, pg.Y, keep_states=True)
    return t, {name: Y[:, s] for name, s in pg.Y.slices.items()}, X, p


def stop_after(t_stop):
    return lambda t, y: {"stop_request": 1.0 if t >= t_stop else 0.0}


@pytest.fixture(scope="module")
def ten_steps(fns):
    return run(fns, 16.0, stop_after(8.0), initial_footprints=np.ravel(TEN_STEPS))


def fig2_commands(t_mod, landing, t_stop=4.5):
    def commands(t, y):
        return {"modify_request": 1.0 if t >= t_mod - 1e-9 else 0.0, "modified_footprint": landing,
                "stop_request": 1.0 if t >= t_stop else 0.0}
    return commands


@pytest.fixture(scope="module")
def fig2(fns):
    """Walking forward 0.2 m steps; at t = 2.4 s the landing of the swinging foot moves 0.15 m forward."""
    out = {}
    for corr in (0.0, 1.0):
        out[corr] = run(fns, 9.0, fig2_commands(2.4, [0.35, -0.17, 0.0]), initial_footprints=np.ravel(FORWARD),
                        initial_double_support_time=0.6, preview_correction=corr)
    out["plain"] = run(fns, 9.0, stop_after(4.5), initial_footprints=np.ravel(FORWARD),
                       initial_double_support_time=0.6, preview_correction=0.0)
    return out


# -- the window solve -------------------------------------------------------------------------

@pytest.mark.parametrize("m", [6, 7])
def test_window_solver_matches_numpy_reference(fns, m):
    rng = np.random.default_rng(7 + m)
    solver = fns.solve6 if m == 6 else fns.solve7
    w = np.sqrt(W2)
    for _ in range(5):
        T = rng.uniform(0.1, 0.9, m)
        T[-1] = rng.uniform(0.8, 2.0)
        Kx, Ky = rng.uniform(-0.3, 0.3, m + 1), rng.uniform(-0.2, 0.2, m + 1)
        s0 = rng.uniform(-0.2, 0.2, 8)
        A, V, W, _, _ = (np.array(v) for v in solver(T, Kx, Ky, s0, w))
        Ar, Vr, Wr, _ = reference.solve_window(T, Kx, Ky, s0, w)
        for got, want in ((V, Vr), (W, Wr), (A, Ar)):     # random windows can need large V, W: relative
            assert np.abs(got - want).max() < 1e-10 * max(1.0, np.abs(want).max())
        # the constraints of III-A, from the closed form
        for axis, K in enumerate((Kx, Ky)):
            ev = [lambda tau, j=j: reference.com_at(V[j, axis], W[j, axis], A[5 * j:5 * j + 5, axis], w, tau)
                  for j in range(m)]
            assert abs(ev[0](0)[0] - s0[4 * axis]) < 1e-10 and abs(ev[0](0)[1] - s0[4 * axis + 1]) < 1e-10
            assert abs(ev[0](0)[3] - s0[4 * axis + 2]) < 1e-10
            for j in range(m - 1):
                a, b = ev[j](T[j]), ev[j + 1](0)
                assert abs(a[0] - b[0]) < 1e-10 and abs(a[1] - b[1]) < 1e-10 and abs(a[3] - b[3]) < 1e-10
            end = ev[m - 1](T[-1])
            assert abs(end[0] - K[-1]) < 1e-10 and abs(end[1]) < 1e-10


# -- closed form, LIPM, continuity ------------------------------------------------------------

def test_lipm_consistency_every_tick(fns, ten_steps):
    t, y, X, p = ten_steps
    res = y["zmp_ref"] - (y["com"][:, :2] - y["com_acc"][:, :2] / W2)
    assert np.abs(res).max() < 1e-6
    # the closed-form acceleration against central differences of the closed form itself
    # (+-0.1 ms around every third tick, same state, correction left out)
    corr = pg.STATE.slices["corr"]
    u = np.zeros(pg.U.size)
    d = 1e-4
    worst = 0.0
    for n in range(0, len(t), 3):
        x = X[n].copy()
        x[corr] = 0.0
        c = [pg.Y.view(np.asarray(fns.output(t[n] + k * d, x, u, p)).ravel()) for k in (-1, 0, 1)]
        if not c[0]["walking"][0] == c[1]["walking"][0] == c[2]["walking"][0]:
            continue
        fd = (c[2]["com"][:2] - 2 * c[1]["com"][:2] + c[0]["com"][:2]) / d**2
        worst = max(worst, np.abs(fd - c[1]["com_acc"][:2]).max())
    assert worst < 1e-4
    # the whole output (correction included) against differences over ticks: the error is
    # h^2/12 c'''' with c'''' up to ~1e3 m/s^4 where a 0.1 s double support moves the ZMP 0.17 m
    c = y["com"][:, :2]
    fd = (c[2:] - 2 * c[1:-1] + c[:-2]) / TICK**2
    assert np.abs(fd - y["com_acc"][1:-1, :2]).max() < 5e-3
    fdv = (c[2:] - c[:-2]) / (2 * TICK)
    assert np.abs(fdv - y["com_vel"][1:-1, :2]).max() < 5e-4


def test_closed_form_matches_numpy_tick_reference(ten_steps):
    t, y, X, p = ten_steps
    ref = reference.TickReference(pg.STATE, pg.pg_parameter_values())
    got = np.array([ref(tt, xx) for tt, xx in zip(t[::7], X[::7])])
    assert np.abs(got[:, 0:2] - y["com"][::7, :2]).max() < 1e-9
    assert np.abs(got[:, 2:4] - y["com_vel"][::7, :2]).max() < 1e-9
    assert np.abs(got[:, 6:8] - y["zmp_ref"][::7]).max() < 1e-9


def _event_ticks(X):
    tb = X[:, pg.STATE.slices["tb"]]
    return [n for n in range(len(X) - 1) if np.any(tb[n + 1] != tb[n])]


def _jumps(fns, t, X, p):
    """CoM position/velocity of the old and the new plan at each replan tick (correction state left out)."""
    corr = pg.STATE.slices["corr"]
    u = np.zeros(pg.U.size)
    worst = 0.0
    events = _event_ticks(X)
    for n in events:
        a, b = X[n].copy(), X[n + 1].copy()
        a[corr] = 0.0
        b[corr] = 0.0
        ya = pg.Y.view(np.asarray(fns.output(t[n], a, u, p)).ravel())
        yb = pg.Y.view(np.asarray(fns.output(t[n], b, u, p)).ravel())
        for k in ("com", "com_vel", "zmp_ref"):
            worst = max(worst, np.abs(ya[k] - yb[k]).max())
    return worst, len(events)


def test_com_continuous_across_replans(fns, ten_steps, fig2):
    worst, n = _jumps(fns, *(ten_steps[0], ten_steps[2], ten_steps[3]))
    assert n >= 9 and worst < 1e-9          # the start and every step boundary until the stop
    t, y, X, p = fig2[1.0]
    worst, n = _jumps(fns, t, X, p)
    assert worst < 1e-9
    # with the correction running, the outputs themselves move only by one tick's motion
    step = np.abs(np.diff(y["com"][:, :2], axis=0)).max()
    assert step < 0.6 * TICK


# -- the support polygon ----------------------------------------------------------------------

def _corners(foot, size):
    x, y, z, qw, qx, qy, qz = foot
    th = 2 * np.arctan2(qz, qw)
    c, s = np.cos(th), np.sin(th)
    L, W = size[0] / 2, size[1] / 2
    return np.array([[x + c * a - s * b, y + s * a + c * b] for a, b in ((L, W), (-L, W), (-L, -W), (L, -W))])


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _hull(points):
    pts = sorted(map(tuple, points))
    def half(seq):
        h = []
        for p in seq:
            while len(h) >= 2 and _cross(np.subtract(h[-1], h[-2]), np.subtract(p, h[-2])) <= 0:
                h.pop()
            h.append(p)
        return h
    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _margin(point, hull):
    """Signed distance inside a counter-clockwise convex polygon (> 0 inside)."""
    d = np.inf
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        e = b - a
        d = min(d, _cross(e, point - a) / np.hypot(*e))
    return d


@pytest.mark.parametrize("corr", [0.0, 1.0])
def test_zmp_inside_support_polygon_ten_steps(fns, ten_steps, corr):
    if corr == 1.0:
        t, y, X, p = ten_steps
    else:
        t, y, X, p = run(fns, 16.0, stop_after(8.0), initial_footprints=np.ravel(TEN_STEPS), preview_correction=0.0)
    size = pg.pg_parameter_values()["sole_size"]
    worst = np.inf
    for n in range(len(t)):
        phase = y["support_phase"][n, 0]
        if phase == 1:
            poly = _hull(_corners(y["left_foot_ref"][n], size))
        elif phase == 2:
            poly = _hull(_corners(y["right_foot_ref"][n], size))
        else:
            poly = _hull(np.vstack([_corners(y["left_foot_ref"][n], size), _corners(y["right_foot_ref"][n], size)]))
        worst = min(worst, _margin(y["zmp_ref"][n], poly))
    assert worst > 0.0, f"ZMP leaves the support polygon by {-worst:.4f} m"
    # the plan walked all ten steps (and turned 0.15 rad net) and came to rest
    assert y["walking"][-1, 0] == 0
    fl, fr = y["left_foot_ref"][-1], y["right_foot_ref"][-1]
    assert abs(2 * np.arctan2(fl[6], fl[3]) - 0.15) < 1e-9
    np.testing.assert_allclose(y["com"][-1, :2], (fl[:2] + fr[:2]) / 2, atol=1e-6)


def test_feet_follow_the_footprints(ten_steps):
    t, y, X, p = ten_steps
    # chain the relative footprints from the initial feet: the right foot swings first (y < 0)
    feet = {"L": [0.0, 0.085, 0.0], "R": [0.0, -0.085, 0.0]}
    support, swing = "L", "R"
    landed = []
    for r in TEN_STEPS:
        feet[swing] = compose(feet[support], r)
        landed.append((swing, list(feet[swing])))
        support, swing = swing, support
    # the last steps before the stop may be on the spot: compare the first ten landings with the trace
    left = y["left_foot_ref"]
    right = y["right_foot_ref"]
    for side, f in landed:
        trace = left if side == "L" else right
        d = np.hypot(trace[:, 0] - f[0], trace[:, 1] - f[1])
        assert d.min() < 1e-9, f"the {side} foot never lands at {f}"
    # swing apex at step_height, feet on the ground in double support
    ds = y["support_phase"][:, 0] == 0
    assert np.abs(left[ds, 2]).max() < 1e-12 and np.abs(right[ds, 2]).max() < 1e-12
    assert abs(max(left[:, 2].max(), right[:, 2].max()) - 0.05) < 1e-3
    q = np.vstack([left[:, 3:], right[:, 3:]])
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() < 1e-12


# -- Fig. 2 and Fig. 3 ------------------------------------------------------------------------

def _ascii(t, series, labels, t0, t1, width=64, height=12):
    """A small text plot of a few series over [t0, t1]."""
    sel = (t >= t0) & (t <= t1)
    data = [s[sel] for s in series]
    lo = min(d.min() for d in data)
    hi = max(d.max() for d in data)
    grid = [[" "] * width for _ in range(height)]
    marks = "*o+#"
    for k, d in enumerate(data):
        for i, v in enumerate(d):
            col = int(i * (width - 1) / max(len(d) - 1, 1))
            row = int(round((hi - v) / max(hi - lo, 1e-12) * (height - 1)))
            grid[row][col] = marks[k]
    lines = [f"{hi:+.4f} |" + "".join(grid[0])]
    lines += ["        |" + "".join(r) for r in grid[1:-1]]
    lines += [f"{lo:+.4f} |" + "".join(grid[-1]), f"         t = {t0:.2f} .. {t1:.2f} s   "
              + "  ".join(f"{m} {lab}" for m, lab in zip(marks, labels))]
    return "\n".join(lines)


def test_fig2_landing_moved_15cm_forward(fns, fig2):
    t, y, X, p = fig2[0.0]
    tp, yp, _, _ = fig2["plain"]
    n = int(round(2.4 / TICK))
    assert y["modification_status"][n, 0] == 0 and y["modification_status"][n + 1, 0] == 1
    shift = y["time_shift"][n + 1, 0]
    assert 0.05 <= shift <= 0.4
    assert abs(shift / TICK - round(shift / TICK)) < 1e-9
    worst, _ = _jumps(fns, t, X, p)
    assert worst < 1e-9
    # every later footprint moved with the modified one (they are relative): 0.15 m further
    assert abs(y["left_foot_ref"][-1, 0] - yp["left_foot_ref"][-1, 0] - 0.15) < 1e-9
    assert abs(y["right_foot_ref"][-1, 0] - yp["right_foot_ref"][-1, 0] - 0.15) < 1e-9
    assert abs(y["right_foot_ref"][-1, 1] - yp["right_foot_ref"][-1, 1]) < 1e-9
    np.testing.assert_allclose(y["com"][-1, :2], (y["left_foot_ref"][-1, :2] + y["right_foot_ref"][-1, :2]) / 2,
                               atol=1e-6)
    print("\nFig. 2 (paper 001): landing moved 0.15 m forward at t = 2.4 s; accepted, time shift "
          f"{shift:.3f} s")
    print(_ascii(t, [yp["com"][:, 0], y["zmp_ref"][:, 0], y["com"][:, 0]],
                 ["CoM x (unmodified)", "ZMP x (modified)", "CoM x (modified)"], 1.5, 6.0))


def test_fig3_orthogonal_fluctuation_reduced_by_preview(fig2):
    t, y0, _, _ = fig2[0.0]
    _, y1, _, _ = fig2[1.0]
    window = (t >= 2.4) & (t <= 3.6)
    fl0 = (y0["zmp_ref"] - y0["zmp_ideal"])[:, 1]
    fl1 = (y1["zmp_ref"] - y1["zmp_ideal"])[:, 1]
    peak0, peak1 = np.abs(fl0[window]).max(), np.abs(fl1[window]).max()
    print(f"\nFig. 3 (paper 001): orthogonal (y) ZMP fluctuation after the change: peak {peak0 * 1e3:.2f} mm "
          f"without, {peak1 * 1e3:.2f} mm with the preview correction")
    print(_ascii(t, [fl0, fl1], ["ZMP_poly - ZMP_ideal (y)", "ZMP_final - ZMP_ideal (y)"], 2.3, 3.6))
    assert peak0 > 5e-3            # the time shift perturbs the orthogonal axis (III-C)
    assert peak1 < 0.9 * peak0


def test_too_late_modification_refused(fns, fig2):
    tp, yp, _, _ = fig2["plain"]
    # SS starts at 2.36 s and lasts 0.78 s: at 2.8 s only 0.34 s < 0.39 s are left
    t, y, X, p = run(fns, 9.0, fig2_commands(2.8, [0.35, -0.17, 0.0]), initial_footprints=np.ravel(FORWARD),
                     initial_double_support_time=0.6, preview_correction=0.0)
    n = int(round(2.8 / TICK))
    assert y["modification_status"][n + 1, 0] == -1
    for k in ("com", "zmp_ref", "left_foot_ref", "right_foot_ref", "support_phase"):
        assert np.abs(y[k] - yp[k]).max() < 1e-12
    # in double support a request is refused as well
    t, y, X, p = run(fns, 3.0, fig2_commands(2.3, [0.35, -0.17, 0.0]), initial_footprints=np.ravel(FORWARD),
                     initial_double_support_time=0.6)
    assert y["modification_status"][int(round(2.3 / TICK)) + 1, 0] == -2


def test_preview_correction_state_matches_numpy_filter(fig2):
    """The moment-table preview sums in the kernel equal the plain N-term sums."""
    t, y, X, p = fig2[1.0]
    values = pg.pg_parameter_values(initial_double_support_time=0.6)
    gains = preview_gains(pg.TALOS_COM_HEIGHT, 9.81, TICK, pg.NPREVIEW)
    S = [pg.STATE.view(x) for x in X]
    filt = [PreviewFilter(pg.TALOS_COM_HEIGHT, 9.81, TICK, gains) for _ in range(2)]
    j = np.arange(1, pg.NPREVIEW + 1) * TICK
    worst = 0.0
    for n in range(len(t) - 1):
        s = S[n + 1]   # the state after this tick's events holds the deviation used on this tick
        t0, T = s["dev_t"]
        for axis in range(2):
            d = -s["dev"][5 * axis: 5 * axis + 5]
            def r(tau):
                tau = np.atleast_1d(tau)
                return np.where((tau >= -1e-9) & (tau < T - 1e-9), np.polynomial.polynomial.polyval(tau, d), 0.0)
            tau0 = t[n] - t0
            filt[axis].step(float(r(tau0)[0]), r(tau0 + j), r(tau0 + j - TICK))
            worst = max(worst, np.abs(filt[axis].x - s["corr"][7 * axis: 7 * axis + 3]).max())
    assert worst < 1e-9


def test_incremental_preview_reaches_finite_horizon_optimum():
    """A reference step appearing 0.3 s ahead: the filter's ZMP is the least-squares optimum's."""
    zc, g, h, H = 0.8767, 9.81, 0.005, 800
    A, B, C = cart_table(zc, g, h)
    gains = preview_gains(zc, g, h, 320)
    r = np.where(np.arange(H + 400) * h >= 0.3, 0.1, 0.0)
    f = PreviewFilter(zc, g, h, gains)
    z = []
    for k in range(H):
        z.append(C @ f.x)
        f.step(r[k], r[k + 1:k + 321], r[k:k + 320])
    # least squares on the jerk increments over H ticks
    markov, An = np.zeros(H), np.eye(3)
    for n in range(H):
        markov[n] = C @ An @ B
        An = A @ An
    lag = np.subtract.outer(np.arange(H), np.arange(H))
    G = np.where(lag >= 0, markov[np.clip(lag, 0, None)], 0.0)      # p(k+1) from u(0..k)
    M = G @ np.tril(np.ones((H, H)))
    du = np.linalg.lstsq(np.vstack([M, 1e-3 * np.eye(H)]), np.concatenate([r[1:H + 1], np.zeros(H)]), rcond=None)[0]
    zq = M @ du
    assert abs(min(z) - zq.min()) < 1e-3 and abs(min(z)) < 0.09     # no kick: the summed form gives -1.35 m


# -- stepping on the spot, stop, queue -------------------------------------------------------

def test_steps_on_the_spot_without_footprints(fns):
    t, y, X, p = run(fns, 8.0, initial_footprints=[0.0, 0.17, 0.0])
    assert y["walking"][-1, 0] == 1
    left, right = y["left_foot_ref"], y["right_foot_ref"]
    assert np.abs(left[:, :2] - [0.0, 0.085]).max() < 1e-9 and np.abs(right[:, :2] - [0.0, -0.085]).max() < 1e-9
    assert left[:, 2].max() > 0.04 and right[:, 2].max() > 0.04      # both feet lift in turn
    assert y["step_begin"][:, 0].sum() >= 4
    phases = set(y["support_phase"][:, 0])
    assert phases == {0.0, 1.0, 2.0}


def test_footprints_pushed_at_step_begin(fns):
    """The decider's loop: a footprint pushed on each step_begin tick walks the robot forward."""
    def commands(t, y):
        go = y["step_begin"][0] > 0.5 or t == 0.0
        side = 1.0 if y["support_phase"][0] == 2 else -1.0
        return {"step_request": 1.0 if go else 0.0, "next_footprint": [0.1, 0.17 * side if t > 0 else 0.17, 0.0]}
    t, y, X, p = run(fns, 8.0, commands)
    assert y["walking"][-1, 0] == 1
    assert y["com"][-1, 0] > 0.3
    assert np.abs(y["left_foot_ref"][:, 1] - 0.085).max() < 1e-9      # no crossing: sides stay consistent


def test_stopping_ends_at_rest(fig2):
    t, y, X, p = fig2["plain"]
    assert y["walking"][:, 0].max() == 1 and y["walking"][-1, 0] == 0
    assert np.abs(y["com_vel"][-1]).max() < 1e-9
    np.testing.assert_allclose(y["zmp_ref"][-1], y["com"][-1, :2], atol=1e-6)


# -- parameters and commands ------------------------------------------------------------------

def test_parse_pg_commands():
    got = parse_pg_commands(":singlesupporttime 0.780 :doublesupporttime 0.1 :stepheight 0.04 "
                            ":previewcorrection off :stepseq 0 -0.17 0 0.2 0.17 0")
    assert got == {"single_support_time": 0.78, "double_support_time": 0.1, "step_height": 0.04,
                   "preview_correction": 0.0, "initial_footprints": [0, -0.17, 0, 0.2, 0.17, 0]}
    values = pg.pg_parameter_values(**got)
    assert values["initial_footprint_count"][0] == 2
    full = pg.pg_parameter_values(initial_footprints=[0.1, 0.0, 0.0] * pg.NQ)   # a full queue counts too
    assert full["initial_footprint_count"][0] == pg.NQ
    with pytest.raises(ValueError, match="unknown pattern generator command ':walkfast'"):
        parse_pg_commands(":singlesupporttime 0.78 :walkfast 2")
    with pytest.raises(ValueError, match="takes 1 value"):
        parse_pg_commands(":singlesupporttime")
    with pytest.raises(ValueError, match="not a number"):
        parse_pg_commands(":comheight high")
    with pytest.raises(ValueError, match="triples"):
        parse_pg_commands(":stepseq 0 0.17")


def test_parameter_checks():
    with pytest.raises(ValueError, match="whole number of ticks"):
        pg.pg_parameter_values(single_support_time=0.777)
    with pytest.raises(ValueError, match="no parameter named"):
        pg.pg_parameter_values(singlesupport=0.7)
    with pytest.raises(ValueError, match="outside"):
        pg.pg_parameter_values(com_height=-1.0)
    v = pg.pg_parameter_values(com_height=0.7)
    assert v["preview_gain_integral"][0] != pg.pg_parameter_values()["preview_gain_integral"][0]


def test_entity_description():
    e = pg.pattern_generator_entity()
    assert e.name == "pg" and e.nx == pg.STATE.size
    assert [p.name for p in e.outputs][:4] == ["com", "com_vel", "com_acc", "zmp_ref"]
    assert e.kernel.step.name() == "pg_step" and e.kernel.init.name() == "pg_init"
    p = e.vector("parameters")
    assert p.size == pg.PARAM.size
    # no output depends directly on an input
    assert e.kernel.output.jac_sparsity(0, 2).nnz() == 0
