"""Read a stack description file (TOML) into a :class:`StackOfTasks` and its kernel.

Format (see ``stacks/walking.toml``)::

    [stack]
    name = "walking"                # names the entity (C symbols <name>_step, ...)
    description = "..."
    robot = "talos"                 # the only robot cosot models
    damping = 1e-2                  # start value of mu (tunable parameter)
    projector_damping = 1e-6        # start value of mu_P (tunable parameter)
    step = 0.005                    # default control period [s]

    [[tasks]]                       # one table per task, highest priority first
    name = "left_foot"              # identifier: ports <name>_active, parameter <name>_gain
    gain = 10.0                     # lambda [1/s]
    weighting = "identity"          # or "inertia" (eq. 12-14, force tasks)
    # damping = 0.05                # optional: this task's own mu (parameter <name>_damping)

    [[tasks.features]]              # one or more features, stacked (eq. 10)
    type = "pose"                   # pose | relative_pose | com | waist | posture | joint_limits
    frame = "left_sole"             # a frame key of the robot (pose, relative_pose, waist)
    input = "left_foot_ref"         # the reference is this input port ...
    # parameter = "..."             # ... or this parameter (exactly one of the two)
    # velocity = "left_foot_vel"    # optional input: the reference's rate (feed-forward)
    # mask = ["x", "y"]             # optional rows to keep
    # start = [...]                 # optional start value (default: the feature at half-sitting)

Other keys: ``reference_frame`` (relative_pose), ``joints`` (posture,
joint_limits: pinocchio joint names, default all), ``margin`` and ``width``
(joint_limits). Every error names the file and line at fault.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
import tomllib
from pathlib import Path

import numpy as np

from .features import (ComFeature, JointLimitsFeature, PoseFeature, PostureFeature, RelativePoseFeature,
                       WaistFeature)
from .features.posture import actuated_joints
from .kernel import RobotData, build_entity
from .stack import INPUT, PARAMETER, Binding, Source, StackOfTasks, StackTask
from .task import Task

STACKS = Path(__file__).resolve().parent / "stacks"
STACK_KEYS = {"name", "description", "robot", "damping", "projector_damping", "step"}
TASK_KEYS = {"name", "gain", "weighting", "damping", "features"}
FEATURE_KEYS = {
    "pose": {"frame", "mask"},
    "relative_pose": {"frame", "reference_frame", "mask"},
    "com": {"mask"},
    "waist": {"frame", "mask"},
    "posture": {"joints"},
    "joint_limits": {"joints", "margin", "width"},
}
COMMON_FEATURE_KEYS = {"type", "input", "parameter", "velocity", "start"}


class StackFileError(ValueError):
    """A stack description file is malformed; the message names the file and line."""


class _Lines:
    """Line numbers of [[tasks]] / [[tasks.features]] tables and their keys (tomllib gives none)."""

    _HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.]+)\s*\]\]?")
    _KEY = re.compile(r"^\s*([A-Za-z0-9_]+)\s*=")

    def __init__(self, text: str):
        self.where: dict[tuple, int] = {}
        task, feature, table = -1, -1, ""
        for lineno, line in enumerate(text.splitlines(), 1):
            if line.lstrip().startswith("#"):
                continue
            m = self._HEADER.match(line)
            if m:
                table = m.group(1)
                if table == "tasks":
                    task, feature = task + 1, -1
                    self.where[("task", task)] = lineno
                elif table == "tasks.features":
                    feature += 1
                    self.where[("feature", task, feature)] = lineno
                else:
                    self.where[(table,)] = lineno
                continue
            k = self._KEY.match(line)
            if k:
                key = k.group(1)
                if table == "tasks":
                    self.where.setdefault(("task", task, key), lineno)
                elif table == "tasks.features":
                    self.where.setdefault(("feature", task, feature, key), lineno)
                else:
                    self.where.setdefault((table, key), lineno)

    def line(self, *path) -> int | None:
        while path:
            if path in self.where:
                return self.where[path]
            path = path[:-1]
        return None


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        text = path.read_text()
        try:
            self.data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise StackFileError(f"{path}: not valid TOML: {exc}") from None
        self.lines = _Lines(text)

    def fail(self, where: tuple, message: str):
        line = self.lines.line(*where)
        raise StackFileError(f"{self.path}{'' if line is None else f':{line}'}: {message}")

    def check_keys(self, table: dict, allowed: set[str], where: tuple, what: str) -> None:
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, sorted(allowed), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                self.fail(where + (key,), f"unknown key '{key}' in {what}{hint}; allowed: {', '.join(sorted(allowed))}")

    def number(self, value, where: tuple, what: str, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(where, f"{what} must be a finite number, got {value!r}")
        if positive and value <= 0:
            self.fail(where, f"{what} must be > 0, got {value!r}")
        if nonneg and value < 0:
            self.fail(where, f"{what} must be >= 0, got {value!r}")
        return float(value)


@functools.cache
def _talos():
    from ..robot import symbolic, talos

    limits = talos.joint_limits()
    return symbolic.talos(), RobotData(talos.half_sitting(), limits.lower, limits.upper, limits.velocity,
                                       talos.ACTUATED_JOINT_NAMES)


def load_stack(path: str | Path) -> tuple[StackOfTasks, RobotData, float]:
    """The stack of a description file, the robot's data and the default control period [s]."""
    rd = _Reader(Path(path))
    data = rd.data
    rd.check_keys(data, {"stack", "tasks"}, (), "the stack file")
    head = data.get("stack", {})
    if not isinstance(head, dict):
        rd.fail(("stack",), "[stack] must be a table")
    rd.check_keys(head, STACK_KEYS, ("stack",), "[stack]")
    name = head.get("name", Path(path).stem)
    if not isinstance(name, str) or not name.isidentifier():
        rd.fail(("stack", "name"), f"the stack name must be an identifier (it names C symbols), got {name!r}")
    robot_name = head.get("robot", "talos")
    if robot_name != "talos":
        rd.fail(("stack", "robot"), f"robot '{robot_name}' is unknown; cosot models 'talos'")
    robot, robot_data = _talos()
    damping = rd.number(head.get("damping", 1e-2), ("stack", "damping"), "damping", nonneg=True)
    proj = rd.number(head.get("projector_damping", 1e-6), ("stack", "projector_damping"), "projector_damping",
                     nonneg=True)
    period = rd.number(head.get("step", 0.005), ("stack", "step"), "step", positive=True)
    tasks_data = data.get("tasks")
    if not isinstance(tasks_data, list) or not tasks_data:
        rd.fail(("stack",), "the file declares no task; add [[tasks]] tables, highest priority first")

    tasks = [_task(rd, i, t, robot, robot_data) for i, t in enumerate(tasks_data)]
    names = [st.task.name for st in tasks]
    for i, n in enumerate(names):
        if n in names[:i]:
            rd.fail(("task", i, "name"), f"task name '{n}' is used twice; task names must be unique")
    try:
        stack = StackOfTasks(robot, tasks, name=name, description=head.get("description", ""),
                             damping=damping, projector_damping=proj, source_file=str(path))
    except ValueError as exc:
        rd.fail(("stack",), str(exc))
    return stack, robot_data, period


def _task(rd: _Reader, i: int, table, robot, robot_data) -> StackTask:
    where = ("task", i)
    if not isinstance(table, dict):
        rd.fail(where, "each [[tasks]] entry must be a table")
    rd.check_keys(table, TASK_KEYS, where, "a [[tasks]] table")
    name = table.get("name")
    if not isinstance(name, str) or not name.isidentifier():
        rd.fail(where + ("name",), f"the task needs a name that is an identifier, got {name!r}")
    gain = rd.number(table.get("gain", 1.0), where + ("gain",), f"task '{name}': gain", positive=True)
    feats = table.get("features")
    if not isinstance(feats, list) or not feats:
        rd.fail(where, f"task '{name}' has no feature; add a [[tasks.features]] table under it")
    features, bindings = [], []
    for k, ft in enumerate(feats):
        f, b = _feature(rd, (("feature", i, k)), ft, name, robot, robot_data)
        features.append(f)
        bindings.append(b)
    own = None
    if "damping" in table:
        own = rd.number(table["damping"], where + ("damping",), f"task '{name}': damping", nonneg=True)
    try:
        task = Task(name, features, gain, table.get("weighting", "identity"), own)
        return StackTask(task, tuple(bindings))
    except ValueError as exc:
        rd.fail(where, str(exc))


def _feature(rd: _Reader, where: tuple, table, task: str, robot, robot_data):
    if not isinstance(table, dict):
        rd.fail(where, "each [[tasks.features]] entry must be a table")
    kind = table.get("type")
    if kind not in FEATURE_KEYS:
        close = difflib.get_close_matches(str(kind), list(FEATURE_KEYS), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        rd.fail(where + ("type",), f"task '{task}': feature type {kind!r} is unknown{hint}; "
                                   f"known: {', '.join(FEATURE_KEYS)}")
    rd.check_keys(table, FEATURE_KEYS[kind] | COMMON_FEATURE_KEYS, where, f"a {kind} feature")
    try:
        feature = _make_feature(kind, table, robot, robot_data)
    except (ValueError, TypeError) as exc:
        key = next((k for k in ("joints", "mask", "margin", "width", "frame") if k in str(exc) and k in table), None)
        rd.fail(where + ((key,) if key else ()), f"task '{task}': {exc}")
    needed = {"pose": ("frame",), "relative_pose": ("frame", "reference_frame")}.get(kind, ())
    for key in needed:
        if key not in table:
            rd.fail(where, f"task '{task}': a {kind} feature needs {key} = \"<frame>\"; frames: "
                           f"{', '.join(robot.frames)}")
    for key in ("frame", "reference_frame"):
        if key in table and table[key] not in robot.frames:
            rd.fail(where + (key,), f"task '{task}': frame '{table[key]}' is not a frame of the robot; "
                                    f"known: {', '.join(robot.frames)}")
    has_in, has_par = "input" in table, "parameter" in table
    if has_in == has_par:
        rd.fail(where, f"task '{task}': give the {kind} feature's reference as exactly one of "
                       "input = \"<port>\" or parameter = \"<name>\"")
    src_name = table["input" if has_in else "parameter"]
    if not isinstance(src_name, str) or not src_name.isidentifier():
        rd.fail(where + ("input" if has_in else "parameter",), f"task '{task}': {src_name!r} is not an identifier")
    if "start" in table:
        start = np.asarray(table["start"], dtype=float).ravel()
        if start.size != feature.reference_size:
            rd.fail(where + ("start",), f"task '{task}': start needs {feature.reference_size} values, "
                                        f"got {start.size}")
    else:
        start = feature.current_reference(robot, robot_data.q_start)
    reference = Source(INPUT if has_in else PARAMETER, src_name, tuple(start), feature.reference_unit,
                       feature.reference_description)
    velocity = None
    if "velocity" in table:
        if feature.velocity_size == 0:
            rd.fail(where + ("velocity",), f"task '{task}': a {kind} feature takes no reference velocity")
        vname = table["velocity"]
        if not isinstance(vname, str) or not vname.isidentifier():
            rd.fail(where + ("velocity",), f"task '{task}': velocity {vname!r} is not an identifier")
        velocity = Source(INPUT, vname, (0.0,) * feature.velocity_size, feature.velocity_unit,
                          f"rate of {src_name} (feed-forward)")
    return feature, Binding(reference, velocity)


def _make_feature(kind: str, table: dict, robot, robot_data):
    mask = table.get("mask")
    if kind == "pose":
        return PoseFeature(table.get("frame", ""), mask)
    if kind == "relative_pose":
        return RelativePoseFeature(table.get("frame", ""), table.get("reference_frame", ""), mask)
    if kind == "com":
        return ComFeature(mask)
    if kind == "waist":
        return WaistFeature(table.get("frame", "base"), mask)
    names = [j.name for j in actuated_joints(robot)]
    joints = table.get("joints", names)
    unknown = [j for j in joints if j not in names]
    if unknown:
        raise ValueError(f"joints {unknown} are not actuated joints; known: {', '.join(names)}")
    if kind == "posture":
        return PostureFeature(names, joints)
    idx = [names.index(j) for j in joints]
    return JointLimitsFeature(joints, robot_data.lower[idx], robot_data.upper[idx],
                              float(table.get("margin", 0.05)), float(table.get("width", 0.02)))


def load_entity(path: str | Path, prefix: str | None = None):
    """The kernel entity of a stack file (``prefix`` defaults to the stack's name)."""
    stack, robot_data, period = load_stack(path)
    return build_entity(stack, robot_data, prefix or stack.name, period)


def walking_entity(prefix: str = "sot"):
    """The walking stack of paper 001 VI-A (``stacks/walking.toml``) as the ``sot`` entity."""
    return load_entity(STACKS / "walking.toml", prefix)
