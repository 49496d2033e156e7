"""The ``sot`` entity: the stack of tasks as a kernel (init, step, output) over casadi SX.

One control tick (``step(t, h, x, u, p)``), as the SoT's device does on HRP-2:

1. the configuration the tasks are evaluated at: the free flyer from the
   measured ``base_pose`` (default), the joints from the commanded state
   ``q_cmd`` (open loop, the default) or from the measured ``q``
   (``close_loop = 1``); the first tick starts from the measured joints.
   With ``base_open_loop = 1`` the base too is the one the SoT integrates itself
   (``base_pose_des``), and the first tick starts from ``base_pose_init`` and
   ``q_init``: the purely kinematic loop of a position-controlled robot, where
   the plant's compliance (servo sag, sole penetration) is not fed back as task
   error -- the stabilizer's business, not the SoT's;
2. every task's e, J and de*/dt, and dq from the hierarchy (eq. 8-9, 12-14);
   with ``scale_to_velocity_limits = 1`` (default) dq is divided by
   max(1, max_j |dq_j| / vmax_j): one factor for all of it, so the direction and
   the priorities are kept, and it acts only when a joint would exceed its speed
   limit (an infeasible task near a singularity asks up to |de*| / (2 mu));
3. the command integrated on the configuration manifold over h:
   ``q_cmd <- q_from + h dq`` (clamped to the joint limits when
   ``clamp_joint_limits = 1``, as the device's position bounds), and the base
   ``base_pose_des <- base_pose (+) h dq[0:6]`` (SE(3) exponential, as pinocchio.integrate).

The outputs hold what the last tick computed (sample and hold): ``q_des`` is the
command to apply over the next interval, ``dq`` and the errors are those of the
inputs at the last tick. So ``output`` copies the state (no output depends
directly on an input: the entity closes no algebraic loop with the robot), and a
doStep costs one evaluation of the stack. Before the first tick the outputs are
``q_init`` and ``base_pose_init`` with zero dq and errors.

``dq[0:6]`` is the base twist in the base frame (pinocchio's v), ``dq[6:]`` the
joint rates [rad/s], in the pinocchio joint order.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from ..entity import POSE, TWIST, CasadiKernel, Elements, Entity, Layout, parameter, port
from ..robot import so3
from .integrate import integrate_base, integrate_joints
from .stack import INPUT, PARAMETER, StackOfTasks


@dataclass(frozen=True)
class RobotData:
    """Numbers the kernel takes from the robot model (start values and limits)."""

    q_start: np.ndarray
    """[nq] the configuration of the start values (pinocchio convention: quaternion x, y, z, w)"""
    lower: np.ndarray
    """[nv - 6] joint lower limits [rad]"""
    upper: np.ndarray
    """[nv - 6] joint upper limits [rad]"""
    velocity: np.ndarray
    """[nv - 6] joint speed limits [rad/s]"""
    joint_names: tuple[str, ...] = ()
    """[nv - 6] the joints' names, for the ports' per-element descriptions (none: unnamed)"""


def scale_to_limits(dq: cs.SX, limits: cs.SX, enabled: cs.SX) -> cs.SX:
    """dq / max(1, max_j |dq_j| / limit_j) when enabled: one factor for the whole velocity, so its
    direction -- and what each task gets relative to the others -- is kept."""
    nj = limits.numel()
    worst = cs.SX(1.0)
    for j in range(nj):
        worst = cs.fmax(worst, cs.fabs(dq[dq.numel() - nj + j]) / limits[j])
    return cs.if_else(enabled > 0.5, dq / worst, dq)


def _pose_wxyz(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[0:3], [q[6], q[3], q[4], q[5]]])


@dataclass(frozen=True)
class SotFunctions:
    init: cs.Function
    step: cs.Function
    output: cs.Function
    control: cs.Function
    """the stack alone: (q, sources..., gains, active, damping, projector_damping) -> dq, error, task_errors"""


def build_entity(stack: StackOfTasks, robot_data: RobotData, prefix: str = "sot",
                 default_step: float = 0.005) -> Entity:
    """The entity description (ports, parameters, state, kernel) of ``stack``; C names ``<prefix>_step`` ..."""
    robot = stack.robot
    nv, nq = robot.nv, robot.nq
    nj = nv - 6
    q0 = np.asarray(robot_data.q_start, float)
    tasks = stack.task_names
    n_tasks = len(tasks)

    def joints(unit: str) -> Elements | None:
        return Elements.uniform(robot_data.joint_names, unit) if len(robot_data.joint_names) == nj else None

    def source_elements(src) -> Elements | None:  # poses and twists of the references
        if src.size == 7 and not src.unit:
            return POSE
        if src.size == 6 and not src.unit and src.name.endswith("_vel"):
            return TWIST
        return joints(src.unit) if src.size == nj else None

    velocity = Elements(TWIST.names + tuple(robot_data.joint_names), TWIST.units + ("rad/s",) * nj) \
        if len(robot_data.joint_names) == nj else None

    inputs = [
        port("base_pose", 7, "", "measured base (waist) pose in the world: position [m] then unit quaternion "
             "(w, x, y, z)", _pose_wxyz(q0), elements=POSE),
        port("q", nj, "rad", "measured joint angles, pinocchio order", q0[7:], elements=joints("rad")),
    ]
    for src in stack.sources(INPUT):
        inputs.append(port(src.name, src.size, src.unit, src.description, src.start, elements=source_elements(src)))
    for name in tasks:
        inputs.append(port(f"{name}_active", 1, "1", f"1: task {name} is in the stack, 0: dropped", 1.0))

    outputs = (
        port("q_des", nj, "rad", "commanded joint angles (the integrated command of the last tick)", q0[7:],
             elements=joints("rad")),
        port("base_pose_des", 7, "", "base pose the command moves to: position [m], quaternion (w, x, y, z)",
             _pose_wxyz(q0), elements=POSE),
        port("dq", nv, "", "joint velocity of the last tick: base twist in the base frame [m/s, rad/s], "
             "then joint rates [rad/s]", elements=velocity),
        port("task_errors", n_tasks, "", "norm of each task's error |e_i| (mixed units), priority order"),
        port("error", stack.error_size, "", "stacked task errors e (each feature's unit)"),
    )

    params = [
        parameter("damping", 1, "", "mu, damping of each level's own pseudo-inverse (eq. 8) [units of J]",
                  stack.damping, 0.0, 10.0),
        parameter("projector_damping", 1, "", "mu_P, damping of the null-space projectors (eq. 9) [units of J]",
                  stack.projector_damping, 0.0, 10.0),
        parameter("close_loop", 1, "1", "1: integrate from the measured q, 0: from the commanded q", 0.0, 0.0, 1.0),
        parameter("base_open_loop", 1, "1", "1: evaluate the tasks at the base the SoT integrates itself "
                  "(base_pose_des, from base_pose_init), 0: at the measured base_pose", 0.0, 0.0, 1.0),
        parameter("clamp_joint_limits", 1, "1", "1: hold the command inside the joint limits", 1.0, 0.0, 1.0),
        parameter("scale_to_velocity_limits", 1, "1", "1: scale dq down (all of it, one factor) when a joint "
                  "rate would exceed its limit", 1.0, 0.0, 1.0),
        parameter("velocity_limits", nj, "rad/s", "joint speed limits for the scaling", robot_data.velocity,
                  1e-6, 1e3, elements=joints("rad/s")),
        parameter("joint_lower", nj, "rad", "lower joint limits for the clamp", robot_data.lower,
                  elements=joints("rad")),
        parameter("joint_upper", nj, "rad", "upper joint limits for the clamp", robot_data.upper,
                  elements=joints("rad")),
        parameter("q_init", nj, "rad", "commanded joints before the first tick", q0[7:], elements=joints("rad")),
        parameter("base_pose_init", 7, "", "base_pose_des before the first tick", _pose_wxyz(q0), elements=POSE),
    ]
    for st in stack.tasks:
        params.append(parameter(f"{st.task.name}_gain", 1, "1/s", f"lambda of task {st.task.name} (eq. 3)",
                                st.task.gain, 0.0, 1e4))
    for st in stack.tasks:
        if st.task.damping is not None:
            params.append(parameter(f"{st.task.name}_damping", 1, "", f"mu of task {st.task.name}'s own "
                                    "pseudo-inverse, instead of damping", st.task.damping, 0.0, 10.0))
    for src in stack.sources(PARAMETER):
        params.append(parameter(src.name, src.size, src.unit, src.description, src.start,
                                elements=source_elements(src)))

    U = Layout([(pt.name, pt.size, pt.description) for pt in inputs])
    Y = Layout([(pt.name, pt.size, pt.description) for pt in outputs])
    P = Layout([(pr.name, pr.size, pr.description) for pr in params])
    X = Layout([
        ("base_cmd", 7, "base_pose_des"),
        ("q_cmd", nj, "commanded joints [rad]"),
        ("dq", nv, "dq of the last tick"),
        ("task_errors", n_tasks, "task error norms of the last tick"),
        ("error", stack.error_size, "stacked errors of the last tick"),
        ("started", 1, "1 after the first tick"),
    ])

    control = stack.control_function(prefix)
    source_names = [s.name for s in stack.sources(INPUT)] + [s.name for s in stack.sources(PARAMETER)]

    t, h = cs.SX.sym("t"), cs.SX.sym("h")
    x, u, p = cs.SX.sym("x", X.size), cs.SX.sym("u", U.size), cs.SX.sym("p", P.size)
    xs, us, ps = X.view(x), U.view(u), P.view(p)
    base_open = ps["base_open_loop"][0] > 0.5
    use_measured = cs.logic_or(ps["close_loop"][0] > 0.5,
                               cs.logic_and(xs["started"][0] < 0.5, cs.logic_not(base_open)))
    joints_from = cs.if_else(use_measured, us["q"], xs["q_cmd"])
    base = cs.if_else(base_open, xs["base_cmd"], us["base_pose"])
    q_eval = cs.vertcat(base[0:3], so3.quaternion_wxyz_to_xyzw(so3.normalized(base[3:7])), joints_from)
    values = {name: (us[name] if name in us else ps[name]) for name in source_names}
    gains = cs.vertcat(*[ps[f"{n}_gain"] for n in tasks])
    active = cs.vertcat(*[us[f"{n}_active"] for n in tasks])
    own_damping = cs.vertcat(*[ps[f"{n}_damping"] for n in stack.damped_tasks])
    dq, error, norms = control(q_eval, *[values[n] for n in source_names], gains, active,
                               ps["damping"], ps["projector_damping"], own_damping)
    dq = scale_to_limits(dq, ps["velocity_limits"], ps["scale_to_velocity_limits"][0])
    q_next = integrate_joints(joints_from, dq[6:], h, ps["joint_lower"], ps["joint_upper"],
                              ps["clamp_joint_limits"][0])
    base_next = integrate_base(base, dq[0:6], h)
    x_next = X.pack(xs, base_cmd=base_next, q_cmd=q_next, dq=dq, task_errors=norms, error=error,
                    started=[cs.SX(1.0)])
    step = cs.Function(f"{prefix}_step", [t, h, x, u, p], cs.cse([x_next]), ["t", "h", "x", "u", "p"],
                       ["x_next"])
    y = cs.vertcat(xs["q_cmd"], xs["base_cmd"], xs["dq"], xs["task_errors"], xs["error"])
    output = cs.Function(f"{prefix}_output", [t, x, u, p], [y], ["t", "x", "u", "p"], ["y"])
    x0 = cs.vertcat(ps["base_pose_init"], ps["q_init"], cs.SX(nv + n_tasks + stack.error_size + 1, 1))
    init = cs.Function(f"{prefix}_init", [p], [cs.densify(x0)], ["p"], ["x0"])

    return Entity(
        name=prefix,
        description=stack.description or f"Stack of tasks '{stack.name}' (paper 000 eq. 8-9)",
        inputs=tuple(inputs), outputs=outputs, parameters=tuple(params),
        kernel=CasadiKernel(init, step, output), default_step=default_step,
        documentation=_documentation(stack),
        extra={"functions": SotFunctions(init, step, output, control), "stack": stack,
               "state_layout": X, "input_layout": U, "output_layout": Y, "parameter_layout": P},
    )


def _documentation(stack: StackOfTasks) -> str:
    """The entity's documentation: its tasks in priority order, the tick (this module) and the hierarchy."""
    from . import hierarchy

    return "\n\n".join([stack.describe(), __doc__.strip(), hierarchy.__doc__.strip()])
