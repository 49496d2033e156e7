"""The MuJoCo view of Talos: an MJCF generated from the pinocchio model of the same URDF.

:func:`build_mjcf` writes a self-contained model folder (``talos.xml`` plus ``meshes/``, all paths
relative) that can be moved anywhere, e.g. into an FMU's ``resources/``.

How it is made. The XML is written from pinocchio's model and geometry models (talos.py's model,
the URDF's visual and collision geometries, the SRDF's rotor parameters, foot size and
half-sitting posture), not imported with MuJoCo's URDF parser, because
- bodies come out in pinocchio's joint order, so MuJoCo's joints, dofs and actuators follow
  pinocchio's q/v order by construction (:mod:`.mjcf_map`);
- inertias are pinocchio's (fixed links already merged into their joint's body) written to the last
  bit, and the compiler is told to leave them alone (no inertia from geoms, no balancing, no
  mass/inertia bounds, no free-joint alignment): no body's inertia is repaired;
- MuJoCo's URDF import fuses every fixed link, including the ones the force/torque sensors need
  apart, discards the visuals, and would leave sites, sensors, actuators and the coupling to add.

The model (names are the URDF's: bodies = links, joints = pinocchio joints):
- a free joint ``root_joint`` on ``base_link``; 32 hinges with the URDF limits, armature, damping
  and dry friction from :class:`JointDynamics`;
- jointless bodies ``left_sole_link``/``right_sole_link`` (sole plate, under the ankle sensors) and
  ``wrist_left_ft_tool_link``/``wrist_right_ft_tool_link`` (tool flange and gripper, beyond the wrist
  sensors), so the sensors read the wrench of what is beyond them (:data:`SPLITS`);
- collision: box soles and convex hulls of a few limbs (:mod:`.mjcf_collision`); visual meshes in
  geom group 2, collision geoms in group 3;
- actuators named like their joints, in pinocchio order: position servos or torque motors;
- sites (:data:`SITE_FRAMES`) and force/torque sensors (:data:`FT_SENSORS`);
- mocap bodies ``human_hand_left``/``human_hand_right`` softly welded to the robot hand sites
  (:mod:`.mjcf_coupling`);
- a keyframe ``half_sitting``: the SRDF posture, servo targets on it, human hands on the robot hands.
  MuJoCo's qpos0 (every joint at 0) stands the robot straight-legged with its soles on the ground.
"""

from __future__ import annotations

import pathlib
import xml.etree.ElementTree as ET
from typing import Literal

import numpy as np
import pinocchio as pin

from . import mjcf_collision, talos
from .mjcf_body import BodyWriter
from .mjcf_coupling import HUMAN_HANDS, set_weld_springs
from .mjcf_map import (  # noqa: F401  (re-exported: the mapping is part of this module's API)
    JointMap,
    mujoco_from_pinocchio_q,
    mujoco_from_pinocchio_v,
    pinocchio_from_mujoco_a,
    pinocchio_from_mujoco_q,
    pinocchio_from_mujoco_v,
    talos_joint_map,
    velocity_map,
)
from .mjcf_options import (  # noqa: F401  (re-exported)
    DEFAULT_KP,
    DEFAULT_KV,
    JointDynamics,
    PerJoint,
    ServoGains,
    SolverOptions,
    per_joint,
)
from .mjcf_tree import RobotTree, TalosSource, load_talos_source
from .mjcf_xml import MeshLibrary, num, nums, pose_attrs, quat_wxyz

MODEL_FILE = "talos.xml"
SIDES = ("left", "right")

SPLITS = {
    "leg_left_sole_fix_joint": "left_sole_link",
    "leg_right_sole_fix_joint": "right_sole_link",
    "wrist_left_tool_joint": "wrist_left_ft_tool_link",
    "wrist_right_tool_joint": "wrist_right_ft_tool_link",
}
"""Jointless bodies split off at fixed URDF joints, {fixed joint: body}: the sole plate under each
ankle sensor, the tool flange and gripper beyond each wrist sensor."""

SITE_FRAMES = {
    "left_sole": talos.LEFT_SOLE,
    "right_sole": talos.RIGHT_SOLE,
    "left_hand": talos.LEFT_HAND,
    "right_hand": talos.RIGHT_HAND,
    "left_ankle_ft": "leg_left_6_joint",
    "right_ankle_ft": "leg_right_6_joint",
    "left_wrist_ft": talos.LEFT_WRIST,
    "right_wrist_ft": talos.RIGHT_WRIST,
    "torso": talos.TORSO,
}
"""MuJoCo site -> the pinocchio frame it coincides with (same pose at every configuration)."""

_SENSOR_SITE_BODIES = {  # a sensor site must sit on the body beyond the sensor
    "left_ankle_ft": "left_sole_link",
    "right_ankle_ft": "right_sole_link",
    "left_wrist_ft": "wrist_left_ft_tool_link",
    "right_wrist_ft": "wrist_right_ft_tool_link",
}

FT_SENSORS = {"left_ankle": "left_ankle_ft", "right_ankle": "right_ankle_ft",
              "left_wrist": "left_wrist_ft", "right_wrist": "right_wrist_ft"}
"""Sensor prefix -> site. ``<prefix>_force`` [N] and ``<prefix>_torque`` [N m, about the site] are in
the site frame and are, as MuJoCo defines them, the wrench the robot side applies to the body beyond
the sensor (sole plate, or tool and gripper). The ground's (or the human's) wrench on the robot is
their negative, less the weight and inertia of that body (0.01 kg under each ankle, 1.28 kg of hand)."""


def build_mjcf(
    out_dir,
    *,
    control: Literal["position", "torque"] = "position",
    gravity: bool = True,
    ground: bool = True,
    hand_coupling: tuple[float, float] = (1000.0, 60.0),
    hand_coupling_radius: float = 0.1,
    servo: ServoGains = ServoGains(),
    joints: JointDynamics = JointDynamics(),
    solver: SolverOptions = SolverOptions(),
) -> pathlib.Path:
    """Write the Talos model folder into out_dir and return the path of its ``talos.xml``.

    control: ``"position"`` (servos, ctrl = joint targets [rad]) or ``"torque"`` (motors, ctrl [N m]),
    both clamped to the URDF limits, in talos.ACTUATED_JOINT_NAMES order.
    gravity, ground: both off for the free-floating case.
    hand_coupling: (stiffness [N/m], damping [N s/m]) of the weld between each human hand and the
    robot hand; a stiffness of 0 leaves the welds inactive.
    hand_coupling_radius [m]: the welds' rotational stiffness and damping are the translational
    ones times radius^2.
    Files are written only under out_dir (created if needed): talos.xml and meshes/.
    """
    if control not in ("position", "torque"):
        raise ValueError(f"control must be 'position' or 'torque', not {control!r}")
    stiffness, damping = (float(x) for x in hand_coupling)
    if not (stiffness >= 0.0 and damping >= 0.0):
        raise ValueError(f"hand_coupling (stiffness [N/m], damping [N s/m]) must be >= 0, got {hand_coupling}")
    if not hand_coupling_radius > 0.0:
        raise ValueError(f"hand_coupling_radius must be > 0 [m], got {hand_coupling_radius}")
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    source = load_talos_source()
    tree = RobotTree(source.model, source.visual, SPLITS)
    meshes = MeshLibrary(source.mesh_root, out_dir)
    names = list(source.model.names[2:])
    root = ET.Element("mujoco", model="talos")
    root.append(ET.Comment(f" generated by cosot.models.robot.mjcf from {talos.URDF_NAME}; do not edit "))
    _header(root, source.model, gravity, solver)
    asset = ET.SubElement(root, "asset")
    _world(root, asset, source, tree, meshes, ground, _joint_dynamics(source.model, names, joints))
    meshes.write_assets(asset)
    _contacts_and_welds(root)
    _actuators(ET.SubElement(root, "actuator"), source.model, names, control, servo)
    sensor = ET.SubElement(root, "sensor")
    for prefix, site in FT_SENSORS.items():
        ET.SubElement(sensor, "force", name=f"{prefix}_force", site=site)
        ET.SubElement(sensor, "torque", name=f"{prefix}_torque", site=site)
    _keyframe(root, source, control)
    set_weld_springs(root, stiffness, damping, hand_coupling_radius)

    path = out_dir / MODEL_FILE
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def neutral_height(model: pin.Model) -> float:
    """Base height [m] that puts the soles on z = 0 with every joint at 0 (MuJoCo's qpos0)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return -min(data.oMf[model.getFrameId(frame)].translation[2] for frame in (talos.LEFT_SOLE, talos.RIGHT_SOLE))


def hand_poses(source: TalosSource) -> dict[str, pin.SE3]:
    """World poses of the robot hand frames at half-sitting, where the human hands start."""
    model = source.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, source.half_sitting)
    return {side: data.oMf[model.getFrameId(SITE_FRAMES[f"{side}_hand"])].copy() for side in SIDES}


def _header(root: ET.Element, model: pin.Model, gravity: bool, solver: SolverOptions) -> None:
    # inertias are pinocchio's: nothing computed from geoms, balanced, bounded or re-aligned
    ET.SubElement(root, "compiler", angle="radian", meshdir="meshes", autolimits="true",
                  inertiafromgeom="false", balanceinertia="false", boundmass="0", boundinertia="0",
                  fusestatic="false", alignfree="false", discardvisual="false")
    option = ET.SubElement(root, "option", timestep=num(solver.timestep), integrator=solver.integrator,
                           solver=solver.solver, iterations=str(solver.iterations),
                           ls_iterations=str(solver.ls_iterations), tolerance=num(solver.tolerance),
                           cone=solver.cone, gravity=nums(model.gravity.linear if gravity else np.zeros(3)))
    ET.SubElement(option, "flag", island="enable" if solver.islands else "disable")
    default = ET.SubElement(root, "default")
    ET.SubElement(ET.SubElement(default, "default", {"class": "visual"}), "geom",
                  contype="0", conaffinity="0", group="2")
    ET.SubElement(ET.SubElement(default, "default", {"class": "collision"}), "geom",
                  group="3", rgba="0.8 0.3 0.3 0.5")


def _joint_dynamics(model: pin.Model, names: list[str], joints: JointDynamics) -> dict[str, np.ndarray]:
    armature = model.armature[6:] if joints.armature is None else per_joint(joints.armature, names, "armature")
    return {
        "armature": np.asarray(armature, dtype=float),
        "damping": per_joint(joints.damping, names, "damping"),
        "frictionloss": per_joint(joints.frictionloss, names, "frictionloss"),
    }


def _world(root: ET.Element, asset: ET.Element, source: TalosSource, tree: RobotTree, meshes: MeshLibrary,
           ground: bool, dynamics: dict[str, np.ndarray]) -> None:
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", name="sun", pos="0 0 4", dir="0 0 -1", directional="true")
    if ground:
        ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", width="512",
                      height="512", rgb1="0.3 0.35 0.4", rgb2="0.4 0.45 0.5")
        ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="8 8")
        contype, conaffinity = mjcf_collision.FLOOR_BITS
        ET.SubElement(world, "geom", name="floor", type="plane", size="0 0 0.05", material="grid",
                      contype=str(contype), conaffinity=str(conaffinity))
    sites = {site: (frame, _SENSOR_SITE_BODIES.get(site)) for site, frame in SITE_FRAMES.items()}
    writer = BodyWriter(source, tree, meshes, dynamics, sites)
    world.append(writer.root_element(neutral_height(source.model)))
    hands = hand_poses(source)
    for side, body in HUMAN_HANDS.items():
        mocap = ET.SubElement(world, "body", name=body, mocap="true", **pose_attrs(hands[side]))
        ET.SubElement(mocap, "site", name=body, size="0.02", rgba="0.9 0.5 0.2 0.5", group="1")


def _contacts_and_welds(root: ET.Element) -> None:
    contact = ET.SubElement(root, "contact")
    for a, b in mjcf_collision.SELF_COLLISION_PAIRS:
        ET.SubElement(contact, "pair", geom1=f"{a}_hull", geom2=f"{b}_hull")
    for a, b in mjcf_collision.excluded_body_pairs():
        ET.SubElement(contact, "exclude", body1=a, body2=b)
    equality = ET.SubElement(root, "equality")
    for side, body in HUMAN_HANDS.items():  # solref, solimp, torquescale: set_weld_springs
        ET.SubElement(equality, "weld", name=f"{body}_weld", site1=body, site2=f"{side}_hand")


def _actuators(actuator: ET.Element, model: pin.Model, names: list[str], control: str, servo: ServoGains) -> None:
    effort = np.asarray(model.effortLimit[6:], dtype=float)
    kp, kv = per_joint(servo.kp, names, "kp"), per_joint(servo.kv, names, "kv")
    for k, name in enumerate(names):
        if control == "position":
            limits = [model.lowerPositionLimit[7 + k], model.upperPositionLimit[7 + k]]
            ET.SubElement(actuator, "position", name=name, joint=name, kp=num(kp[k]), kv=num(kv[k]),
                          ctrlrange=nums(limits), forcerange=nums([-effort[k], effort[k]]))
        else:
            ET.SubElement(actuator, "motor", name=name, joint=name, ctrlrange=nums([-effort[k], effort[k]]))


def _keyframe(root: ET.Element, source: TalosSource, control: str) -> None:
    qpos = mujoco_from_pinocchio_q(source.half_sitting)
    ctrl = qpos[7:] if control == "position" else np.zeros(talos.NJ)
    hands = hand_poses(source)
    ET.SubElement(ET.SubElement(root, "keyframe"), "key", name="half_sitting", qpos=nums(qpos), ctrl=nums(ctrl),
                  mpos=nums([hands[side].translation for side in HUMAN_HANDS]),
                  mquat=nums([quat_wxyz(hands[side].rotation) for side in HUMAN_HANDS]))
