"""Talos's rigid-body tree as MuJoCo will see it, read from the pinocchio model.

There is one MuJoCo body per pinocchio joint, named after the URDF link the joint moves, with the
inertia pinocchio holds for that joint (the link plus every link fixed to it). Bodies are listed in
pinocchio's joint order (depth first), so MuJoCo's qpos/qvel follow pinocchio's q/v joint order.

A few jointless bodies are split off at fixed URDF joints where a force/torque sensor must measure
what lies beyond it: MuJoCo's force and torque sensors read the wrench between a body and its parent,
so the part beyond the sensor needs a body of its own. Their inertias are the fixed links beyond the
split, taken off the parent joint's body: the sum over the tree is unchanged.

Frames: a body's frame is the pinocchio joint frame (the URDF link frame); poses are relative to the
parent body, positions in [m].
"""

from __future__ import annotations

import dataclasses
import pathlib
import xml.etree.ElementTree as ET
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from . import talos

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


@dataclasses.dataclass(frozen=True)
class TalosSource:
    """What the MJCF is made from: talos.py's pinocchio model plus the URDF's geometries and SRDF data."""

    data_dir: pathlib.Path  # .../example-robot-data/robots/talos_data
    model: pin.Model  # talos.load_model() with the SRDF rotor parameters loaded (model.armature)
    visual: pin.GeometryModel
    collision: pin.GeometryModel
    half_sitting: np.ndarray  # (nq,) pinocchio configuration, free flyer quaternion (x, y, z, w)
    sole_size: tuple[float, float]  # (length along the sole x, width along y) [m], from the SRDF

    @property
    def mesh_root(self) -> pathlib.Path:
        return self.data_dir / "meshes"


def load_talos_source() -> TalosSource:
    model = talos.load_model()
    urdf, srdf = str(talos.urdf_path()), str(talos.srdf_path())
    share = str(talos.data_dir().parents[2])  # package://example-robot-data/... resolves under share/
    visual = pin.buildGeomFromUrdf(model, urdf, pin.VISUAL, package_dirs=[share])
    collision = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=[share])
    # rotor_params: armature = rotor inertia x gear ratio^2, for the joints the SRDF lists
    pin.loadRotorParameters(model, srdf, False)
    return TalosSource(talos.data_dir(), model, visual, collision, talos.half_sitting(), _srdf_sole_size(srdf))


def _srdf_sole_size(srdf: str) -> tuple[float, float]:
    # The SRDF's "specificities" give the foot as width (along x) and height (along y).
    size = ET.parse(srdf).getroot().find("specificities/feet/left/size")
    if size is None:
        raise ValueError(f"{srdf} has no specificities/feet/left/size element to read the sole size from")
    return float(size.get("width")), float(size.get("height"))


@dataclasses.dataclass
class Visual:
    """One visual geometry; pose in the owning body's frame; mesh files are absolute paths."""

    name: str
    pose: pin.SE3
    mesh: pathlib.Path | None  # None for a primitive
    scale: np.ndarray  # (3,) mesh scale, may hold -1 for mirrored meshes
    primitive: tuple[str, tuple[float, ...]] | None  # (MJCF geom type, MJCF size)
    rgba: np.ndarray


@dataclasses.dataclass
class Body:
    """A MuJoCo body: pose in the parent body's frame, inertia in its own frame."""

    name: str
    pose: pin.SE3
    inertia: pin.Inertia
    joint: str | None = None  # pinocchio joint name; None: welded to the parent
    axis: tuple[float, float, float] | None = None  # hinge axis in the body frame
    limits: tuple[float, float] | None = None  # [rad]
    children: list[Body] = dataclasses.field(default_factory=list)
    visuals: list[Visual] = dataclasses.field(default_factory=list)

    def walk(self):
        yield self
        for child in self.children:
            yield from child.walk()


@dataclasses.dataclass(frozen=True)
class Placement:
    """Where a pinocchio frame sits in the MuJoCo tree: its body and its pose in that body."""

    body: str
    pose: pin.SE3


class RobotTree:
    """The body tree and the home (body, pose) of every pinocchio frame."""

    def __init__(self, model: pin.Model, visual: pin.GeometryModel, splits: Mapping[str, str]):
        """splits: fixed-joint frame name -> name of the jointless body split off there."""
        self.model = model
        for frame_name in splits:
            if not model.existFrame(frame_name) or model.frames[model.getFrameId(frame_name)].type != pin.FIXED_JOINT:
                raise ValueError(f"cannot split a body at {frame_name!r}: it is not a fixed joint of the URDF")
        self._splits = {model.getFrameId(name): body for name, body in splits.items()}
        self.joint_bodies = [self._joint_body_name(j) for j in range(model.njoints)]
        self.root = self._build(visual)

    def placement(self, frame_name: str) -> Placement:
        """The MuJoCo body that carries a pinocchio frame, and the frame's pose in it."""
        if not self.model.existFrame(frame_name):
            raise KeyError(f"{frame_name!r} is not a frame of the pinocchio model")
        fid = self.model.getFrameId(frame_name)
        frame = self.model.frames[fid]
        split = self._split_of(fid)
        if split is None:
            return Placement(self.joint_bodies[frame.parentJoint], frame.placement)
        s = self.model.frames[split]
        return Placement(self._splits[split], s.placement.actInv(frame.placement))

    def geometry_placement(self, obj: pin.GeometryObject) -> Placement:
        """The body that carries a pinocchio geometry, and the geometry's pose in it."""
        # a geometry's placement is relative to its parent joint, like a frame's
        home = self.placement(self.model.frames[obj.parentFrame].name)
        frame = self.model.frames[obj.parentFrame]
        return Placement(home.body, home.pose * frame.placement.actInv(obj.placement))

    def bodies(self) -> list[Body]:
        return list(self.root.walk())

    # -- construction

    def _joint_body_name(self, j: int) -> str:
        if j == 0:
            return "world"
        for frame in self.model.frames:
            if frame.type == pin.BODY and frame.parentJoint == j and self.model.frames[frame.parentFrame].type == pin.JOINT:
                return frame.name
        return self.model.names[j]

    def _split_of(self, fid: int) -> int | None:
        """The split frame between frame fid and its parent joint, if any (splits do not nest)."""
        frames = self.model.frames
        if frames[fid].type == pin.JOINT:  # a joint frame hangs from its parent joint's frames
            fid = frames[fid].parentFrame
        while fid > 0 and frames[fid].type != pin.JOINT:
            if fid in self._splits:
                return fid
            fid = frames[fid].parentFrame
        return None

    def _build(self, visual: pin.GeometryModel) -> Body:
        model = self.model
        bodies: dict[str, Body] = {}
        # dynamic parameters (m, m c, I at the origin) add and subtract exactly; in parent joint frame
        split_params = {s: np.zeros(10) for s in self._splits}
        for fid, frame in enumerate(model.frames):
            split = self._split_of(fid)
            if split is not None and frame.type == pin.FIXED_JOINT:
                split_params[split] += frame.inertia.se3Action(frame.placement).toDynamicParameters()

        for j in range(1, model.njoints):
            own = model.inertias[j].toDynamicParameters()
            for s, params in split_params.items():
                if model.frames[s].parentJoint == j:
                    own = own - params
            joint_frame = model.getFrameId(model.names[j], pin.JOINT)
            split = self._split_of(joint_frame)
            pose = model.jointPlacements[j]
            parent = self.joint_bodies[model.parents[j]]
            if split is not None:
                pose = model.frames[split].placement.actInv(pose)
                parent = self._splits[split]
            body = Body(self.joint_bodies[j], pose, pin.Inertia.FromDynamicParameters(own))
            if j > 1:
                body.joint = model.names[j]
                body.axis = _hinge_axis(model, j)
                iq = model.idx_qs[j]
                body.limits = (float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq]))
            bodies[body.name] = body
            if parent != "world":
                bodies[parent].children.append(body)
            # split bodies come right after the joint body they hang from, before its child joints
            for s, name in self._splits.items():
                if model.frames[s].parentJoint == j:
                    split_placement = model.frames[s].placement
                    inertia = pin.Inertia.FromDynamicParameters(split_params[s]).se3ActionInverse(split_placement)
                    sb = Body(name, split_placement, inertia)
                    bodies[name] = sb
                    body.children.append(sb)

        for obj in visual.geometryObjects:
            home = self.geometry_placement(obj)
            bodies[home.body].visuals.append(_visual(obj, home.pose))
        return bodies[self.joint_bodies[1]]


def _hinge_axis(model: pin.Model, j: int) -> tuple[float, float, float]:
    joint = model.joints[j]
    name = joint.shortname()
    if name in _AXES:
        return _AXES[name]
    if name == "JointModelRevoluteUnaligned":
        return tuple(float(a) for a in joint.extract().axis)
    raise NotImplementedError(f"joint {model.names[j]!r} is a {name}; only revolute joints become MuJoCo hinges")


def _visual(obj: pin.GeometryObject, pose: pin.SE3) -> Visual:
    geometry = obj.geometry
    kind = type(geometry).__name__
    rgba = np.array(obj.meshColor, dtype=float)
    scale = np.array(obj.meshScale, dtype=float)
    if kind.startswith("BVHModel") or kind == "Convex":
        return Visual(obj.name, pose, pathlib.Path(obj.meshPath).resolve(), scale, None, rgba)
    if kind == "Box":
        return Visual(obj.name, pose, None, scale, ("box", tuple(float(h) for h in geometry.halfSide)), rgba)
    if kind == "Cylinder":
        return Visual(obj.name, pose, None, scale, ("cylinder", (float(geometry.radius), float(geometry.halfLength))), rgba)
    if kind == "Sphere":
        return Visual(obj.name, pose, None, scale, ("sphere", (float(geometry.radius),)), rgba)
    raise NotImplementedError(f"visual geometry {obj.name!r} is a {kind}, which the MJCF writer does not convert")
