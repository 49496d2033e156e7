"""The 3D scene of a run: the robot's meshes moving, its CoM, the ZMP and the footprints, for rerun.

It reads a run folder's traces (``traces.parquet``) and writes ``scene.rrd``
with the same recording id as the run's ``recording.rrd``, so rerun shows both
as one recording: ``rerun recording.rrd scene.rrd``. A robot is found by its
columns: ``<comp>.base_pose[1..7]`` and ``<comp>.q[1..32]`` (the cosot robot
FMU's ports, pinocchio joint order); the pattern generator by
``<comp>.left_foot_ref[1..7]`` and ``<comp>.zmp_ref[1..2]``.

The robot is a kinematic tree of transforms: one entity per joint of pinocchio's model, nested as the
joints are (``scene/<comp>/root_joint/leg_left_1_joint/...``), each carrying its placement in its
parent joint's frame over time (the free flyer's from ``base_pose``), and each visual mesh a static
child of its joint at its fixed placement. (rerun's own URDF loader, ``rerun.urdf.UrdfTree``, would
give the same tree from the URDF by named frames; the pinocchio tree is the model the plant and the
SoT use, so the meshes sit exactly where cosot computes the links.) The file carries the same
blueprint as ``recording.rrd`` (reports/recording.py).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..models.robot import talos


def _components_with(columns: list[str], port: str, size: int) -> list[str]:
    found = []
    for c in columns:
        m = re.match(rf"^([A-Za-z_][A-Za-z0-9_]*)\.{port}\[1\]$", c)
        if m and all(f"{m.group(1)}.{port}[{i}]" in columns for i in range(1, size + 1)):
            found.append(m.group(1))
    return found


def scene_components(columns: list[str]) -> tuple[list[str], list[str]]:
    """(robots, pattern generators) a scene is drawn for, found by the traces' column names."""
    robots = [c for c in _components_with(columns, "base_pose", 7) if f"{c}.q[{talos.NJ}]" in columns]
    walkers = [c for c in _components_with(columns, "left_foot_ref", 7) if f"{c}.zmp_ref[2]" in columns]
    return robots, walkers


def _block(table, comp: str, port: str, size: int) -> np.ndarray:
    return np.column_stack([table.column(f"{comp}.{port}[{i}]").to_numpy() for i in range(1, size + 1)])


def write_scene(folder: str | Path, every: float = 0.02, recording_id: str | None = None,
                table=None) -> Path | None:
    """Write ``scene.rrd`` into a run folder; None when the traces hold no robot and no walking pattern.

    every [s]: the time between two 3D frames (the traces may be denser). table: the traces as a
    pyarrow table, when already read (else the folder's traces are: :func:`.traces.read_table`).
    """
    folder = Path(folder)
    if table is None:
        from .traces import read_table

        table = read_table(folder)
        if table is None:
            return None
    columns = table.column_names
    time = table.column("time").to_numpy()
    if len(time) < 2:
        return None
    stride = max(1, int(round(every / max(time[1] - time[0], 1e-12))))
    rows = np.arange(0, len(time), stride)
    robots, walkers = scene_components(columns)
    if not robots and not walkers:
        return None
    import rerun as rr

    if recording_id is None:
        import json

        summary = folder / "summary.json"
        recording_id = json.loads(summary.read_text()).get("system", "cosot") if summary.exists() else "cosot"
    from .recording import blueprint, entities

    rec = rr.RecordingStream("cosot", recording_id=recording_id)
    out = folder / "scene.rrd"
    rec.save(str(out), default_blueprint=blueprint([p for p, _, _ in entities(columns[1:])], scene=True))
    rr.log("scene", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, recording=rec)
    times = rr.TimeColumn("time", duration=time[rows])
    for comp in robots:
        _robot(rec, table, comp, rows, times)
    for comp in walkers:
        _walker(rec, table, comp, rows, times)
    rec.flush()
    rec.disconnect()
    return out


def _robot(rec, table, comp: str, rows: np.ndarray, times) -> None:
    """Each visual mesh of Talos at its place: pinocchio's geometry placements from base pose and q."""
    import pinocchio as pin
    import rerun as rr

    from ..models.robot.mjcf_tree import load_talos_source

    source = load_talos_source()
    model, visual = source.model, source.visual
    data = model.createData()
    pose = _block(table, comp, "base_pose", 7)[rows]
    joints = _block(table, comp, "q", talos.NJ)[rows]
    n = len(rows)
    paths = [f"scene/{comp}"]                     # joint 0, the universe: the scene's own frame
    for j in range(1, model.njoints):
        paths.append(f"{paths[model.parents[j]]}/{model.names[j]}")
    local = [(np.empty((n, 3)), np.empty((n, 3, 3))) for _ in range(model.njoints)]
    for k in range(n):
        q = np.concatenate([pose[k, :3], talos.wxyz_to_xyzw(pose[k, 3:]), joints[k]])
        pin.forwardKinematics(model, data, q)
        for j in range(1, model.njoints):
            local[j][0][k] = data.liMi[j].translation
            local[j][1][k] = data.liMi[j].rotation
    for j in range(1, model.njoints):
        translation, rotation = local[j]
        rr.send_columns(paths[j], indexes=[times],
                        columns=rr.Transform3D.columns(translation=translation, mat3x3=rotation), recording=rec)
    for g in visual.geometryObjects:
        if not (g.meshPath and Path(g.meshPath).exists()):
            continue
        path = f"{paths[g.parentJoint]}/{g.name}"
        rr.log(path, rr.Transform3D(translation=g.placement.translation, mat3x3=g.placement.rotation),
               static=True, recording=rec)
        rr.log(f"{path}/mesh", rr.Transform3D(scale=np.asarray(g.meshScale, float)), static=True, recording=rec)
        rr.log(f"{path}/mesh", rr.Asset3D(path=g.meshPath), static=True, recording=rec)
    com = _block(table, comp, "com", 3)[rows] if f"{comp}.com[3]" in table.column_names else None
    if com is not None:
        rr.send_columns(f"scene/{comp}_com", indexes=[times],
                        columns=rr.Points3D.columns(positions=com, radii=np.full(n, 0.02)).partition(np.ones(n, int)),
                        recording=rec)
    if f"{comp}.zmp[2]" in table.column_names:
        zmp = np.column_stack([_block(table, comp, "zmp", 2)[rows], np.zeros(n)])
        rr.send_columns(f"scene/{comp}_zmp", indexes=[times],
                        columns=rr.Points3D.columns(positions=zmp, radii=np.full(n, 0.015)).partition(np.ones(n, int)),
                        recording=rec)


def _walker(rec, table, comp: str, rows: np.ndarray, times) -> None:
    """The planned feet (soles as rectangles on their poses), the reference ZMP and the CoM reference."""
    import rerun as rr

    n = len(rows)
    zmp = np.column_stack([_block(table, comp, "zmp_ref", 2)[rows], np.zeros(n)])
    rr.send_columns(f"scene/{comp}_zmp_ref", indexes=[times],
                    columns=rr.Points3D.columns(positions=zmp, radii=np.full(n, 0.012)).partition(np.ones(n, int)),
                    recording=rec)
    half = np.array([[0.1, 0.055], [0.1, -0.055], [-0.1, -0.055], [-0.1, 0.055], [0.1, 0.055]])
    for side in ("left", "right"):
        feet = _block(table, comp, f"{side}_foot_ref", 7)
        # a footprint wherever the planned foot is on the ground (the swing foot is above it)
        prints = np.unique(np.round(feet[feet[:, 2] < 1e-6][:, [0, 1, 3, 6]], 6), axis=0)
        strips = []
        for x, y, w, z in prints:
            yaw = 2 * np.arctan2(z, w)
            c, s = np.cos(yaw), np.sin(yaw)
            corners = half @ np.array([[c, s], [-s, c]]) + [x, y]
            strips.append(np.column_stack([corners, np.full(5, 0.001)]))
        rr.log(f"scene/{comp}_footprints/{side}", rr.LineStrips3D(strips, radii=0.004), static=True, recording=rec)
        positions = feet[rows, :3]
        rr.send_columns(f"scene/{comp}_{side}_foot", indexes=[times],
                        columns=rr.Points3D.columns(positions=positions, radii=np.full(n, 0.01)).partition(
                            np.ones(n, int)), recording=rec)
