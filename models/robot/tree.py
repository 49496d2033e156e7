"""The kinematic tree of a pinocchio model, read once into plain numpy data.

The symbolic library (:mod:`cosot.models.robot.symbolic`) walks this instead
of the pinocchio objects, so the joint types it supports are checked in one
place: a free flyer at the root, and revolute joints about a fixed axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FREE_FLYER = "free_flyer"
REVOLUTE = "revolute"

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


class UnsupportedJoint(ValueError):
    """The pinocchio model holds a joint the symbolic library cannot express."""


@dataclass(frozen=True)
class Joint:
    """One joint of the tree and the body it moves, in pinocchio's numbering."""

    index: int
    """pinocchio joint id (>= 1; 0 is the universe)"""
    name: str
    kind: str
    """FREE_FLYER or REVOLUTE"""
    parent: int
    idx_q: int
    idx_v: int
    placement_rotation: np.ndarray
    """rotation of the joint frame in its parent joint's frame (at q = 0)"""
    placement_translation: np.ndarray
    """[m], origin of the joint frame in its parent joint's frame"""
    axis: np.ndarray | None
    """unit rotation axis in the joint frame (revolute only)"""
    mass: float
    """[kg] of the body the joint moves (fixed children merged, as pinocchio does)"""
    lever: np.ndarray
    """[m], centre of mass in the joint frame"""
    inertia: np.ndarray
    """[kg m^2], rotational inertia about the centre of mass, joint-frame axes"""


@dataclass(frozen=True)
class Frame:
    name: str
    parent: int
    """pinocchio joint id the frame is attached to"""
    rotation: np.ndarray
    translation: np.ndarray


@dataclass(frozen=True)
class Tree:
    joints: tuple[Joint, ...]
    """joints 1..njoints-1; ``joints[k].index == k + 1``, parents come first"""
    nq: int
    nv: int
    gravity: np.ndarray
    """[m/s^2], linear gravity in the world frame"""
    armature: np.ndarray
    """[kg m^2] per velocity index, added to the mass-matrix diagonal (rotor inertia)"""
    frames: dict[str, Frame]
    root_is_free_flyer: bool

    def joint(self, index: int) -> Joint:
        return self.joints[index - 1]

    def support(self, index: int) -> list[int]:
        """Joint ids from the root down to ``index`` (universe excluded)."""
        chain = []
        while index > 0:
            chain.append(index)
            index = self.joint(index).parent
        return chain[::-1]

    def children(self, index: int) -> list[int]:
        return [j.index for j in self.joints if j.parent == index]

    @property
    def total_mass(self) -> float:
        return float(sum(j.mass for j in self.joints))


def read_tree(model) -> Tree:
    """Read a pinocchio model; raise :class:`UnsupportedJoint` on a joint type
    other than a root free flyer or a revolute joint about a fixed axis."""
    joints = []
    for idx in range(1, model.njoints):
        jmodel = model.joints[idx]
        short = jmodel.shortname()
        name = model.names[idx]
        parent = int(model.parents[idx])
        if short == "JointModelFreeFlyer":
            if idx != 1:
                raise UnsupportedJoint(
                    f"joint {name!r} is a free flyer but not the first joint; only the root joint may float"
                )
            kind, axis = FREE_FLYER, None
        elif short in _AXES:
            kind, axis = REVOLUTE, np.array(_AXES[short])
        elif short == "JointModelRevoluteUnaligned":
            kind, axis = REVOLUTE, np.array(jmodel.extract().axis, dtype=float)
            axis = axis / np.linalg.norm(axis)
        else:
            raise UnsupportedJoint(
                f"joint {name!r} is a {short}; the symbolic library supports a root "
                "JointModelFreeFlyer and revolute joints (RX, RY, RZ, RevoluteUnaligned). "
                "Lock or replace that joint in the URDF (e.g. pinocchio.buildReducedModel)."
            )
        if parent >= idx:
            raise UnsupportedJoint(f"joint {name!r} comes before its parent; pinocchio models never do")
        if idx > 1 and parent == 0 and joints and joints[0].kind == FREE_FLYER:
            raise UnsupportedJoint(
                f"joint {name!r} hangs from the universe next to a floating root; "
                "a floating-base model must be one tree under its free flyer"
            )
        placement = model.jointPlacements[idx]
        inertia = model.inertias[idx]
        joints.append(Joint(
            index=idx, name=name, kind=kind, parent=parent,
            idx_q=int(jmodel.idx_q), idx_v=int(jmodel.idx_v),
            placement_rotation=np.array(placement.rotation), placement_translation=np.array(placement.translation),
            axis=axis, mass=float(inertia.mass), lever=np.array(inertia.lever), inertia=np.array(inertia.inertia),
        ))
    frames: dict[str, Frame] = {}
    for f in model.frames:  # the first frame of a name wins, as in pinocchio's getFrameId
        frames.setdefault(f.name, Frame(
            f.name, int(f.parentJoint), np.array(f.placement.rotation), np.array(f.placement.translation)))
    return Tree(
        joints=tuple(joints), nq=int(model.nq), nv=int(model.nv),
        gravity=np.array(model.gravity.linear), armature=np.array(model.armature, dtype=float), frames=frames,
        root_is_free_flyer=bool(joints) and joints[0].kind == FREE_FLYER,
    )
