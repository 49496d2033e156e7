"""The walking stack of Talos (paper 001 VI-A) as the ``sot`` kernel, evaluated in Python.

* priority, the defining property of eq. 8-9: at 100 seeded random configurations
  with random references, adding or changing lower-priority tasks leaves J_i dq of
  every higher (feasible) task unchanged; with the projector damping on, how much
  lower tasks leak into higher ones;
* eq. 4 exactly for feasible tasks, and the exponential decay e0 exp(-lambda t) in a
  kinematic loop (1 ms, the command fed back as the measurement);
* the kernel against the numpy + pinocchio reference (both stack files);
* infeasible and conflicting tasks, activations, open/closed loop, the joint clamp;
* the stack description file and its error messages.
"""

from __future__ import annotations

import textwrap

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from cosot.models.robot import talos
from cosot.models.sot import STACKS, StackFileError, load_entity, load_stack, walking_entity
from cosot.models.sot.reference import NumpyStack, random_configurations

N_PRIORITY = 100
TASKS = ["left_foot", "right_foot", "com", "waist", "right_hand", "left_hand", "posture"]


@pytest.fixture(scope="module")
def entity():
    return walking_entity()


@pytest.fixture(scope="module")
def diagnostics(entity):
    return entity.extra["stack"].control_function("diag", diagnostics=True)


@pytest.fixture(scope="module")
def mdl():
    return talos.model()


def _inputs(entity, q, **values):
    u = entity.vector("inputs", **values)
    view = entity.extra["input_layout"].view(u)
    view["base_pose"][:] = talos.base_pose_from_q(q)
    view["q"][:] = q[7:]
    return u


def _random_references(stack, robot, q, rng, scale=1.0):
    """Every source near its value at q: poses moved by ~5 cm and ~0.1 rad, rates random."""
    values = {}
    for kind in ("input", "parameter"):
        for src in stack.sources(kind):
            values[src.name] = np.array(src.start, float)
    for st in stack.tasks:
        for f, b in zip(st.task.features, st.bindings):
            ref = f.current_reference(robot, q)
            if f.kind == "pose":
                ref[0:3] += rng.normal(scale=0.05 * scale, size=3)
                quat = pin.Quaternion(pin.Quaternion(*ref[3:7]).matrix() @ pin.exp3(rng.normal(scale=0.1 * scale, size=3)))
                ref[3:7] = [quat.w, quat.x, quat.y, quat.z]
            else:
                ref = ref + rng.normal(scale=0.03 * scale, size=ref.size)
            values[b.reference.name] = ref
            if b.velocity is not None:
                values[b.velocity.name] = rng.normal(scale=0.1 * scale, size=b.velocity.size)
    return values


def _call(fn, stack, q, values, gains, active, mu, mu_p):
    out = fn(q=q, gains=gains, active=active, damping=mu, projector_damping=mu_p, **values)
    return {k: np.array(v) for k, v in out.items()}


def test_walking_stack_is_paper_001s_task_set(entity):
    stack = entity.extra["stack"]
    assert stack.task_names == TASKS
    kinds = [[f.kind for f in st.task.features] for st in stack.tasks]
    assert kinds == [["pose"], ["pose"], ["com"], ["waist"], ["pose"], ["pose"], ["posture"]]
    assert [st.task.features[0].frame for st in stack.tasks[:2]] == ["left_sole", "right_sole"]
    assert [st.task.features[0].frame for st in stack.tasks[4:6]] == ["right_hand", "left_hand"]
    names = [p.name for p in entity.inputs]
    assert names[:2] == ["base_pose", "q"] and {"com_ref", "com_vel", "left_foot_ref", "right_hand_ref"} <= set(names)
    assert [f"{t}_active" for t in TASKS] == names[-7:]
    assert {p.name for p in entity.outputs} == {"q_des", "base_pose_des", "dq", "task_errors", "error"}
    params = {p.name for p in entity.parameters}
    assert {"damping", "projector_damping", "close_loop", "waist_height", "posture_ref"} <= params
    assert {f"{t}_gain" for t in TASKS} <= params
    print("\n" + stack.describe())


def test_start_values_hold_half_sitting(entity):
    """Every reference starts at the feature's value at half-sitting: zero error, zero dq."""
    q0 = talos.half_sitting()
    x0 = np.array(entity.kernel.init(entity.vector("parameters"))).ravel()
    x1 = np.array(entity.kernel.step(0.0, 0.005, x0, _inputs(entity, q0), entity.vector("parameters"))).ravel()
    state = entity.extra["state_layout"].view(x1)
    assert np.abs(state["dq"]).max() < 1e-12 and np.abs(state["error"]).max() < 1e-12
    np.testing.assert_allclose(state["q_cmd"], q0[7:], atol=1e-14)


def test_priority_lower_tasks_leave_higher_ones_unchanged(entity, diagnostics, mdl):
    """Exact projectors (mu_P = 0), damping 1e-2 on each level's own solution only."""
    stack, robot = entity.extra["stack"], entity.extra["stack"].robot
    rng = np.random.default_rng(20)
    gains = np.array([10.0, 10, 10, 10, 5, 5, 1])
    worst, skipped, checked = 0.0, 0, 0
    leaks: dict[float, list[float]] = {mu_p: [] for mu_p in (1e-6, 1e-5, 1e-4, 1e-3, 1e-2)}
    for q in random_configurations(mdl, N_PRIORITY, seed=21):
        values = _random_references(stack, robot, q, rng)
        full = _call(diagnostics, stack, q, values, gains, np.ones(7), 1e-2, 0.0)
        sigma2 = [np.linalg.eigvalsh(full[f"{t}_Z"]).min() for t in TASKS[:-1]]
        if min(sigma2) < 1e-8:        # a higher level is (nearly) singular: priority is not defined
            skipped += 1
            continue
        other = _random_references(stack, robot, q, rng)
        for cut in range(1, 7):        # tasks [0, cut) are the higher ones
            active = np.array([1.0 if i < cut else 0.0 for i in range(7)])
            alone = _call(diagnostics, stack, q, values, gains, active, 1e-2, 0.0)["dq"].ravel()
            # the lower tasks changed: other references and gains
            changed_values = {k: (other[k] if _lower(stack, k, cut) else v) for k, v in values.items()}
            changed_gains = np.where(np.arange(7) < cut, gains, rng.uniform(0.5, 20.0, 7))
            changed = _call(diagnostics, stack, q, changed_values, changed_gains, np.ones(7), 1e-2, 0.0)["dq"].ravel()
            for i in range(cut):
                jac = full[f"{TASKS[i]}_J"]
                scale = max(1.0, np.abs(full[f"{TASKS[i]}_rate"]).max())
                worst = max(worst, np.abs(jac @ (full["dq"].ravel() - alone)).max() / scale,
                            np.abs(jac @ (changed - alone)).max() / scale)
                checked += 1
        for mu_p in leaks:
            damped = _call(diagnostics, stack, q, values, gains, np.ones(7), 1e-2, mu_p)
            for cut in range(1, 7):
                active = np.array([1.0 if i < cut else 0.0 for i in range(7)])
                alone = _call(diagnostics, stack, q, values, gains, active, 1e-2, mu_p)["dq"].ravel()
                for i in range(cut):
                    jac = damped[f"{TASKS[i]}_J"]
                    rate = damped[f"{TASKS[i]}_rate"].ravel()
                    leak = np.abs(jac @ (damped["dq"].ravel() - alone)).max() / max(1e-3, np.abs(rate).max())
                    leaks[mu_p].append(leak)
    print(f"\npriority: {checked} checks on {N_PRIORITY - skipped} configurations ({skipped} skipped as "
          f"singular), worst change of J_i dq of a higher task: {worst:.1e} (relative to |de*_i|)")
    print("leak of the lower tasks into the higher ones with damped projectors (mu = 1e-2):")
    for mu_p, leak in leaks.items():
        print(f"  mu_P = {mu_p:.0e}: |J_i (dq - dq_i)| / |de*_i|: median {np.median(leak):.1e}, "
              f"95 % {np.percentile(leak, 95):.1e}, max {max(leak):.1e}")
    assert skipped < N_PRIORITY // 10
    assert worst < 1e-9


def _lower(stack, source_name, cut):
    """True if the source feeds only tasks at or below ``cut``."""
    users = [k for k, st in enumerate(stack.tasks) for b in st.bindings
             if source_name in (b.reference.name, None if b.velocity is None else b.velocity.name)]
    return bool(users) and min(users) >= cut


def test_feasible_tasks_get_exactly_eq_4(entity, diagnostics, mdl):
    """Without damping, every task of a feasible stack gets J dq = -lambda e + ff exactly."""
    stack, robot = entity.extra["stack"], entity.extra["stack"].robot
    rng = np.random.default_rng(22)
    gains = np.array([10.0, 10, 10, 10, 5, 5, 1])
    worst = 0.0
    for q in random_configurations(mdl, 20, seed=23):
        values = _random_references(stack, robot, q, rng)
        for active in (np.eye(7)[2], np.eye(7)[4], np.array([1, 1, 1, 1, 1, 1, 0.0])):
            out = _call(diagnostics, stack, q, values, gains, active, 0.0, 0.0)
            for i in np.flatnonzero(active):
                got = out[f"{TASKS[i]}_J"] @ out["dq"].ravel()
                want = out[f"{TASKS[i]}_rate"].ravel()
                worst = max(worst, np.abs(got - want).max() / max(1.0, np.abs(want).max()))
    assert worst < 1e-9, worst


def _loop(entity, q, steps, h, p, values=None, on_step=None):
    """Kinematic loop: the command (joints and base) is fed back as the measurement."""
    step = entity.kernel.step
    X, U = entity.extra["state_layout"], entity.extra["input_layout"]
    x = np.array(entity.kernel.init(p)).ravel()
    u = _inputs(entity, q, **(values or {}))
    history = []
    for k in range(steps):
        if on_step is not None:
            on_step(k, u)
        x = np.array(step(k * h, h, x, u, p)).ravel()
        xs = X.view(x)
        U.view(u)["q"][:] = xs["q_cmd"]
        U.view(u)["base_pose"][:] = xs["base_cmd"]
        history.append(x.copy())
    return np.array(history)


def test_kinematic_loop_errors_decay_as_exp_minus_lambda_t(entity):
    """CoM moved by 2.5 cm (lambda 2/s) and the right hand by 5 cm (lambda 3/s) while the feet,
    waist and left hand hold: each error follows e0 exp(-lambda t) within 1 % over 5 / lambda
    (explicit integration at h = 1 ms lags the exponential by about 5 lambda h / 2 there)."""
    stack = entity.extra["stack"]
    q0 = talos.half_sitting()
    com0 = np.array([s.start for s in stack.sources("input") if s.name == "com_ref"][0])
    hand0 = np.array([s.start for s in stack.sources("input") if s.name == "right_hand_ref"][0])
    # the CoM moves sideways and forward only: with the waist height held, a CoM height change is
    # the near-conflict direction of the stack (sigma ~ 0.014 at half-sitting)
    values = {"com_ref": com0 + [0.02, 0.015, 0.0], "right_hand_ref": hand0 + [0.03, 0.03, 0.02, 0, 0, 0, 0],
              "posture_active": 0.0}
    p = entity.vector("parameters", damping=0.0, projector_damping=0.0, com_gain=2.0, right_hand_gain=3.0)
    h, steps = 1e-3, 2500
    hist = _loop(entity, q0, steps, h, p, values)
    norms = hist[:, entity.extra["state_layout"].slices["task_errors"]]
    t = np.arange(steps) * h    # the error stored at step k is the one seen at t_k
    for task, lam in (("com", 2.0), ("right_hand", 3.0)):
        i = TASKS.index(task)
        e = norms[:, i]
        horizon = t <= 5 / lam
        ratio = e[horizon] / (e[0] * np.exp(-lam * t[horizon]))
        print(f"\n{task}: e0 = {e[0]:.4f}, worst |e / (e0 exp(-lambda t)) - 1| over 5/lambda = "
              f"{np.abs(ratio - 1).max():.2e}")
        assert np.abs(ratio - 1).max() < 0.01
    for task in ("left_foot", "right_foot", "waist", "left_hand"):
        assert norms[:, TASKS.index(task)].max() < 1e-5     # held (second-order drift only)


def test_kernel_matches_the_numpy_pinocchio_reference(mdl):
    for stack_file in ("walking.toml", "walking_force.toml"):
        entity = load_entity(STACKS / stack_file)
        stack = entity.extra["stack"]
        ref = NumpyStack(stack, mdl)
        rng = np.random.default_rng(24)
        X = entity.extra["state_layout"]
        worst = 0.0
        for k, q in enumerate(random_configurations(mdl, 15, seed=25)):
            values = _random_references(stack, stack.robot, q, rng)
            u = _inputs(entity, q, **{n: v for n, v in values.items() if n in entity.extra["input_layout"].slices})
            params = {n: v for n, v in values.items() if n in entity.extra["parameter_layout"].slices}
            for mu, mu_p in ((1e-2, 0.0), (1e-2, 1e-5), (0.05, 1e-3)):
                p = entity.vector("parameters", damping=mu, projector_damping=mu_p, close_loop=float(k % 2),
                                  base_open_loop=float(k % 3 == 0), **params)
                x0 = np.array(entity.kernel.init(p)).ravel()
                # the first tick (from the measured state) and a second one (from the command)
                x1 = ref.step(entity, x0, u, p, 0.005)
                for x in (x0, x1):
                    got = X.view(np.array(entity.kernel.step(0.0, 0.005, x, u, p)).ravel())
                    want = X.view(ref.step(entity, x, u, p, 0.005))
                    for key in ("dq", "q_cmd", "base_cmd", "error", "task_errors"):
                        scale = max(1.0, np.abs(want[key]).max())
                        worst = max(worst, np.abs(got[key] - want[key]).max() / scale)
        print(f"\n{stack_file}: casadi vs numpy/pinocchio, worst relative difference {worst:.1e}")
        assert worst < 1e-9


def test_infeasible_target_gives_bounded_motion_and_keeps_priority(entity):
    """The right hand asked 1.5 m ahead (out of reach): the arm stretches to its singularity,
    nothing is NaN and dq stays bounded -- by |de*| / (2 mu) from the damping alone, by the
    joint speed limits with the default scaling -- and the feet, CoM and waist keep their
    references (to a few mm: the motion's second-order drift, and joints held at their limits)."""
    stack = entity.extra["stack"]
    q0 = talos.half_sitting()
    hand0 = np.array([s.start for s in stack.sources("input") if s.name == "right_hand_ref"][0])
    far = {"right_hand_ref": hand0 + [1.5, 0, 0.3, 0, 0, 0, 0]}
    X = entity.extra["state_layout"]
    lim = talos.joint_limits()
    print()
    for scaled in (0.0, 1.0):
        hist = _loop(entity, q0, 600, 0.005, entity.vector("parameters", scale_to_velocity_limits=scaled), far)
        dq = hist[:, X.slices["dq"]]
        norms = hist[:, X.slices["task_errors"]]
        q_cmd = hist[:, X.slices["q_cmd"]]
        assert np.isfinite(hist).all()
        assert (q_cmd >= lim.lower - 1e-12).all() and (q_cmd <= lim.upper + 1e-12).all()
        rate = 5.0 * norms[:, 4].max()
        print(f"out of reach, velocity scaling {'on' if scaled else 'off'}: max |dq| = {np.abs(dq).max():.2f} "
              f"(bound |de*|/(2 mu) = {rate / 0.02:.0f}), right hand error {norms[0, 4]:.2f} -> {norms[-1, 4]:.2f}, "
              f"feet/CoM/waist worst error {norms[:, :4].max():.1e}")
        assert np.abs(dq).max() <= rate / (2 * 1e-2)
        if scaled:
            assert (np.abs(dq[:, 6:]) <= lim.velocity * (1 + 1e-12)).all()
            assert norms[-1, 4] > 1.0                      # it cannot get there
            assert norms[:, :4].max() < 1e-2               # the higher tasks are kept


def test_joint_limits_task_on_top_keeps_the_stack_out_of_the_limits(tmp_path):
    """The walking stack with the joint-limit task first (stacks/walking_limits.toml): with the
    hand out of reach, joints stay off their limits and the feet, CoM and waist hold to 0.5 mm."""
    entity = load_entity(STACKS / "walking_limits.toml")
    stack = entity.extra["stack"]
    assert stack.task_names[0] == "joint_limits"
    hand0 = np.array([s.start for s in stack.sources("input") if s.name == "right_hand_ref"][0])
    hist = _loop(entity, talos.half_sitting(), 600, 0.005, entity.vector("parameters"),
                 {"right_hand_ref": hand0 + [1.5, 0, 0.3, 0, 0, 0, 0]})
    norms = hist[:, entity.extra["state_layout"].slices["task_errors"]]
    print(f"\nwith the joint-limit task: feet/CoM/waist worst error {norms[:, 1:5].max():.1e}, "
          f"hand error -> {norms[-1, 5]:.2f}, deepest penetration into a limit buffer {norms[:, 0].max():.3f} rad")
    assert np.isfinite(hist).all()
    assert norms[:, 1:5].max() < 5e-4


def test_conflicting_tasks_stay_bounded(tmp_path):
    """Two CoM tasks with different targets: the second gets nothing the first does not allow."""
    text = (STACKS / "walking.toml").read_text().replace(
        '[[tasks]]\nname = "waist"',
        '[[tasks]]\nname = "com_again"\ngain = 10.0\n[[tasks.features]]\ntype = "com"\n'
        'parameter = "com_again_ref"\nstart = [0.3, 0.3, 0.5]\n\n[[tasks]]\nname = "waist"')
    path = tmp_path / "conflict.toml"
    path.write_text(text)
    entity = load_entity(path)
    names = entity.extra["stack"].task_names
    assert names[3] == "com_again"
    q0 = talos.half_sitting()
    hist = _loop(entity, q0, 200, 0.005, entity.vector("parameters"))
    norms = hist[:, entity.extra["state_layout"].slices["task_errors"]]
    assert np.isfinite(hist).all()
    assert norms[:, names.index("com")].max() < 1e-6
    assert norms[-1, names.index("com_again")] > 0.3


def test_deactivating_a_task_takes_effect_at_the_next_step(entity, mdl):
    stack = entity.extra["stack"]
    ref = NumpyStack(stack, mdl)
    q0 = talos.half_sitting()
    hand0 = np.array([s.start for s in stack.sources("input") if s.name == "left_hand_ref"][0])
    values = {"left_hand_ref": hand0 + [0.05, 0.05, 0.05, 0, 0, 0, 0]}
    p = entity.vector("parameters")
    X = entity.extra["state_layout"]
    seen = []

    def switch(k, u):
        if k == 10:
            entity.extra["input_layout"].view(u)["left_hand_active"][:] = 0.0
        seen.append(u.copy())

    hist = _loop(entity, q0, 20, 0.005, p, values, switch)
    dq = hist[:, X.slices["dq"]]
    # the step that saw left_hand_active = 0 already excludes the task: it equals the reference without it
    x_before = hist[9]
    want = X.view(ref.step(entity, x_before, seen[10], p, 0.005))
    np.testing.assert_allclose(dq[10], want["dq"], atol=1e-9)
    active_step = X.view(ref.step(entity, x_before, seen[9], p, 0.005))
    assert np.abs(dq[10] - active_step["dq"]).max() > 1e-3
    # and the output at the next instant shows it
    y = np.array(entity.kernel.output(0.0, hist[10], seen[10], p)).ravel()
    np.testing.assert_array_equal(y[entity.extra["output_layout"].slices["dq"]], dq[10])


def test_open_and_closed_loop_integrate_from_the_right_configuration(entity):
    q0 = talos.half_sitting()
    X = entity.extra["state_layout"]
    step = entity.kernel.step
    x0 = np.array(entity.kernel.init(entity.vector("parameters"))).ravel()
    measured = q0.copy()
    measured[7:] += 0.01
    for close in (0.0, 1.0):
        p = entity.vector("parameters", close_loop=close, clamp_joint_limits=0.0)
        x1 = np.array(step(0.0, 0.005, x0, _inputs(entity, measured), p)).ravel()
        # the first tick starts from the measured joints in both modes
        dq1 = X.view(x1)["dq"]
        np.testing.assert_allclose(X.view(x1)["q_cmd"], measured[7:] + 0.005 * dq1[6:], atol=1e-14)
        other = measured.copy()
        other[7:] -= 0.02
        x2 = np.array(step(0.005, 0.005, x1, _inputs(entity, other), p)).ravel()
        start = other[7:] if close else X.view(x1)["q_cmd"]
        np.testing.assert_allclose(X.view(x2)["q_cmd"], start + 0.005 * X.view(x2)["dq"][6:], atol=1e-14)


def test_base_open_loop_never_reads_the_measured_state(entity):
    """base_open_loop = 1: the kinematic loop starts from base_pose_init and q_init and then integrates
    its own base and joints; whatever the robot measures does not change a bit of the command."""
    q0 = talos.half_sitting()
    base0 = talos.base_pose_from_q(q0) + np.r_[0.003, -0.002, 0.001, 0, 0, 0, 0]
    p = entity.vector("parameters", base_open_loop=1.0, base_pose_init=base0, q_init=q0[7:] + 0.01,
                      clamp_joint_limits=0.0)
    u_a = _inputs(entity, q0)
    far = q0.copy()
    far[:3] += [0.05, 0.02, -0.01]
    far[7:] -= 0.03
    u_b = _inputs(entity, far)
    xa = xb = np.array(entity.kernel.init(p)).ravel()
    X = entity.extra["state_layout"]
    for k in range(3):
        xa = np.array(entity.kernel.step(k * 0.005, 0.005, xa, u_a, p)).ravel()
        xb = np.array(entity.kernel.step(k * 0.005, 0.005, xb, u_b, p)).ravel()
        np.testing.assert_array_equal(xa, xb)
    # and it is the loop that starts at (base0, q_init): its first dq integrates from there
    x1 = X.view(np.array(entity.kernel.step(0.0, 0.005, np.array(entity.kernel.init(p)).ravel(), u_a, p)).ravel())
    np.testing.assert_allclose(x1["q_cmd"], q0[7:] + 0.01 + 0.005 * x1["dq"][6:], atol=1e-14)
    # with the measured base instead (the default), the same inputs give another command
    p_measured = entity.vector("parameters", base_pose_init=base0, q_init=q0[7:] + 0.01)
    xm = np.array(entity.kernel.step(0.0, 0.005, np.array(entity.kernel.init(p_measured)).ravel(), u_b, p_measured))
    assert np.abs(X.view(xm.ravel())["q_cmd"] - x1["q_cmd"]).max() > 1e-4


def test_outputs_hold_the_last_tick_and_init_sets_the_command(entity):
    p = entity.vector("parameters", q_init=np.full(32, 0.1))
    x0 = np.array(entity.kernel.init(p)).ravel()
    u = entity.vector("inputs")
    y0 = entity.split("outputs", np.array(entity.kernel.output(0.0, x0, u, p)).ravel())
    np.testing.assert_array_equal(y0["q_des"], np.full(32, 0.1))
    assert not y0["dq"].any()
    jac = cs.jacobian(entity.kernel.output(cs.SX.sym("t"), cs.SX.sym("x", entity.nx),
                                           cs.SX.sym("u", len(u)), cs.SX.sym("p", len(p))),
                      cs.SX.sym("u", len(u)))
    assert jac.nnz() == 0       # no direct feedthrough


def test_posture_beyond_the_limits_is_clamped(entity):
    lim = talos.joint_limits()
    posture = lim.upper + 0.3
    p = entity.vector("parameters", posture_ref=posture, posture_gain=50.0)
    hist = _loop(entity, talos.half_sitting(), 100, 0.005, p)
    q_cmd = hist[:, entity.extra["state_layout"].slices["q_cmd"]]
    assert (q_cmd <= lim.upper + 1e-12).all()
    assert np.isclose(q_cmd[-1], lim.upper).any()


# --- the stack description file -------------------------------------------------------------------

def _write(tmp_path, body):
    path = tmp_path / "stack.toml"
    path.write_text(textwrap.dedent(body))
    return path


GOOD = """\
[stack]
name = "mini"

[[tasks]]
name = "com"
gain = 2.0
[[tasks.features]]
type = "com"
mask = ["x", "y"]
input = "com_ref"

[[tasks]]
name = "posture"
[[tasks.features]]
type = "posture"
parameter = "posture_ref"
"""


def test_a_small_stack_file_builds_and_the_mask_sets_the_rows(tmp_path):
    stack, data, period = load_stack(_write(tmp_path, GOOD))
    assert stack.name == "mini" and period == 0.005 and stack.task_names == ["com", "posture"]
    assert stack.error_size == 2 + 32
    assert [s.name for s in stack.sources("input")] == ["com_ref"]
    entity = load_entity(_write(tmp_path, GOOD))
    assert entity.kernel.step.name() == "mini_step"


@pytest.mark.parametrize("edit, message, line", [
    (("gain = 2.0", "gain = -2.0"), "gain must be > 0", 6),
    (("gain = 2.0", "gian = 2.0"), "unknown key 'gian'.*did you mean 'gain'", 6),
    (('type = "com"', 'type = "centroid"'), "feature type 'centroid' is unknown", 8),
    (('input = "com_ref"', 'input = "com_ref"\nparameter = "x"'), "exactly one of", 7),
    (('mask = ["x", "y"]', 'mask = ["x", "w"]'), "mask", 9),
    (('type = "com"', 'type = "pose"\nframe = "elbow"'), "frame 'elbow' is not a frame", 9),
    (('name = "posture"', 'name = "com"'), "used twice", 13),
    (('type = "posture"', 'type = "posture"\njoints = ["knee"]'), "not actuated joints", 16),
    (('[stack]\nname = "mini"', '[stack]\nname = "mini"\nrobot = "hrp2"'), "robot 'hrp2' is unknown", 3),
])
def test_stack_file_errors_name_the_file_and_line(tmp_path, edit, message, line):
    path = _write(tmp_path, GOOD.replace(*edit))
    with pytest.raises(StackFileError, match=message) as info:
        load_stack(path)
    assert f"{path}:{line}:" in str(info.value)


def test_stack_file_without_tasks_is_refused(tmp_path):
    with pytest.raises(StackFileError, match="no task"):
        load_stack(_write(tmp_path, '[stack]\nname = "empty"\n'))


MIXED = """\
[stack]
name = "mixed"
damping = 0.02
projector_damping = 1e-4

[[tasks]]
name = "limits"
gain = 20.0
[[tasks.features]]
type = "joint_limits"
joints = ["leg_left_4_joint", "leg_right_4_joint", "torso_2_joint"]
margin = 0.1
parameter = "limits_ref"

[[tasks]]
name = "feet"
gain = 8.0
[[tasks.features]]
type = "pose"
frame = "left_sole"
input = "left_foot_ref"
[[tasks.features]]
type = "relative_pose"
frame = "right_sole"
reference_frame = "left_sole"
parameter = "feet_apart"

[[tasks]]
name = "com_xy"
gain = 4.0
damping = 0.05
[[tasks.features]]
type = "com"
mask = ["x", "y"]
input = "com_ref"
velocity = "com_vel"

[[tasks]]
name = "gaze"
gain = 2.0
weighting = "inertia"
[[tasks.features]]
type = "pose"
frame = "torso"
mask = ["rx", "ry", "rz"]
input = "torso_ref"

[[tasks]]
name = "arms"
[[tasks.features]]
type = "posture"
joints = ["arm_left_1_joint", "arm_left_2_joint", "arm_right_1_joint", "arm_right_2_joint"]
parameter = "arms_ref"
"""


def test_a_mixed_stack_file_matches_the_reference(tmp_path, mdl):
    """Every feature kind through the loader: stacked features (eq. 10), masks, a task's own
    damping, a weighted task, a partial posture; the kernel against numpy/pinocchio.
    (mu_P = 1e-4: the reference solves the soft posture problem by SVD, whose penalty rows of
    weight 1/mu_P cost it digits -- at 1e-6 it is the one off by 1e-8, against 60-digit arithmetic.)"""
    entity = load_entity(_write(tmp_path, MIXED))
    stack = entity.extra["stack"]
    assert stack.task_names == ["limits", "feet", "com_xy", "gaze", "arms"]
    assert stack.error_size == 3 + 12 + 2 + 3 + 4
    assert stack.damped_tasks == ["com_xy"]
    assert {"com_xy_damping", "limits_ref", "feet_apart", "arms_ref"} <= {p.name for p in entity.parameters}
    assert [p.name for p in entity.inputs][2:5] == ["left_foot_ref", "com_ref", "com_vel"]
    ref = NumpyStack(stack, mdl)
    rng = np.random.default_rng(26)
    X = entity.extra["state_layout"]
    worst = 0.0
    lim = talos.joint_limits()
    for q in random_configurations(mdl, 10, seed=27, spread=0.3):
        k = talos.ACTUATED_JOINT_NAMES.index("leg_left_4_joint")
        q[7 + k] = lim.upper[k] - 0.05 * (lim.upper[k] - lim.lower[k])    # inside its 10 % buffer
        values = _random_references(stack, stack.robot, q, rng)
        u = _inputs(entity, q, **{n: v for n, v in values.items() if n in entity.extra["input_layout"].slices})
        params = {n: v for n, v in values.items() if n in entity.extra["parameter_layout"].slices}
        params["limits_ref"] = stack.sources("parameter")[0].start
        p = entity.vector("parameters", com_xy_damping=rng.uniform(0.01, 0.1), **params)
        x0 = np.array(entity.kernel.init(p)).ravel()
        got = X.view(np.array(entity.kernel.step(0.0, 0.005, x0, u, p)).ravel())
        want = X.view(ref.step(entity, x0, u, p, 0.005))
        assert np.abs(want["error"][:3]).max() > 0        # the limit task is active
        for key in ("dq", "q_cmd", "error"):
            worst = max(worst, np.abs(got[key] - want[key]).max() / max(1.0, np.abs(want[key]).max()))
    assert worst < 1e-9, worst
