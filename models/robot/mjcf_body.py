"""The <body> tree of the Talos MJCF: joints, inertias, visual and collision geoms, sites."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from . import mjcf_collision, talos
from .mjcf_tree import Body, RobotTree, TalosSource
from .mjcf_xml import MeshLibrary, inertial, num, nums, pose_attrs

SOLE_THICKNESS = 0.02  # [m], the box sole's height above the sole plane


class BodyWriter:
    """Writes the robot's body tree.

    joint_dynamics: {"armature", "damping", "frictionloss"} -> one value per actuated joint.
    sites: {site name: (pinocchio frame, MuJoCo body or None for the frame's own body)}.
    """

    def __init__(self, source: TalosSource, tree: RobotTree, meshes: MeshLibrary,
                 joint_dynamics: Mapping[str, np.ndarray], sites: Mapping[str, tuple[str, str | None]]):
        self._source, self._tree, self._meshes = source, tree, meshes
        self._dynamics = joint_dynamics
        self._index = {name: k for k, name in enumerate(source.model.names[2:])}
        self._parents = {child.name: body for body in tree.bodies() for child in body.children}
        self._geoms = self._collision_geoms()
        self._sites: dict[str, list[tuple[str, str]]] = {}
        for site, (frame, body) in sites.items():
            self._sites.setdefault(body or tree.placement(frame).body, []).append((site, frame))

    def root_element(self, height: float) -> ET.Element:
        """The free-floating root body, placed at height [m] on the world z axis at qpos0."""
        return self._element(self._tree.root, {"pos": nums([0.0, 0.0, height])})

    def _element(self, body: Body, override: Mapping[str, str] | None = None) -> ET.Element:
        element = ET.Element("body", {"name": body.name, **pose_attrs(body.pose), **(override or {})})
        if body is self._tree.root:
            ET.SubElement(element, "freejoint", name=talos.ROOT_JOINT_NAME)
        elif body.joint is not None:
            k = self._index[body.joint]
            ET.SubElement(element, "joint", name=body.joint, type="hinge", axis=nums(body.axis),
                          range=nums(body.limits), limited="true",
                          armature=num(self._dynamics["armature"][k]), damping=num(self._dynamics["damping"][k]),
                          frictionloss=num(self._dynamics["frictionloss"][k]))
        inertial(element, body.inertia)
        for visual in body.visuals:
            attrs = {"name": visual.name, "class": "visual", "rgba": nums(visual.rgba), **pose_attrs(visual.pose)}
            if visual.mesh is not None:
                attrs.update(type="mesh", mesh=self._meshes.asset(visual.mesh, visual.scale))
            else:
                attrs.update(type=visual.primitive[0], size=nums(visual.primitive[1]))
            ET.SubElement(element, "geom", attrs)
        element.extend(self._geoms.get(body.name, []))
        for site, frame in self._sites.get(body.name, []):
            ET.SubElement(element, "site", name=site, size="0.01", group="4", **pose_attrs(self._site_pose(body, frame)))
        for child in body.children:
            element.append(self._element(child))
        return element

    def _site_pose(self, body: Body, frame: str) -> pin.SE3:
        home = self._tree.placement(frame)
        if home.body == body.name:
            return home.pose
        parent = self._parents.get(body.name)
        if parent is None or parent.name != home.body or body.joint is not None:
            raise ValueError(f"frame {frame!r} is on body {home.body!r}, not rigidly attached to {body.name!r}")
        return body.pose.actInv(home.pose)

    def _collision_geoms(self) -> dict[str, list[ET.Element]]:
        geoms: dict[str, list[ET.Element]] = {}
        sides = mjcf_collision.SIDES
        soles = mjcf_collision.sole_boxes([f"{s}_sole_link" for s in sides], self._source.sole_size, SOLE_THICKNESS)
        for side, box in zip(sides, soles):
            geoms.setdefault(box.body, []).append(_collision_geom(
                f"{side}_sole", mjcf_collision.SOLE_BITS, type="box", pos=nums(box.center), size=nums(box.half_size)))
        for hull in mjcf_collision.limb_hulls(self._tree, self._source.collision):
            rel = f"hulls/{hull.body}.stl"
            mjcf_collision.write_stl(self._meshes.mesh_dir / rel, hull.triangles)
            geoms.setdefault(hull.body, []).append(_collision_geom(
                f"{hull.body}_hull", mjcf_collision.HULL_BITS, type="mesh",
                mesh=self._meshes.generated(rel, f"{hull.body}_hull")))
        return geoms


def _collision_geom(name: str, bits: tuple[int, int], **attrs: str) -> ET.Element:
    return ET.Element("geom", {"name": name, "class": "collision", "contype": str(bits[0]),
                               "conaffinity": str(bits[1]), **attrs})
