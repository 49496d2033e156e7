"""Simple collision geometry for the MuJoCo view of Talos.

- Each foot gets a box sole, the SRDF's foot size, whose bottom face is the sole frame's z = 0 plane:
  box-plane contacts give the four corners that a ZMP estimate needs, and the boxes meet each other
  when the feet do.
- The links that can meet another limb (thighs, shanks, forearms, hands, pelvis, chest) get one
  convex hull each, MuJoCo's hull of the URDF collision meshes of that body merged into one file.
  Hulls meet the floor and the soles through the contype/conaffinity bits, and each other only in
  the explicit pairs of :data:`SELF_COLLISION_PAIRS` (the legs with each other, the hands and
  forearms with the trunk, the thighs and each other). The remaining URDF collision meshes are not
  used, so no other mesh-mesh test is ever run.

Collision bits (contype, conaffinity): floor and soles (1, 1), hulls (2, 1), visual geoms (0, 0).
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np
import pinocchio as pin

from .mjcf_tree import RobotTree

FLOOR_BITS = (1, 1)
SOLE_BITS = (1, 1)
HULL_BITS = (2, 1)
SIDES = ("left", "right")

HULL_BODIES = (
    "base_link",  # pelvis
    "torso_2_link",  # chest
    "leg_{side}_3_link",  # thigh
    "leg_{side}_4_link",  # shank
    "arm_{side}_5_link",  # forearm
    "wrist_{side}_ft_tool_link",  # hand: F/T tool side, gripper and fingers
)

_TRUNK = ("base_link", "torso_2_link", "leg_left_3_link", "leg_right_3_link")
SELF_COLLISION_PAIRS: tuple[tuple[str, str], ...] = (
    ("leg_left_3_link", "leg_right_3_link"),
    ("leg_left_4_link", "leg_right_4_link"),
    ("leg_left_3_link", "leg_right_4_link"),
    ("leg_left_4_link", "leg_right_3_link"),
    ("wrist_left_ft_tool_link", "wrist_right_ft_tool_link"),
    ("wrist_left_ft_tool_link", "arm_right_5_link"),
    ("wrist_right_ft_tool_link", "arm_left_5_link"),
    *((f"{part}_{side}_{suffix}", trunk) for side in SIDES for part, suffix in
      (("wrist", "ft_tool_link"), ("arm", "5_link")) for trunk in _TRUNK),
)
"""Hull pairs tested for contact (MuJoCo <pair>): the self-collisions walking and reaching can meet."""

EXCLUDED_BODY_PAIRS = (("leg_{side}_4_link", "{side}_sole_link"),)
"""Body pairs whose hull-sole contacts are skipped: a shank and its own sole meet only at the ankle."""


@dataclasses.dataclass(frozen=True)
class Hull:
    body: str
    triangles: np.ndarray  # (n, 3, 3) the URDF collision meshes of the body, in its frame [m]


@dataclasses.dataclass(frozen=True)
class SoleBox:
    body: str  # the jointless sole body whose frame is the URDF sole frame
    center: np.ndarray  # (3,) box centre in the body frame [m]
    half_size: np.ndarray  # (3,) [m]


def read_stl(path: pathlib.Path) -> np.ndarray:
    """Triangles of a binary STL file as an (n, 3, 3) float array."""
    data = path.read_bytes()
    if len(data) < 84:
        raise ValueError(f"{path} is too short to be a binary STL file")
    count = int(np.frombuffer(data, np.uint32, 1, 80)[0])
    facet = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
    if len(data) != 84 + count * facet.itemsize:
        raise ValueError(f"{path} is not a binary STL file (ASCII STL is not read here)")
    return np.frombuffer(data, facet, count, 84)["vertices"].astype(float)


def write_stl(path: pathlib.Path, triangles: np.ndarray) -> None:
    """Write (n, 3, 3) triangles as a binary STL file (normals from the vertex order)."""
    triangles = np.asarray(triangles, dtype=float)
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    facet = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
    records = np.zeros(len(triangles), facet)
    records["normal"], records["vertices"] = normals, triangles
    header = b"cosot collision hull source".ljust(80, b" ")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(header + np.uint32(len(triangles)).tobytes() + records.tobytes())


def body_collision_triangles(tree: RobotTree, collision: pin.GeometryModel) -> dict[str, np.ndarray]:
    """The URDF collision-mesh triangles of each MuJoCo body, in that body's frame."""
    chunks: dict[str, list[np.ndarray]] = {}
    for obj in collision.geometryObjects:
        if not obj.meshPath or not type(obj.geometry).__name__.startswith("BVHModel"):
            continue
        home = tree.geometry_placement(obj)
        scale = np.asarray(obj.meshScale, dtype=float)
        triangles = read_stl(pathlib.Path(obj.meshPath)) * scale
        if np.prod(scale) < 0.0:  # a mirror turns the faces inside out: restore their winding
            triangles = triangles[:, [0, 2, 1]]
        chunks.setdefault(home.body, []).append(triangles @ home.pose.rotation.T + home.pose.translation)
    return {body: np.concatenate(parts) for body, parts in chunks.items()}


def limb_hulls(tree: RobotTree, collision: pin.GeometryModel) -> list[Hull]:
    triangles = body_collision_triangles(tree, collision)
    hulls = []
    for body in expand(HULL_BODIES):
        if body not in triangles:
            raise ValueError(f"body {body!r} has no URDF collision mesh to take a hull of")
        hulls.append(Hull(body, triangles[body]))
    return hulls


def sole_boxes(sole_bodies: list[str], sole_size: tuple[float, float], thickness: float) -> list[SoleBox]:
    """One box per sole body: sole_size (along x, along y) [m]; thickness [m] above the sole plane."""
    half = np.array([0.5 * sole_size[0], 0.5 * sole_size[1], 0.5 * thickness])
    return [SoleBox(body, np.array([0.0, 0.0, half[2]]), half) for body in sole_bodies]


def expand(patterns) -> list[str]:
    """Body names with {side} replaced by left and right, in order, without repeats."""
    names: list[str] = []
    for pattern in patterns:
        for side in SIDES if "{side}" in pattern else (None,):
            name = pattern.format(side=side) if side else pattern
            if name not in names:
                names.append(name)
    return names


def excluded_body_pairs() -> list[tuple[str, str]]:
    return [(a.format(side=side), b.format(side=side)) for a, b in EXCLUDED_BODY_PAIRS for side in SIDES]
