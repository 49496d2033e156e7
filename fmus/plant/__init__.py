"""The robot plant entity: Talos in MuJoCo (kernel kind 3, hand-written C in plant.c).

The MJCF and meshes are generated from the pinocchio model (models/robot/mjcf.py)
into the build folder and shipped under the FMU's ``resources/talos/``; libmujoco
from the ``mujoco`` wheel is shipped next to the FMU's binary and found through
an rpath of ``$ORIGIN``, so the FMU needs neither Python nor MuJoCo installed.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np

from ..spec import CKernel, EntitySpec, Parameter, Port

HERE = Path(__file__).resolve().parent
NJ = 32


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


def _standing_hand_poses(model_dir: Path, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hands' poses at the initial posture with the soles on the ground, as plant.c places it."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(model_dir / "talos.xml"))
    d = mujoco.MjData(m)
    d.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    d.qpos[7:] = q0
    mujoco.mj_kinematics(m, d)
    lowest = min(d.site("left_sole").xpos[2], d.site("right_sole").xpos[2])
    d.qpos[2] = -lowest
    mujoco.mj_kinematics(m, d)
    poses = []
    for side in ("left", "right"):
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, d.site(f"{side}_hand").xmat)
        poses.append(np.concatenate([d.site(f"{side}_hand").xpos, quat]))
    return poses[0], poses[1]


def robot_spec(build_root: Path) -> EntitySpec:
    from ...models.robot import mjcf, talos

    model_dir = robot_model(build_root / "robot_model")
    include, libmujoco = mujoco_paths()
    q0 = np.asarray(talos.half_sitting()[7:], dtype=float)
    names = list(talos.ACTUATED_JOINT_NAMES)
    kp = mjcf.per_joint(mjcf.DEFAULT_KP, names, "kp")
    kv = mjcf.per_joint(mjcf.DEFAULT_KV, names, "kv")
    left_hand, right_hand = _standing_hand_poses(model_dir, q0)
    pose = "pose, world frame: position (m) then unit quaternion (w, x, y, z)"
    wrench = "world axes, about the sensor: force (N) then torque (N.m)"
    inputs = (
        Port("q_des", NJ, "rad", "joint targets of the position servos (control_mode 0), pinocchio order", q0),
        Port("tau", NJ, "N.m", "joint torques (control_mode 1), pinocchio order", 0.0),
        Port("hand_target_left", 7, "", f"the human's hand welded to the left hand: {pose}", left_hand),
        Port("hand_target_right", 7, "", f"the human's hand welded to the right hand: {pose}", right_hand),
        Port("push_force", 3, "N", "external force on the base at its centre of mass, world frame", 0.0),
    )
    outputs = (
        Port("base_pose", 7, "", f"base (waist) {pose}"),
        Port("base_twist", 6, "", "base twist, world axes: linear (m/s) then angular (rad/s)"),
        Port("q", NJ, "rad", "joint positions, pinocchio order"),
        Port("v", NJ, "rad/s", "joint velocities, pinocchio order"),
        Port("com", 3, "m", "centre of mass of the robot, world frame"),
        Port("zmp", 2, "m", "ZMP on the ground from the ankle force/torque sensors (CoM projection without contact)"),
        Port("left_foot_wrench", 6, "", f"what the ground applies to the robot through the left sole, {wrench}"),
        Port("right_foot_wrench", 6, "", f"what the ground applies through the right sole, {wrench}"),
        Port("left_wrist_wrench", 6, "", f"left wrist sensor, gravity-compensated for the gripper, {wrench}"),
        Port("right_wrist_wrench", 6, "", f"right wrist sensor, gravity-compensated for the gripper, {wrench}"),
        Port("left_hand_pose", 7, "", f"left hand (gripper base) {pose}"),
        Port("right_hand_pose", 7, "", f"right hand (gripper base) {pose}"),
        Port("left_foot_pose", 7, "", f"left sole {pose}"),
        Port("right_foot_pose", 7, "", f"right sole {pose}"),
        Port("contacts", 2, "1", "1 where the sole carries more than contact_threshold (left, right)"),
        Port("fallen", 1, "1", "1 once the base is lower than fallen_height"),
    )
    parameters = (
        Parameter("control_mode", 1, "1", 0.0, 0.0, 1.0, False, "0: position servos on q_des, 1: torques tau"),
        Parameter("gravity", 1, "1", 1.0, 0.0, 1.0, False, "1: gravity 9.81 m/s2 along -z, 0: none (free floating)"),
        Parameter("ground", 1, "1", 1.0, 0.0, 1.0, False, "1: the floor collides, 0: no ground"),
        Parameter("timestep", 1, "s", 1e-3, 1e-5, 0.01, False, "physics time step; doStep runs h / timestep steps"),
        Parameter("integrator", 1, "1", 0.0, 0.0, 1.0, False,
                  "0: implicitfast (stiff servos, contacts), 1: RK4 (accurate free-floating motion)"),
        Parameter("kp", NJ, "N.m/rad", kp, 0.0, 1e6, True, "position servo stiffness per joint"),
        Parameter("kv", NJ, "N.m.s/rad", kv, 0.0, 1e5, True, "position servo damping per joint"),
        Parameter("q0", NJ, "rad", q0, -np.pi, np.pi, False, "initial joint positions (default: half-sitting)"),
        Parameter("base_xy", 2, "m", 0.0, -1e3, 1e3, False, "initial base position on the ground"),
        Parameter("settle_time", 1, "s", 2.0, 0.0, 60.0, False,
                  "physics time the robot settles in its initial posture before the run starts (0: none)"),
        Parameter("hand_coupling", 2, "1", 0.0, 0.0, 1.0, True, "1: the human's hand is welded (left, right)"),
        Parameter("contact_threshold", 1, "N", 20.0, 0.0, 1e4, True, "vertical force above which a sole is in contact"),
        Parameter("fallen_height", 1, "m", 0.5, 0.0, 2.0, True, "base height below which the robot has fallen"),
    )
    return EntitySpec(
        name="robot",
        description="Talos (example-robot-data talos_reduced, 32 joints + free flyer) simulated by MuJoCo",
        inputs=inputs, outputs=outputs, parameters=parameters,
        kernel=CKernel(sources=(HERE / "plant.c",), symbol="cs_mujoco_plant", include_dirs=(include,),
                       libraries=(libmujoco,)),
        default_step=0.005, default_stop=2.0,
        resources=((model_dir, "talos"),),
    )
