"""The whole-body controller of one tick: tasks, their references (eq. 40-45), the joint-limit selection
S_violating (eq. 39-42) and the hierarchy (:mod:`cosot.models.wbc.hierarchy`), as casadi SX.

The levels, in priority order (eq. 39, with the CoM and the second hand of the standing variants):

1. JLC, joint-limit constraints (eq. 40, 42): one row per joint, active for the joints that violate their
   limit (below);
2. the operational tasks of :class:`Spec` (default CoM, left hand, right hand): each a 3D position
   (CoM, or a frame origin in the world) with its activation input; robust (eq. 37-38);
3. FRIC, joint friction, the lowest level, a torque projected into the null space of all the others:
   Γ_low = A (−k_f q̇ + k_post (q_post − q) − c d_q), the friction an inertia-weighted damping of every
   remaining self-motion at rate k_f (eq. 39's "joint friction ... to damp the remaining self-motion"),
   with an optional posture spring k_post and, with c = 1, the joint drift d_q compensated (a supported
   robot under gravity needs both to hold the self-motion the CoM and hands leave free; the paper's
   free-floating example has neither: k_post = c = 0).

The support (the soles in contact, :mod:`cosot.models.wbc.dynamics`) is a constraint above all levels,
each sole's activation an input (1: in contact), its acceleration a_s = −k_s ẋ_s.

References (eq. 44-45, with the feed-forward of a moving target): for a task at x, ẋ with goal x_t moving
at v_t, a_t,

    ẋ_p = (k_p / k_v)(x_t − x),   ν = min(1, v_max / |ẋ_p|),   ẍ_ref = a_t − k_v (ẋ − v_t − ν ẋ_p);

a fixed goal (v_t = a_t = 0) is eq. 44-45 as written (ẋ_des = ẋ_p, ∇V pointing to the goal); a moving
one adds its velocity and acceleration, the saturation bounding only the catch-up (after an infeasible
interval the error is large: unsaturated, the catch-up asks more than the wrists' torque). With
``<task>_relative = 1`` the goal is the reference added to where the task was at the first tick.

Joint limits (eq. 40, 42). Each joint has soft limits, the URDF's moved inside by ``jlc_margin``. A joint
becomes violating when q + T q̇ passes a soft limit (T = ``jlc_lookahead``: braking starts before it is
reached), and stays violating while the tasks below would push it further out: their demand is
Σ_k J̄_k (ẍ_ref(k) − d_k) over the operational levels, each with its own (damped) dynamically consistent
inverse J̄_k = A⁻¹ J_kᵀ (J_k A⁻¹ J_kᵀ + δ I)⁻¹ and no JLC (what they would do if the joint were free), plus
the posture spring. It is released once that demand points inwards. The violating joints' reference is
eq. 44 towards their soft limit, (x_t = q_limit). Without the hold, a joint held at its limit would
toggle in and out of S_violating every tick; without the release, a limit once reached would lock.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs

from ..sot import linalg as la
from . import hierarchy as hi
from .dynamics import Dynamics, Support, Task, support

DEMAND_DAMPING = 1e-3
"""δ of the release test's damped inverses [1/kg]: only the sign of the demand matters."""


@dataclass(frozen=True)
class Spec:
    """What the controller is built with (a rebuild changes it): operational tasks in priority order (``com``
    or a frame key of the robot) and the soles that can support (name -> frame key)."""

    tasks: tuple[str, ...] = ("com", "left_hand", "right_hand")
    soles: tuple[tuple[str, str], ...] = (("left_foot", "left_sole"), ("right_foot", "right_sole"))
    jlc: bool = True
    jlc_joints: tuple[int, ...] | None = None
    """the joints (indices) the JLC level watches; None: all"""
    jlc_slots: int = 4
    """rows of the JLC level: at most this many joints are held at their limits at once (the first ones in
    joint order; a joint past the slots is reported, not held)"""
    hold_joints: tuple[int, ...] = ()
    """joints no task uses that the top level holds at their posture (fixed rows above the slots): Talos'
    grippers, whose rest is their stop and whose 1 g m² would otherwise swing against it whenever the arm
    accelerates"""
    torque_scaled: tuple[str, ...] = ("left_hand", "right_hand")
    """the levels the effort limits scale down (parameter ``torque_limit``), with one share for all: the tasks
    below the balance, whose torque can give way without the robot falling"""


@dataclass(frozen=True)
class Model:
    """The tasks of a spec at the symbolic state, with the support applied."""

    dyn: Dynamics
    tasks: dict[str, Task]
    joints: Task
    support: Support | None


def build_model(dyn: Dynamics, spec: Spec, support_active: list, support_damping) -> Model:
    """The operational tasks and the joint task of ``spec``; with soles, under their support."""
    free = {name: dyn.com_task() if name == "com" else dyn.frame_task(name) for name in spec.tasks}
    joints = dyn.joint_task()
    sup = None
    if spec.soles:
        soles = [dyn.frame_6d(key) for _, key in spec.soles]
        refs = [-support_damping * s.rate for s in soles]
        sup = support(dyn, soles, support_active, refs)
        free = {name: sup.apply(t) for name, t in free.items()}
        joints = sup.apply(joints)
    return Model(dyn, free, joints, sup)


def task_reference(x, xd, goal, goal_vel, goal_acc, kp, kv, vmax):
    """ẍ_ref of eq. 44-45 with feed-forward (module docstring)."""
    pull = (kp / kv) * (goal - x)
    speed = cs.sqrt(cs.dot(pull, pull))
    nu = cs.fmin(1.0, vmax / cs.fmax(speed, 1e-12))
    return goal_acc - kv * (xd - goal_vel - nu * pull)


def selected_joints(model: Model, selection: cs.SX) -> Task:
    """The joint task's rows picked by ``selection`` [s x n] (S_violating of eq. 42), under the support."""
    dyn = model.dyn
    jac_sys = cs.horzcat(cs.SX(selection.size1(), 6), selection)
    task = Task(cs.mtimes(selection, dyn.q[7:]), jac_sys, selection, -cs.mtimes(selection, dyn.drift_solve[6:]),
                cs.mtimes(selection, dyn.v[6:]))
    return model.support.apply(task) if model.support is not None else task


def slots(active: list, count: int) -> tuple[cs.SX, list]:
    """Put the active candidates (0/1 each) into ``count`` slots in index order: the weights w [count x len]
    (w[s, j] = 1 when candidate j is the s-th active one) and whether each candidate got a slot."""
    w = cs.SX(count, len(active))
    before = cs.SX(0.0)
    placed = []
    for j, a in enumerate(active):
        for s in range(count):
            w[s, j] = cs.if_else(before == s, a, 0.0)
        placed.append(a * cs.if_else(before < count, 1.0, 0.0))
        before = before + a
    return w, placed


def solve(model: Model, spec: Spec, selection: cs.SX, slot_active: list, jlc_ref: cs.SX, task_active: list,
          task_refs: list, thresholds: list) -> list:
    """The hierarchy: JLC on the joints ``selection`` picks (S_violating [s x n], slot i used when
    slot_active[i] is 1, its references jlc_ref [s]), then the operational tasks
    (:func:`cosot.models.wbc.hierarchy.solve`)."""
    out = []
    if spec.jlc:
        sel = selected_joints(model, selection)
        out.append(hi.Level("jlc", sel.jac, sel.drift, jlc_ref, list(slot_active), robust=False))
    for name, on, ref, eps in zip(spec.tasks, task_active, task_refs, thresholds):
        t = model.tasks[name]
        out.append(hi.Level(name, t.jac, t.drift, ref, [on] * t.jac.size1(), True, eps, weighted(model, name)))
    return hi.solve(out, model.dyn.inv_inertia_times, model.dyn.n)


def weighted(model: Model, name: str) -> cs.SX:
    """G = J A⁻¹ of an operational task, computed once for the hierarchy and the release test."""
    cache = model.__dict__.setdefault("_weighted", {})
    if name not in cache:
        cache[name] = model.dyn.inv_inertia_times(model.tasks[name].jac.T).T
    return cache[name]


def inertia_times(dyn: Dynamics, x: cs.SX) -> cs.SX:
    """A x for the joint-space inertia A of eq. 6: A = S_q M S̄_q (since M S̄_q = S_qᵀ A, eq. 3)."""
    return cs.mtimes(dyn.mass, cs.mtimes(dyn.sbar, x))[6:]


def demand(model: Model, spec: Spec, task_active: list, task_refs: list) -> cs.SX:
    """Σ_k J̄_k (ẍ_ref(k) − d_k) over the active operational tasks without the JLC (the release test)."""
    out = cs.SX(model.dyn.n, 1)
    for name, on, ref in zip(spec.tasks, task_active, task_refs):
        t = model.tasks[name]
        g = weighted(model, name)
        gram = cs.mtimes(g, t.jac.T) + DEMAND_DAMPING * cs.SX.eye(t.jac.size1())
        out = out + on * cs.mtimes(g.T, la.spd_solve(gram, ref - t.drift))
    return out


@dataclass(frozen=True)
class JointLimits:
    lower: cs.SX
    upper: cs.SX
    margin: cs.SX
    lookahead: cs.SX
    kp: cs.SX
    kv: cs.SX
    vmax: cs.SX
    enabled: cs.SX


def violating(q, qd, side_prev, push, lim: JointLimits):
    """S_violating (eq. 42) as a side per joint: +1 upper, −1 lower, 0 free (module docstring)."""
    upper, lower = lim.upper - lim.margin, lim.lower + lim.margin
    predicted = q + lim.lookahead * qd
    sides, targets = [], []
    for j in range(q.numel()):
        up = cs.logic_or(predicted[j] > upper[j], cs.logic_and(side_prev[j] > 0.5, push[j] > 0))
        lo = cs.logic_or(predicted[j] < lower[j], cs.logic_and(side_prev[j] < -0.5, push[j] < 0))
        on = lim.enabled > 0.5
        up = cs.logic_and(on, up)
        lo = cs.logic_and(cs.logic_and(on, lo), cs.logic_not(up))
        sides.append(cs.if_else(up, 1.0, cs.if_else(lo, -1.0, 0.0)))
        targets.append(cs.if_else(up, upper[j], lower[j]))
    return cs.vertcat(*sides), cs.vertcat(*targets)


def joint_limit_reference(q, qd, target, lim: JointLimits) -> cs.SX:
    """Eq. 44-45 per joint towards its soft limit."""
    des = (lim.kp / lim.kv) * (target - q)
    nu = cs.fmin(1.0, lim.vmax / cs.fmax(cs.fabs(des), 1e-12))
    return -lim.kv * (qd - nu * des)
