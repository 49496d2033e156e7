"""The robot plant's FMI side: plant.c (the C kernel of models/robot/plant.py), libmujoco and the MJCF.

The MJCF and meshes are generated from the pinocchio model (models/robot/mjcf.py)
into the build folder and shipped under the FMU's ``resources/talos/``; libmujoco
from the ``mujoco`` wheel is shipped next to the FMU's binary and found through
an rpath of ``$ORIGIN``, so the FMU needs neither Python nor MuJoCo installed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import shutil
from pathlib import Path

from ...models.entity import Entity

HERE = Path(__file__).resolve().parent


def mujoco_paths() -> tuple[Path, Path]:
    """(include folder, libmujoco) of the installed mujoco wheel."""
    import mujoco

    root = Path(mujoco.__file__).resolve().parent
    libs = sorted(root.glob("libmujoco.so.*"))
    if not libs:
        raise RuntimeError(f"the mujoco wheel at {root} ships no libmujoco.so.*")
    return root / "include", libs[-1]


def _model_sources_digest() -> str:
    from ...models import robot

    h = hashlib.sha256()
    for path in sorted(Path(robot.__file__).resolve().parent.glob("*.py")):
        h.update(path.name.encode() + path.read_bytes())
    return h.hexdigest()


def robot_model(folder: Path) -> Path:
    """The MJCF folder (talos.xml + meshes/), regenerated only when models/robot changed."""
    from ...models.robot import mjcf

    stamp = folder / "source-digest"
    digest = _model_sources_digest()
    if stamp.exists() and stamp.read_text() == digest and (folder / "talos" / mjcf.MODEL_FILE).exists():
        return folder / "talos"
    if folder.exists():
        shutil.rmtree(folder)
    mjcf.build_mjcf(folder / "talos", control="position", gravity=True, ground=True)
    stamp.write_text(digest)
    return folder / "talos"


def robot_spec(name: str = "robot", build_root: Path | None = None) -> Entity:
    """The ``robot`` entity (models/robot/plant.py) with what its FMU needs: plant.c, the MuJoCo headers and
    library, the MJCF generated into ``build_root`` (default: the builder's)."""
    from ...models.robot import plant
    from ..build import build_root as default_root

    model_dir = robot_model((build_root or default_root()) / "robot_model")
    include, libmujoco = mujoco_paths()
    e = plant.entity(model_dir, name)
    kernel = dataclasses.replace(e.kernel, sources=(HERE / "plant.c",), include_dirs=(include,), libraries=(libmujoco,))
    header = (HERE / "plant.c").read_text().split("*/", 1)[0].lstrip("/*").replace("\n *", "\n").strip()
    return dataclasses.replace(e, kernel=kernel, documentation=f"{e.documentation}\n\nThe kernel (plant.c):\n\n{header}")
