"""The Stack of Tasks (paper 000 II, III-B.4-7, IV-C) as a cosot kernel.

What is where:

* ``features/``: s, s* and J (eq. 5-7) of each feature kind, one per file -- 6D pose,
  relative 6D pose, CoM, waist height with no roll and pitch, posture, joint limits,
  and the generic vector feature they derive from;
* :mod:`task`: stacked features (eq. 10) with the law de* = -lambda e (eq. 3);
* :mod:`hierarchy`: the prioritized resolution of eq. 8-9 with damped pseudo-inverses
  and projectors, and the inertia-weighted pseudo-inverse of eq. 12-14
  (:mod:`inertia`: solves with M(q) along the kinematic tree);
* :mod:`stack`: tasks in priority order bound to their references (inputs or parameters);
* :mod:`kernel`: the ``sot`` entity (init, step, output; ports and parameters) with the
  command integrated on the configuration manifold (:mod:`integrate`);
* :mod:`loader`: stack description files (``stacks/*.toml``) -> stack -> kernel;
  ``stacks/walking.toml`` is paper 001 VI-A's task set;
* :mod:`reference` and :mod:`reference_hierarchy`: the numpy + pinocchio reference.

What can change while the kernel runs, and what needs a rebuild:

* at run time (inputs): every reference wired as an input (``com_ref``, the feet and
  hand poses, their rates), each task's activation ``<task>_active`` (0 drops the task
  exactly, from the next tick), the measured ``base_pose`` and ``q``;
* at run time (tunable parameters): each task's gain ``<task>_gain``, ``damping``,
  ``projector_damping`` and the per-task ``<task>_damping``, references declared as
  parameters (``waist_height``, ``posture_ref``, ``joint_limits_ref``), ``close_loop``,
  the joint clamp and velocity scaling and their limits;
* rebuild (edit the stack file): the list of tasks and their priority order, the
  features of each task, their frames and masks, which references are inputs or
  parameters and their names, feed-forward inputs, the weighting of a task
  (identity or inertia), whether a task has its own damping parameter.
"""

from .hierarchy import Level, solve
from .kernel import RobotData, build_entity
from .loader import STACKS, StackFileError, load_entity, load_stack, walking_entity
from .stack import Binding, Source, StackOfTasks, StackTask
from .task import Task

__all__ = ["Binding", "Level", "RobotData", "STACKS", "Source", "StackFileError", "StackOfTasks", "StackTask",
           "Task", "build_entity", "load_entity", "load_stack", "solve", "walking_entity"]
