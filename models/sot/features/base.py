"""The feature of paper 000 III-B.4: s(q), its desired value s*, and J = L_s M J_q.

A feature is one concept per file on this base. It is evaluated once, over
casadi SX, on a :class:`~cosot.models.robot.symbolic.SymbolicRobot` whose
configuration symbol ``robot.q`` [nq] the expressions depend on; the desired
value arrives as an SX vector too (a kernel parameter or an input port plugged
to another entity's output: the paper's ``set featureCom.sdes featureComDes``
and ``plug PGselec.scomref featureComDes.errorIN``).

Every feature gives the error e = s - s* (eq. 5; on a rotation, the log map of
the rotation between them, said in each file) and its Jacobian J with
de/dt = J v (eq. 1, 6, 7) for the velocity v of pinocchio's convention (base
twist in the base frame, then the joint rates). A mask keeps a subset of the
rows of e and J (for instance the x and y of the CoM).

A feature may also accept the desired value's own rate (``velocity_size > 0``):
``feedforward`` is then the de/dt that the reference's motion alone would cause,
with the sign that the task adds to -lambda e (eq. 3 with feed-forward).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import ClassVar, Sequence

import casadi as cs
import numpy as np


@dataclass(frozen=True)
class FeatureValue:
    """The feature at one configuration (all SX)."""

    value: cs.SX
    """s, the current feature (its layout is said by each feature)"""
    desired: cs.SX
    """s*, the desired feature, laid out like ``value``"""
    error: cs.SX
    """e [dim]"""
    jacobian: cs.SX
    """J [dim x nv], de/dt = J v"""
    feedforward: cs.SX
    """[dim], the reference's contribution to de*/dt (zeros without a reference velocity)"""


class Feature(abc.ABC):
    """Base of every feature: row names, mask, the desired value's description.

    :param mask: names of the rows to keep (default: all), in any order; they are
        kept in the feature's own row order.
    """

    kind: ClassVar[str]
    """the ``type`` that names the feature in a stack file"""
    reference_unit: ClassVar[str] = ""
    velocity_unit: ClassVar[str] = ""

    def __init__(self, mask: Sequence[str] | None = None):
        rows = self.rows
        if mask is None:
            self.mask = tuple(range(len(rows)))
        else:
            unknown = [r for r in mask if r not in rows]
            if unknown or not mask:
                raise ValueError(f"{self.kind} feature: mask {list(mask)} must name some of the rows "
                                 f"{list(rows)}" + (f" (unknown: {unknown})" if unknown else ""))
            self.mask = tuple(i for i, r in enumerate(rows) if r in set(mask))

    # --- what a subclass says -------------------------------------------------

    @property
    @abc.abstractmethod
    def rows(self) -> tuple[str, ...]:
        """names of the rows of e and J before the mask"""

    @property
    @abc.abstractmethod
    def reference_size(self) -> int:
        """size of s* as it arrives (a pose is 7: position, quaternion w x y z)"""

    @property
    def reference_description(self) -> str:
        return f"desired {self.kind}"

    @property
    def velocity_size(self) -> int:
        """size of the reference velocity it accepts for a feed-forward (0: none)"""
        return 0

    @abc.abstractmethod
    def _evaluate(self, robot, reference: cs.SX, velocity: cs.SX | None) -> FeatureValue:
        """The full (unmasked) value; ``velocity`` is None unless a feed-forward is wired."""

    @abc.abstractmethod
    def current_reference(self, robot, q: np.ndarray) -> np.ndarray:
        """The s* for which e = 0 at the configuration q [nq] (start values of references)."""

    # --- shared -------------------------------------------------------------------

    @property
    def dim(self) -> int:
        return len(self.mask)

    def selection(self, robot) -> tuple[int, ...] | None:
        """velocity indices (after the mask) when J is the constant selection of those rows
        of I (posture), else None"""
        return None

    def evaluate(self, robot, reference: cs.SX, velocity: cs.SX | None = None) -> FeatureValue:
        """e, J (and s, s*, feed-forward) at ``robot.q``, with the mask applied."""
        if reference.numel() != self.reference_size:
            raise ValueError(f"{self.kind} feature: the reference has {reference.numel()} values, "
                             f"{self.reference_size} expected")
        if velocity is not None and velocity.numel() != self.velocity_size:
            raise ValueError(f"{self.kind} feature: the reference velocity has {velocity.numel()} values, "
                             f"{self.velocity_size} expected")
        full = self._evaluate(robot, reference, velocity)
        rows = list(self.mask)
        if rows == list(range(len(self.rows))):
            return full
        return FeatureValue(full.value, full.desired, full.error[rows], full.jacobian[rows, :],
                            full.feedforward[rows])

    def describe(self) -> str:
        masked = "" if self.dim == len(self.rows) else f" rows {[self.rows[i] for i in self.mask]}"
        return f"{self.kind}{masked}"


def check_frame(robot, key: str, what: str) -> str:
    if key not in robot.frames:
        raise ValueError(f"{what}: no frame '{key}' in the robot; known frames: {', '.join(robot.frames)}")
    return key


def placement_function(robot, key: str) -> cs.Function:
    """q -> (position [m], rotation) of a frame, for the numeric start values."""
    pos, rot = robot.frame_placement(key)
    return cs.Function(f"placement_{key}", [robot.q], [pos, rot])


def quaternion_wxyz_from_rotation(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method, w >= 0)."""
    rot = np.asarray(rot, dtype=float)
    tr = np.trace(rot)
    diag = np.diag(rot)
    k = int(np.argmax([tr, *diag]))
    if k == 0:
        w = 0.5 * np.sqrt(1 + tr)
        quat = np.array([w, (rot[2, 1] - rot[1, 2]) / (4 * w), (rot[0, 2] - rot[2, 0]) / (4 * w),
                         (rot[1, 0] - rot[0, 1]) / (4 * w)])
    else:
        i = k - 1
        j, l = (i + 1) % 3, (i + 2) % 3
        v = np.zeros(3)
        v[i] = 0.5 * np.sqrt(1 + 2 * rot[i, i] - tr)
        v[j] = (rot[j, i] + rot[i, j]) / (4 * v[i])
        v[l] = (rot[l, i] + rot[i, l]) / (4 * v[i])
        quat = np.array([(rot[l, j] - rot[j, l]) / (4 * v[i]), *v])
    quat = quat / np.linalg.norm(quat)
    return quat if quat[0] >= 0 else -quat
