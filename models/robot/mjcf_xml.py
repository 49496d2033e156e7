"""Small MJCF-writing helpers: exact number formatting, poses, meshes copied into the model folder.

Numbers are written with Python's shortest round-trip repr, so a double read back by MuJoCo is the
double pinocchio holds: the model agrees with pinocchio to rounding, not to six printed digits.
"""

from __future__ import annotations

import pathlib
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin


def num(x: float) -> str:
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"cannot write {x} into an MJCF file")
    return "0" if x == 0.0 else repr(x)


def nums(values) -> str:
    return " ".join(num(v) for v in np.ravel(values))


def quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = pin.Quaternion(np.asarray(rotation)).coeffs()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0.0 else -q


def pose_attrs(pose: pin.SE3) -> dict[str, str]:
    """pos/quat attributes of a pose, left out where they are the identity (MJCF defaults)."""
    attrs = {}
    if np.any(pose.translation != 0.0):
        attrs["pos"] = nums(pose.translation)
    q = quat_wxyz(pose.rotation)
    if np.any(q != np.array([1.0, 0.0, 0.0, 0.0])):
        attrs["quat"] = nums(q)
    return attrs


def inertial(parent: ET.Element, inertia: pin.Inertia) -> ET.Element:
    """<inertial> with the full rotational inertia about the CoM, in the body frame."""
    i = np.asarray(inertia.inertia)
    return ET.SubElement(
        parent,
        "inertial",
        pos=nums(inertia.lever),
        mass=num(inertia.mass),
        fullinertia=nums([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]),
    )


class MeshLibrary:
    """Mesh assets of the model folder: each source file copied once under out_dir/meshes/.

    Source files are named by their path relative to the robot's mesh folder; a file used with two
    scales (the right limbs mirror the left ones with a scale of -1 in y) gives two assets.
    """

    def __init__(self, source_root: pathlib.Path, out_dir: pathlib.Path):
        self._root = source_root.resolve()
        self._mesh_dir = out_dir / "meshes"
        self._assets: dict[tuple[str, tuple[float, ...]], str] = {}
        self._names: set[str] = set()

    @property
    def mesh_dir(self) -> pathlib.Path:
        return self._mesh_dir

    def asset(self, mesh: pathlib.Path, scale) -> str:
        """The asset name for a mesh file at a scale, copying the file into the folder if new."""
        rel = self._relative(mesh)
        scale_key = tuple(float(s) for s in scale)
        key = (rel.as_posix(), scale_key)
        if key not in self._assets:
            target = self._mesh_dir / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(mesh, target)
            base = rel.with_suffix("").as_posix().replace("/", "_")
            name = base if scale_key == (1.0, 1.0, 1.0) else f"{base}_mirrored"
            while name in self._names:
                name += "_"
            self._names.add(name)
            self._assets[key] = name
        return self._assets[key]

    def generated(self, rel: str, name: str) -> str:
        """Register a mesh file written into the folder by the caller (at out_dir/meshes/rel)."""
        if name in self._names:
            raise ValueError(f"mesh asset name {name!r} is already used")
        self._names.add(name)
        self._assets[(rel, (1.0, 1.0, 1.0))] = name
        return name

    def write_assets(self, asset: ET.Element) -> None:
        for (rel, scale), name in sorted(self._assets.items(), key=lambda item: item[1]):
            attrs = {"name": name, "file": rel}
            if scale != (1.0, 1.0, 1.0):
                attrs["scale"] = nums(scale)
            ET.SubElement(asset, "mesh", attrs)

    def _relative(self, mesh: pathlib.Path) -> pathlib.Path:
        mesh = mesh.resolve()
        try:
            return mesh.relative_to(self._root)
        except ValueError:
            raise ValueError(f"mesh {mesh} is outside the robot's mesh folder {self._root}") from None
