"""The stack of tasks of paper 000 III-B.6: tasks in priority order, resolved by eq. 8-9.

A :class:`StackOfTasks` binds each feature's desired value to a source -- an
input port of the kernel (a desired feature plugged to another entity's
output) or a kernel parameter -- and builds, over casadi SX, the control law
q -> dq of the whole stack for given references, gains and activations. The
kernel (:mod:`cosot.models.sot.kernel`) wraps it with the robot's state and
the integration of the command.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import casadi as cs
import numpy as np

from . import hierarchy
from .hierarchy import INERTIA, Level
from .inertia import factor, velocity_parents
from .task import Task, TaskValue

INPUT = "input"
PARAMETER = "parameter"


@dataclass(frozen=True)
class Source:
    """Where a feature's desired value (or its rate) comes from in the kernel."""

    kind: str
    """``"input"`` (a port) or ``"parameter"``"""
    name: str
    """the port's or parameter's name"""
    start: tuple[float, ...]
    """start value"""
    unit: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if self.kind not in (INPUT, PARAMETER):
            raise ValueError(f"source '{self.name}': kind must be 'input' or 'parameter', got {self.kind!r}")
        if not self.name.isidentifier():
            raise ValueError(f"source name {self.name!r} must be an identifier")

    @property
    def size(self) -> int:
        return len(self.start)


@dataclass(frozen=True)
class Binding:
    """The sources of one feature: its reference and, optionally, the reference's rate (an input)."""

    reference: Source
    velocity: Source | None = None


@dataclass(frozen=True)
class StackTask:
    """A task of the stack and the bindings of its features (same order)."""

    task: Task
    bindings: tuple[Binding, ...]

    def __post_init__(self) -> None:
        if len(self.bindings) != len(self.task.features):
            raise ValueError(f"task '{self.task.name}': {len(self.task.features)} features, "
                             f"{len(self.bindings)} bindings")
        for f, b in zip(self.task.features, self.bindings):
            if b.reference.size != f.reference_size:
                raise ValueError(f"task '{self.task.name}': the {f.kind} feature's reference "
                                 f"'{b.reference.name}' needs {f.reference_size} values, its start has "
                                 f"{b.reference.size}")
            if b.velocity is not None:
                if f.velocity_size == 0:
                    raise ValueError(f"task '{self.task.name}': the {f.kind} feature takes no reference velocity")
                if b.velocity.kind != INPUT or b.velocity.size != f.velocity_size:
                    raise ValueError(f"task '{self.task.name}': the velocity of the {f.kind} feature must be "
                                     f"an input of size {f.velocity_size}")


@dataclass(frozen=True)
class Control:
    """What :meth:`StackOfTasks.control` returns (SX)."""

    dq: cs.SX
    """[nv] joint velocity (pinocchio's v convention)"""
    tasks: tuple[TaskValue, ...]
    levels: tuple[Level, ...]
    solution: hierarchy.Solution


@dataclass
class StackOfTasks:
    """Tasks in priority order (highest first) on one robot.

    :param robot: a :class:`~cosot.models.robot.symbolic.SymbolicRobot` (its ``q`` is the configuration).
    :param tasks: the tasks and their bindings, highest priority first.
    :param damping: start value of mu (each level's own damped pseudo-inverse).
    :param projector_damping: start value of mu_P (the projectors).
    """

    robot: object
    tasks: Sequence[StackTask]
    name: str = "sot"
    description: str = ""
    damping: float = 1e-2
    projector_damping: float = 1e-6
    source_file: str | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.tasks = tuple(self.tasks)
        if not self.tasks:
            raise ValueError(f"stack '{self.name}' has no task")
        names = [t.task.name for t in self.tasks]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"stack '{self.name}': task names must be unique, repeated: {dup}")
        self._check_sources()

    def _check_sources(self) -> None:
        seen: dict[str, Source] = {}
        for st in self.tasks:
            for b in st.bindings:
                for src in (b.reference, b.velocity):
                    if src is None:
                        continue
                    other = seen.get(src.name)
                    if other is not None and (other.kind != src.kind or other.size != src.size):
                        raise ValueError(f"stack '{self.name}': '{src.name}' is used as a {other.kind} of size "
                                         f"{other.size} and as a {src.kind} of size {src.size}")
                    seen[src.name] = src

    # --- the sources, in the order the kernel concatenates them ------------------------

    def sources(self, kind: str) -> list[Source]:
        """Distinct reference and velocity sources of one kind, first use first."""
        out: dict[str, Source] = {}
        for st in self.tasks:
            for b in st.bindings:
                for src in (b.reference, b.velocity):
                    if src is not None and src.kind == kind and src.name not in out:
                        out[src.name] = src
        return list(out.values())

    @property
    def task_names(self) -> list[str]:
        return [st.task.name for st in self.tasks]

    @property
    def error_size(self) -> int:
        return sum(st.task.dim for st in self.tasks)

    @property
    def uses_inertia(self) -> bool:
        return any(st.task.weighting == INERTIA for st in self.tasks)

    # --- the control law ------------------------------------------------------------------

    @property
    def damped_tasks(self) -> list[str]:
        """tasks with their own damping parameter"""
        return [st.task.name for st in self.tasks if st.task.damping is not None]

    def control(self, values: dict[str, cs.SX], gains: Sequence, activations: Sequence, damping,
                projector_damping, task_damping: dict | None = None) -> Control:
        """dq at ``robot.q`` for the sources' values (name -> SX), per-task gains and activations,
        and the own dampings of :attr:`damped_tasks` (name -> SX)."""
        robot = self.robot
        task_damping = task_damping or {}
        task_values, levels = [], []
        for st, gain, act in zip(self.tasks, gains, activations):
            refs = [values[b.reference.name] for b in st.bindings]
            vels = [None if b.velocity is None else values[b.velocity.name] for b in st.bindings]
            tv = st.task.evaluate(robot, refs, vels, gain)
            task_values.append(tv)
            levels.append(Level(tv.jacobian, tv.rate, act, st.task.weighting, st.task.selection(robot),
                                task_damping.get(st.task.name)))
        inertia = factor(robot.mass_matrix(), velocity_parents(robot.tree)) if self.uses_inertia else None
        sol = hierarchy.solve(levels, damping, projector_damping, inertia)
        return Control(sol.dq, tuple(task_values), tuple(levels), sol)

    def symbols(self) -> "ControlSymbols":
        """Fresh SX symbols for every argument of the control law."""
        n = len(self.tasks)
        return ControlSymbols(
            values={s.name: cs.SX.sym(s.name, s.size) for kind in (INPUT, PARAMETER) for s in self.sources(kind)},
            gains=cs.SX.sym("gains", n), activations=cs.SX.sym("active", n),
            damping=cs.SX.sym("damping"), projector_damping=cs.SX.sym("projector_damping"),
            task_damping=cs.SX.sym("task_damping", len(self.damped_tasks)))

    def control_function(self, prefix: str | None = None, diagnostics: bool = False) -> cs.Function:
        """casadi Function ``(q, <sources...>, gains, active, damping, projector_damping, task_damping)
        -> (dq, error, task_errors, ...)``.

        Inputs after q are the sources in :meth:`sources` order (inputs, then parameters);
        ``task_damping`` holds the own dampings of :attr:`damped_tasks`, in that order.
        With ``diagnostics``, also each task's e, J, de*/dt and Z_i (one output each).
        """
        prefix = prefix or self.name
        sym = self.symbols()
        gains = [sym.gains[i] for i in range(len(self.tasks))]
        acts = [sym.activations[i] for i in range(len(self.tasks))]
        own = {name: sym.task_damping[k] for k, name in enumerate(self.damped_tasks)}
        ctl = self.control(sym.values, gains, acts, sym.damping, sym.projector_damping, own)
        error = cs.vertcat(*[tv.error for tv in ctl.tasks])
        norms = cs.vertcat(*[cs.norm_2(tv.error) for tv in ctl.tasks])
        outs = {"dq": ctl.dq, "error": error, "task_errors": norms}
        if diagnostics:
            for st, tv, z in zip(self.tasks, ctl.tasks, ctl.solution.schur):
                outs[f"{st.task.name}_e"] = tv.error
                outs[f"{st.task.name}_J"] = cs.densify(tv.jacobian)
                outs[f"{st.task.name}_rate"] = tv.rate
                outs[f"{st.task.name}_Z"] = cs.SX(0, 0) if z is None else cs.densify(z)
        names_in = ["q", *sym.values, "gains", "active", "damping", "projector_damping", "task_damping"]
        args = [self.robot.q, *sym.values.values(), sym.gains, sym.activations, sym.damping,
                sym.projector_damping, sym.task_damping]
        exprs = cs.cse([cs.densify(e) for e in outs.values()])
        return cs.Function(f"{prefix}_control", args, exprs, names_in, list(outs))

    def describe(self) -> str:
        lines = [f"stack '{self.name}' ({self.error_size} rows, highest priority first):"]
        for k, st in enumerate(self.tasks, 1):
            srcs = ", ".join(f"{b.reference.kind} {b.reference.name}" + (f" (+ rate {b.velocity.name})"
                                                                          if b.velocity else "")
                             for b in st.bindings)
            lines.append(f"  {k}. {st.task.describe()} <- {srcs}")
        return "\n".join(lines)


@dataclass(frozen=True)
class ControlSymbols:
    values: dict[str, cs.SX]
    gains: cs.SX
    activations: cs.SX
    damping: cs.SX
    projector_damping: cs.SX
    task_damping: cs.SX


def start_values(stack: StackOfTasks, kind: str) -> np.ndarray:
    parts = [np.asarray(s.start, float) for s in stack.sources(kind)]
    return np.concatenate(parts) if parts else np.zeros(0)
