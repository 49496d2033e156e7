"""The ``wbc`` entity: paper 003's prioritized whole-body torque controller as a casadi kernel.

One tick (``step(t, h, x, u, p)``), from the measured state of the robot FMU (``base_pose``,
``base_twist`` in world axes, ``q``, ``v``) and the task references:

1. q, ν in pinocchio's convention (base twist into the base frame);
2. the dynamics, the support and the tasks at that state (:mod:`.dynamics`, :mod:`.controller`), the
   references of eq. 44-45 and S_violating;
3. the hierarchy (eq. 21-38) and the joint torques Γ (eq. 28 + the FRIC level).

The outputs hold what the last tick computed (sample and hold, like the ``sot``): ``tau`` is the torque
to apply over the next interval, computed from the state at its start, so the FMU has no direct
feedthrough; put it before the robot in a Gauss-Seidel order (``order = ["wbc", "robot"]``) and the
robot integrates each interval with the torque of that interval's initial state. Before the first tick
``tau`` is zero.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as cs
import numpy as np

from ..entity import POSE, TWIST, CasadiKernel, Elements, Entity, Layout, parameter, port
from ..robot import so3
from ..robot.symbolic import SymbolicRobot
from . import controller as ctl
from . import hierarchy as hi
from .dynamics import Dynamics, contact_forces, internal_torque


@dataclass(frozen=True)
class RobotData:
    """What the kernel takes from the robot model."""

    model: object
    """pinocchio.Model with a free flyer and the rotor armature of the plant"""
    frames: dict
    """frame key -> pinocchio frame name (the tasks' and soles' frames)"""
    q_start: np.ndarray
    """[nq] configuration of the start values (quaternion x, y, z, w)"""
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    damping: np.ndarray
    """[n] the plant's viscous joint damping [N m s/rad]"""
    effort: np.ndarray
    """[n] the joints' effort limits [N m] (URDF)"""


@functools.cache
def talos_data() -> RobotData:
    from ..robot import mjcf_options, talos

    model = talos.load_model(rotor_parameters=True)   # the armature the plant's MJCF has
    limits = talos.joint_limits()
    damping = mjcf_options.per_joint(mjcf_options.JointDynamics().damping, talos.ACTUATED_JOINT_NAMES, "damping")
    return RobotData(model, dict(talos.FRAMES), talos.half_sitting(), talos.ACTUATED_JOINT_NAMES,
                     limits.lower, limits.upper, damping, limits.effort)


def _pose_wxyz(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[0:3], [q[6], q[3], q[4], q[5]]])


TASK_DEFAULTS = {"kp": 225.0, "kv": 30.0, "vmax": 0.3, "threshold": 0.005}
"""A task's gains: k_p [1/s2], k_v [1/s] (critically damped), v_max [m/s] of the catch-up; ε of eq. 38 [1/kg]
(Talos' hand: Λ⁻¹'s eigenvalues are 0.05-0.3 1/kg with the arm bent, below 0.005 stretched)."""
COM_THRESHOLD = 1e-4
"""ε of the CoM task [1/kg]: the whole robot's mass is behind it (Λ⁻¹ about 1/100 kg⁻¹ free, 4e-4 with two
soles, the joint-limit level and the hands above)."""


@dataclass(frozen=True)
class WbcFunctions:
    control: cs.Function
    """(q, v, gravity, supports, support_damping, per task (goal, goal_vel, goal_acc, active, kp, kv, vmax,
    threshold), side_prev, JLC limits and gains, low-level gains) -> tau, feasibility, infeasible, side, x"""
    levels: cs.Function
    """the hierarchy alone for the tests (see :func:`levels_function`)"""


def _symbols(n: int, spec: ctl.Spec):
    S = cs.SX.sym
    nt = len(spec.tasks)
    return {
        "gravity": S("gravity"), "joint_damping": S("joint_damping", n), "supports": S("supports", max(len(spec.soles), 1)),
        "support_damping": S("support_damping"),
        "goal": S("goal", 3 * nt), "goal_vel": S("goal_vel", 3 * nt), "goal_acc": S("goal_acc", 3 * nt),
        "active": S("active", nt), "kp": S("kp", nt), "kv": S("kv", nt), "vmax": S("vmax", nt),
        "threshold": S("threshold", nt), "infeasible_prev": S("infeasible_prev", nt), "side_prev": S("side_prev", n),
        "jlc": S("jlc"), "jlc_margin": S("jlc_margin"), "jlc_lookahead": S("jlc_lookahead"),
        "jlc_kp": S("jlc_kp"), "jlc_kv": S("jlc_kv"), "jlc_vmax": S("jlc_vmax"),
        "lower": S("lower", n), "upper": S("upper", n),
        "fric_gain": S("fric_gain"), "posture_gain": S("posture_gain"), "posture_ref": S("posture_ref", n),
        "posture_compensation": S("posture_compensation"),
        "effort": S("effort", n), "torque_limit": S("torque_limit"), "internal_forces": S("internal_forces"),
    }


def _robot(data: RobotData, spec: ctl.Spec, prefix: str) -> SymbolicRobot:
    keys = [t for t in spec.tasks if t != "com"] + [key for _, key in spec.soles]
    return SymbolicRobot(data.model, {k: data.frames[k] for k in keys}, prefix=prefix, gravity=np.zeros(3))


def control_function(data: RobotData, spec: ctl.Spec, prefix: str = "wbc") -> WbcFunctions:
    """The controller of one tick as casadi Functions (see :class:`WbcFunctions`)."""
    rob = _robot(data, spec, prefix)
    n, nt = rob.nv - 6, len(spec.tasks)
    s = _symbols(n, spec)
    dyn = Dynamics(rob, s["gravity"], data.model.gravity.linear, s["joint_damping"])
    supports = [s["supports"][i] for i in range(len(spec.soles))]
    model = ctl.build_model(dyn, spec, supports, s["support_damping"])
    active = [s["active"][i] for i in range(nt)]
    refs = []
    for i, name in enumerate(spec.tasks):
        t = model.tasks[name]
        sl = slice(3 * i, 3 * i + 3)
        refs.append(ctl.task_reference(t.position, t.rate, s["goal"][sl], s["goal_vel"][sl], s["goal_acc"][sl],
                                       s["kp"][i], s["kv"][i], s["vmax"][i]))
    qj, qd = rob.q[7:], rob.v[6:]
    posture_acc = s["posture_gain"] * (s["posture_ref"] - qj) - s["fric_gain"] * qd
    push = ctl.demand(model, spec, active, refs) + s["posture_gain"] * (s["posture_ref"] - qj)
    rows = list(spec.jlc_joints) if spec.jlc_joints is not None else list(range(n))
    lim = ctl.JointLimits(s["lower"][rows], s["upper"][rows], s["jlc_margin"], s["jlc_lookahead"], s["jlc_kp"],
                          s["jlc_kv"], s["jlc_vmax"], s["jlc"])
    side_rows, target = ctl.violating(qj[rows], qd[rows], s["side_prev"][rows], push[rows], lim)
    ref_rows = ctl.joint_limit_reference(qj[rows], qd[rows], target, lim)
    weights, placed = ctl.slots([cs.fabs(side_rows[i]) for i in range(len(rows))], spec.jlc_slots)
    hold = list(spec.hold_joints)
    selection = cs.SX(len(hold) + spec.jlc_slots, n)
    for k, j in enumerate(hold):
        selection[k, j] = 1.0
    selection[len(hold):, rows] = weights
    slot_active = [cs.SX(1.0)] * len(hold) + [cs.sum2(weights[k, :]) for k in range(spec.jlc_slots)]
    hold_at = cs.fmin(cs.fmax(s["posture_ref"][hold], s["lower"][hold] + s["jlc_margin"]),
                      s["upper"][hold] - s["jlc_margin"]) if hold else cs.SX(0, 1)
    hold_ref = ctl.joint_limit_reference(qj[hold], qd[hold], hold_at, lim) if hold else cs.SX(0, 1)
    solved = ctl.solve(model, spec, selection, slot_active, cs.vertcat(hold_ref, cs.mtimes(weights, ref_rows)),
                       active, refs, [s["threshold"][i] for i in range(nt)])
    side = cs.SX(n, 1)
    for i, r in enumerate(rows):
        side[r] = placed[i] * side_rows[i]
    low = ctl.inertia_times(dyn, posture_acc - s["posture_compensation"] * model.joints.drift)
    ops = solved[1:] if spec.jlc else solved
    # the hands' levels take what the effort limits leave after the levels above them and the lowest one
    scaled = sum((sv.torque for sv in ops if sv.name in spec.torque_scaled), cs.SX(n, 1))
    fixed = (sum((sv.torque for sv in solved if sv.name not in spec.torque_scaled), cs.SX(n, 1))
             + hi.project_lowest(solved, dyn.inv_inertia_times, low))
    scale = cs.if_else(s["torque_limit"] > 0, hi.torque_scale(fixed, scaled, s["torque_limit"] * s["effort"]), 1.0)
    tau = fixed + scale * scaled
    if spec.soles:      # the soles' internal wrenches removed (internal_forces = 1)
        forces = contact_forces(model.support, dyn, tau)
        tau = tau + s["internal_forces"] * internal_torque(model.support, forces, supports)
    feas = cs.vertcat(*[sv.feasibility for sv in ops])
    # the port: set when σ_min < ε (eq. 38 applies), cleared when σ_min ≥ 2ε (the level is back to eq. 36)
    infeasible = cs.vertcat(*[a * cs.if_else(cs.logic_or(sv.feasibility < s["threshold"][i],
                                                         cs.logic_and(s["infeasible_prev"][i] > 0.5,
                                                                      sv.feasibility < 2 * s["threshold"][i])),
                                             1.0, 0.0)
                              for i, (a, sv) in enumerate(zip(active, ops))])
    x = cs.vertcat(*[model.tasks[name].position for name in spec.tasks])
    names = ["q", "v", *s]
    control = cs.Function(f"{prefix}_control", [rob.q, rob.v, *s.values()],
                          cs.cse([tau, feas, infeasible, side, x, scale]), names,
                          ["tau", "feasibility", "infeasible", "side", "x", "torque_scale"])
    return WbcFunctions(control, levels_function(rob, dyn, spec, prefix))


def levels_function(rob: SymbolicRobot, dyn: Dynamics, spec: ctl.Spec, prefix: str) -> cs.Function:
    """The hierarchy with the JLC mask and every level's ẍ_ref given, for the tests:
    (q, v, gravity, joint_damping[n], supports, support_damping, selection[s x n] (S_violating, rows one-hot or zero),
    jlc_ref[s], active[nt], refs[3 nt], thresholds[nt], low[n])
    -> A⁻¹, u, and per level J_k, d_k, J_{k|prev}, Λ⁻¹, Λ, ẍ_bias, μ + p, Γ_k, N_prev(k), J̄_{k|prev}, then
    N_Kᵀ applied to a given torque."""
    n, nt = rob.nv - 6, len(spec.tasks)
    S = cs.SX.sym
    gravity, joint_damping = S("gravity"), S("joint_damping", n)
    supports, damping = S("supports", max(len(spec.soles), 1)), S("support_damping")
    ns = len(spec.hold_joints) + spec.jlc_slots
    selection, jlc_ref, active, refs, eps, low = (S("selection", ns, n), S("jlc_ref", ns), S("active", nt),
                                                  S("refs", 3 * nt), S("thresholds", nt), S("low", n))
    dyn = Dynamics(rob, gravity, dyn.gravity_vector, joint_damping)
    model = ctl.build_model(dyn, spec, [supports[i] for i in range(len(spec.soles))], damping)
    slot_active = [cs.sum2(selection[k, :]) for k in range(ns)]
    solved = ctl.solve(model, spec, selection, slot_active, jlc_ref, [active[i] for i in range(nt)],
                       [refs[3 * i:3 * i + 3] for i in range(nt)], [eps[i] for i in range(nt)])
    outs = [dyn.inv_inertia, dyn.drift_solve]
    for sv, (null, inverse) in zip(solved, hi.explicit(solved, dyn.inv_inertia)):
        outs += [sv.jac, sv.drift, sv.extended, sv.inertia_inv, sv.inertia, sv.bias, sv.mu_p, sv.torque, null,
                 inverse]
    outs.append(hi.project_lowest(solved, dyn.inv_inertia, low))
    return cs.Function(f"{prefix}_levels", [rob.q, rob.v, gravity, joint_damping, supports, damping, selection,
                                            jlc_ref, active, refs, eps, low], outs)


LEVEL_OUTPUTS = ("jac", "drift", "extended", "inertia_inv", "inertia", "bias", "mu_p", "torque", "null",
                 "inverse")
"""The per-level outputs of :func:`levels_function`, in order."""


def build_entity(data: RobotData, spec: ctl.Spec = ctl.Spec(), prefix: str = "wbc",
                 default_step: float = 0.001) -> Entity:
    """The entity (ports, parameters, state, kernel) for ``spec``; C names ``<prefix>_step`` ..."""
    fns = control_function(data, spec, prefix)
    q0 = np.asarray(data.q_start, float)
    nv = data.model.nv
    n, nt = nv - 6, len(spec.tasks)
    names = tuple(data.joint_names)

    def joints(unit: str) -> Elements | None:
        return Elements.uniform(names, unit) if len(names) == n else None

    inputs = [
        port("base_pose", 7, "", "measured base (waist) pose in the world: position [m] then unit quaternion "
             "(w, x, y, z)", _pose_wxyz(q0), elements=POSE),
        port("base_twist", 6, "", "measured base twist, world axes: linear [m/s] then angular [rad/s]", 0.0,
             elements=TWIST),
        port("q", n, "rad", "measured joint angles, pinocchio order", q0[7:], elements=joints("rad")),
        port("v", n, "rad/s", "measured joint velocities, pinocchio order", 0.0, elements=joints("rad/s")),
    ]
    for name in spec.tasks:
        what = "the centre of mass" if name == "com" else f"the {name.replace('_', ' ')} frame's origin"
        inputs += [
            port(f"{name}_ref", 3, "m", f"goal of {what}, world frame (relative to its first-tick position when "
                 f"{name}_relative = 1)", 0.0),
            port(f"{name}_ref_vel", 3, "m/s", f"velocity of the goal of {what} (feed-forward)", 0.0),
            port(f"{name}_ref_acc", 3, "m/s2", f"acceleration of the goal of {what} (feed-forward)", 0.0),
            port(f"{name}_active", 1, "1", f"1: the {name} task is in the hierarchy, 0: dropped", 1.0),
        ]
    for sole, _ in spec.soles:
        inputs.append(port(f"{sole}_support", 1, "1", f"1: the {sole.replace('_', ' ')}'s sole is in contact (a "
                           "constraint above every level), 0: free", 0.0))

    outputs = [
        port("tau", n, "N.m", "joint torques of the last tick, pinocchio order", 0.0, elements=joints("N.m")),
        port("feasibility", nt, "", "smallest eigenvalue of each operational task's Lambda_{k|prev(k)}^-1 [1/kg] "
             f"(eq. 37), priority order: {', '.join(spec.tasks)}", 0.0),
        port("infeasible", nt, "1", "1 from the tick the task's feasibility drops below its threshold (eq. 38's "
             "law applies) until it is back above twice the threshold (eq. 36 again), priority order: "
             f"{', '.join(spec.tasks)}", 0.0),
        port("jlc_violating", n, "1", "S_violating (eq. 42): +1 at the upper limit, -1 at the lower, 0 free", 0.0,
             elements=joints("1")),
        port("torque_scale", 1, "1", "the share of the hands' levels' torque applied (1: all; below 1 the effort "
             "limits, torque_limit times joint_effort, cut it)", 1.0),
    ]
    for name in spec.tasks:
        outputs += [port(f"{name}_x", 3, "m", f"{name} position, world frame (the model's, at the last tick)",
                         0.0),
                    port(f"{name}_goal", 3, "m", f"{name} goal the last tick tracked, world frame", 0.0)]

    params = [
        parameter("gravity", 1, "1", "1: the model's gravity, 0: none (free floating; the robot FMU's gravity "
                  "parameter)", 1.0, 0.0, 1.0),
        parameter("joint_damping", n, "N.m.s/rad", "the robot's viscous joint damping, compensated (the plant's "
                  "MJCF)", data.damping, 0.0, 1e4, elements=joints("N.m.s/rad")),
        parameter("support_damping", 1, "1/s", "k_s: a supporting sole's acceleration is -k_s times its velocity",
                  0.0, 0.0, 1e4),
    ]
    for name in spec.tasks:
        params += [
            parameter(f"{name}_kp", 1, "1/s2", f"k_p of the {name} task (eq. 44-45)", TASK_DEFAULTS["kp"], 0.0,
                      1e6),
            parameter(f"{name}_kv", 1, "1/s", f"k_v of the {name} task (eq. 44)", TASK_DEFAULTS["kv"], 1e-6, 1e4),
            parameter(f"{name}_vmax", 1, "m/s", f"v_max of the {name} task (eq. 45)", TASK_DEFAULTS["vmax"],
                      1e-6, 1e3),
            parameter(f"{name}_threshold", 1, "1/kg", f"epsilon: below it the {name} task is infeasible and "
                      "eq. 38 applies", COM_THRESHOLD if name == "com" else TASK_DEFAULTS["threshold"], 0.0, 1e6),
            parameter(f"{name}_relative", 1, "1", f"1: {name}_ref is relative to the task's first-tick position",
                      0.0, 0.0, 1.0),
        ]
    params += [
        parameter("jlc", 1, "1", "1: the joint-limit level (eq. 39-42) is on", 1.0 if spec.jlc else 0.0, 0.0,
                  1.0),
        parameter("jlc_margin", 1, "rad", "the soft limits are the URDF's moved inside by this", 0.05, 0.0, 1.0),
        parameter("jlc_lookahead", 1, "s", "a joint violates when q + lookahead * dq passes a soft limit", 0.05,
                  0.0, 10.0),
        parameter("jlc_kp", 1, "1/s2", "k_p of the joint-limit level (eq. 44)", 400.0, 0.0, 1e6),
        parameter("jlc_kv", 1, "1/s", "k_v of the joint-limit level", 40.0, 1e-6, 1e4),
        parameter("jlc_vmax", 1, "rad/s", "v_max of the joint-limit level", 5.0, 1e-6, 1e3),
        parameter("joint_lower", n, "rad", "lower joint limits (URDF)", data.lower, elements=joints("rad")),
        parameter("joint_upper", n, "rad", "upper joint limits (URDF)", data.upper, elements=joints("rad")),
        parameter("fric_gain", 1, "1/s", "k_f: the FRIC level damps every remaining self-motion at this rate",
                  5.0, 0.0, 1e4),
        parameter("posture_gain", 1, "1/s2", "k_post: posture spring of the lowest level (0: friction only, "
                  "as paper 003's example)", 0.0, 0.0, 1e6),
        parameter("posture_ref", n, "rad", "posture of the spring", q0[7:], elements=joints("rad")),
        parameter("posture_compensation", 1, "1", "1: the lowest level compensates the joint drift d_q",
                  0.0, 0.0, 1.0),
        parameter("joint_effort", n, "N.m", "the joints' effort limits (URDF)", data.effort, 0.0, 1e6,
                  elements=joints("N.m")),
        parameter("torque_limit", 1, "1", "r > 0: the hands' levels are scaled down so that no joint's torque "
                  "passes r times its effort (nor what the levels above and the lowest give it); 0: off, as "
                  "paper 003", 0.0, 0.0, 10.0),
        parameter("internal_forces", 1, "1", "1: with both soles in support, the torque that squeezes or twists "
                  "them against each other (their internal wrench) is removed, the ground's wrench split at least "
                  "norm; 0: as it comes (paper 003's robot floats)", 0.0, 0.0, 1.0),
    ]

    U = Layout([(pt.name, pt.size, pt.description) for pt in inputs])
    Y = Layout([(pt.name, pt.size, pt.description) for pt in outputs])
    P = Layout([(pr.name, pr.size, pr.description) for pr in params])
    X = Layout([
        ("tau", n, "torques of the last tick"), ("feasibility", nt, ""), ("infeasible", nt, ""),
        ("side", n, "S_violating of the last tick"), ("torque_scale", 1, "the hands' share of the last tick"),
        ("x", 3 * nt, "task positions"),
        ("goal", 3 * nt, "task goals"), ("anchor", 3 * nt, "task positions at the first tick"),
        ("started", 1, "1 after the first tick"),
    ])

    t, h = cs.SX.sym("t"), cs.SX.sym("h")
    x, u, p = cs.SX.sym("x", X.size), cs.SX.sym("u", U.size), cs.SX.sym("p", P.size)
    xs, us, ps = X.view(x), U.view(u), P.view(p)
    pose, twist = us["base_pose"], us["base_twist"]
    quat = so3.normalized(pose[3:7])
    rot = so3.rotation_from_quaternion_wxyz(quat)
    q = cs.vertcat(pose[0:3], so3.quaternion_wxyz_to_xyzw(quat), us["q"])
    v = cs.vertcat(cs.mtimes(rot.T, twist[0:3]), cs.mtimes(rot.T, twist[3:6]), us["v"])

    started = xs["started"][0] > 0.5
    # the anchor: the task positions at the first tick (computed from the same kinematics)
    positions = _positions_function(data, spec, prefix)(q)
    anchor = cs.if_else(started, xs["anchor"], positions)
    goals, vels, accs = [], [], []
    for i, name in enumerate(spec.tasks):
        rel = ps[f"{name}_relative"][0]
        goals.append(us[f"{name}_ref"] + rel * anchor[3 * i:3 * i + 3])
        vels.append(us[f"{name}_ref_vel"])
        accs.append(us[f"{name}_ref_acc"])
    goal = cs.vertcat(*goals)
    nsole = max(len(spec.soles), 1)
    supports = cs.vertcat(*[us[f"{sole}_support"] for sole, _ in spec.soles]) if spec.soles else cs.SX(nsole, 1)

    def per_task(key):
        return cs.vertcat(*[ps[f"{name}_{key}"] for name in spec.tasks])

    tau, feas, infeasible, side, xpos, scale = fns.control(
        q, v, ps["gravity"], ps["joint_damping"], supports, ps["support_damping"], goal, cs.vertcat(*vels), cs.vertcat(*accs),
        cs.vertcat(*[us[f"{name}_active"] for name in spec.tasks]), per_task("kp"), per_task("kv"),
        per_task("vmax"), per_task("threshold"), xs["infeasible"], xs["side"], ps["jlc"], ps["jlc_margin"], ps["jlc_lookahead"],
        ps["jlc_kp"], ps["jlc_kv"], ps["jlc_vmax"], ps["joint_lower"], ps["joint_upper"], ps["fric_gain"],
        ps["posture_gain"], ps["posture_ref"], ps["posture_compensation"], ps["joint_effort"], ps["torque_limit"],
        ps["internal_forces"])
    x_next = X.pack(xs, tau=tau, feasibility=feas, infeasible=infeasible, side=side, torque_scale=scale, x=xpos, goal=goal,
                    anchor=anchor, started=[cs.SX(1.0)])
    # dense: a structural zero (the held joints' S_violating) would make casadi's C write a compressed vector
    step = cs.Function(f"{prefix}_step", [t, h, x, u, p], cs.cse([cs.densify(x_next)]), ["t", "h", "x", "u", "p"],
                       ["x_next"])
    ys = [xs["tau"], xs["feasibility"], xs["infeasible"], xs["side"], xs["torque_scale"]]
    for i in range(nt):
        ys += [xs["x"][3 * i:3 * i + 3], xs["goal"][3 * i:3 * i + 3]]
    output = cs.Function(f"{prefix}_output", [t, x, u, p], [cs.densify(cs.vertcat(*ys))], ["t", "x", "u", "p"],
                         ["y"])
    x0 = cs.SX(X.size, 1)
    x0[X.slices["torque_scale"].start] = 1.0
    init = cs.Function(f"{prefix}_init", [p], [cs.densify(x0)], ["p"], ["x0"])
    from . import __doc__ as package_doc

    return Entity(
        name=prefix,
        description=f"Whole-body torque control of paper 003 (JLC, {', '.join(spec.tasks)}, FRIC; support "
                    f"{', '.join(s for s, _ in spec.soles) or 'none'})",
        inputs=tuple(inputs), outputs=tuple(outputs), parameters=tuple(params),
        kernel=CasadiKernel(init, step, output), default_step=default_step, default_stop=1.0,
        documentation="\n\n".join([package_doc.strip(), __doc__.strip()]),
        extra={"functions": fns, "spec": spec, "robot_data": data, "state_layout": X, "input_layout": U,
               "output_layout": Y, "parameter_layout": P},
    )


def _positions_function(data: RobotData, spec: ctl.Spec, prefix: str) -> cs.Function:
    rob = _robot(data, spec, prefix)
    xs = [rob.com() if name == "com" else rob.frame_placement(name)[0] for name in spec.tasks]
    return cs.Function(f"{prefix}_positions", [rob.q], [cs.vertcat(*xs)])


def jlc_candidates(data: RobotData) -> tuple[int, ...]:
    """The joints the JLC level watches: all but the grippers (held instead: :func:`held_joints`)."""
    return tuple(i for i, name in enumerate(data.joint_names) if "gripper" not in name)


def held_joints(data: RobotData) -> tuple[int, ...]:
    """The grippers: no task uses them, their rest position is their stop."""
    return tuple(i for i, name in enumerate(data.joint_names) if "gripper" in name)


def talos_spec(data: RobotData, **changes) -> ctl.Spec:
    """The registered entity's spec (JLC on all joints but the grippers, which are held; six joints at their
    limits at once: in Fig. 2-3's reach up to five are, the legs swinging to keep the momentum), with
    ``changes``."""
    return ctl.Spec(**{"jlc_joints": jlc_candidates(data), "hold_joints": held_joints(data), "jlc_slots": 6,
                       **changes})


def entity(name: str = "wbc") -> Entity:
    """The registered ``wbc``: Talos, JLC, CoM, left hand, right hand, FRIC; both soles can support."""
    data = talos_data()
    return build_entity(data, talos_spec(data), prefix=name)
