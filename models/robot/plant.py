"""The robot plant entity: Talos in MuJoCo, its ports and parameters (kernel kind 3).

The kernel is hand-written C (``fmus/plant/plant.c``, symbol ``cs_mujoco_plant``);
``fmus/plant`` adds the C sources, libmujoco and the MJCF as resources. Every
number comes from the robot model: the joints and their order from
:mod:`.talos`, the servo gains from :mod:`.mjcf_options`, the hands' rest poses
from the MJCF made from it (:mod:`.mjcf`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..entity import POSE, TWIST, WRENCH, CKernel, Elements, Entity, Port, parameter
from . import mjcf, talos

SYMBOL = "cs_mujoco_plant"
"""The ``cs_kernel`` that plant.c defines."""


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


def entity(model_dir: Path, name: str = "robot") -> Entity:
    """The robot entity for the MJCF folder ``model_dir`` (talos.xml); its kernel lists no C sources (fmus/plant adds
    them)."""
    nj, names = talos.NJ, list(talos.ACTUATED_JOINT_NAMES)
    q0 = np.asarray(talos.half_sitting()[7:], dtype=float)
    kp = mjcf.per_joint(mjcf.DEFAULT_KP, names, "kp")
    kv = mjcf.per_joint(mjcf.DEFAULT_KV, names, "kv")
    left_hand, right_hand = _standing_hand_poses(model_dir, q0)

    def joints(unit: str) -> Elements:  # a joint vector names each joint
        return Elements.uniform(names, unit)

    pose = "pose, world frame: position (m) then unit quaternion (w, x, y, z)"
    wrench = "world axes, about the sensor: force (N) then torque (N.m)"
    servo = "position servos (control_mode 0), pinocchio order"
    inputs = (
        Port("q_des", nj, "rad", f"joint targets of the {servo}", q0, elements=joints("rad")),
        Port("tau", nj, "N.m", "joint torques (control_mode 1), pinocchio order", 0.0, elements=joints("N.m")),
        Port("hand_target_left", 7, "", f"the human's hand welded to the left hand: {pose}", left_hand,
             elements=POSE),
        Port("hand_target_right", 7, "", f"the human's hand welded to the right hand: {pose}", right_hand,
             elements=POSE),
        Port("push_force", 3, "N", "external force on the base at its centre of mass, world frame", 0.0),
    )
    outputs = (
        Port("base_pose", 7, "", f"base (waist) {pose}", elements=POSE),
        Port("base_twist", 6, "", "base twist, world axes: linear (m/s) then angular (rad/s)", elements=TWIST),
        Port("q", nj, "rad", "joint positions, pinocchio order", elements=joints("rad")),
        Port("v", nj, "rad/s", "joint velocities, pinocchio order", elements=joints("rad/s")),
        Port("com", 3, "m", "centre of mass of the robot, world frame"),
        Port("zmp", 2, "m", "ZMP on the ground from the ankle force/torque sensors (CoM projection without contact)"),
        Port("left_foot_wrench", 6, "", f"what the ground applies to the robot through the left sole, {wrench}",
             elements=WRENCH),
        Port("right_foot_wrench", 6, "", f"what the ground applies through the right sole, {wrench}",
             elements=WRENCH),
        Port("left_wrist_wrench", 6, "", f"left wrist sensor, gravity-compensated for the gripper, {wrench}",
             elements=WRENCH),
        Port("right_wrist_wrench", 6, "", f"right wrist sensor, gravity-compensated for the gripper, {wrench}",
             elements=WRENCH),
        Port("left_hand_pose", 7, "", f"left hand (gripper base) {pose}", elements=POSE),
        Port("right_hand_pose", 7, "", f"right hand (gripper base) {pose}", elements=POSE),
        Port("left_foot_pose", 7, "", f"left sole {pose}", elements=POSE),
        Port("right_foot_pose", 7, "", f"right sole {pose}", elements=POSE),
        Port("contacts", 2, "1", "1 where the sole carries more than contact_threshold (left, right)"),
        Port("fallen", 1, "1", "1 once the base is lower than fallen_height"),
    )
    parameters = (
        parameter("control_mode", 1, "1", "0: position servos on q_des, 1: torques tau", 0.0, 0.0, 1.0,
                  tunable=False),
        parameter("gravity", 1, "1", f"1: gravity {talos.GRAVITY} m/s2 along -z, 0: none (free floating)", 1.0,
                  0.0, 1.0, tunable=False),
        parameter("ground", 1, "1", "1: the floor collides, 0: no ground", 1.0, 0.0, 1.0, tunable=False),
        parameter("timestep", 1, "s", "physics time step; doStep runs h / timestep steps", 1e-3, 1e-5, 0.01,
                  tunable=False),
        parameter("integrator", 1, "1", "0: implicitfast (stiff servos, contacts), 1: RK4 (accurate free-floating "
                  "motion)", 0.0, 0.0, 1.0, tunable=False),
        parameter("kp", nj, "N.m/rad", "position servo stiffness per joint", kp, 0.0, 1e6,
                  elements=joints("N.m/rad")),
        parameter("kv", nj, "N.m.s/rad", "position servo damping per joint", kv, 0.0, 1e5,
                  elements=joints("N.m.s/rad")),
        parameter("q0", nj, "rad", "initial joint positions (default: half-sitting)", q0, -np.pi, np.pi,
                  tunable=False, elements=joints("rad")),
        parameter("base_xy", 2, "m", "initial base position on the ground", 0.0, -1e3, 1e3, tunable=False),
        parameter("contact_timeconst", 1, "s", "time constant of the contacts' soft constraint (MuJoCo's solref[0], "
                  "every geom): 0.02 is MuJoCo's default; a stiffer contact sinks and rocks less under a load and a "
                  "moment (>= 2 timesteps)", 0.02, 0.002, 1.0, tunable=False),
        parameter("settle_time", 1, "s", "physics time the robot settles in its initial posture before the run "
                  "starts (0: none)", 2.0, 0.0, 60.0, tunable=False),
        parameter("hand_coupling", 2, "1", "1: the human's hand is welded (left, right)", 0.0, 0.0, 1.0),
        parameter("contact_threshold", 1, "N", "vertical force above which a sole is in contact", 20.0, 0.0, 1e4),
        parameter("fallen_height", 1, "m", "base height below which the robot has fallen", 0.5, 0.0, 2.0),
    )
    return Entity(
        name=name,
        description=f"Talos (example-robot-data talos_reduced, {nj} joints + free flyer) simulated by MuJoCo",
        inputs=inputs, outputs=outputs, parameters=parameters,
        kernel=CKernel(SYMBOL),
        step_multiple_of="timestep",  # doStep runs h / timestep whole physics steps
        fall_indicator="fallen",  # a run in which it falls ends with the status "fell"
        default_step=0.005, default_stop=2.0,
        resources=((model_dir, "talos"),),
        documentation=__doc__,
    )
