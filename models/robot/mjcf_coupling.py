"""The soft coupling between a human hand (a mocap body) and a robot hand: a weld made a spring.

The leader's hand pose drives the mocap body ``human_hand_<side>``; a weld equality between its site
and the robot's ``<side>_hand`` site pulls the robot hand along, and the wrist force/torque sensor
measures the pull.

Why the numbers work. For a soft constraint row of impedance d, MuJoCo's force is
f = -(A + R)^-1 (J a0 - a_ref), with R = (1 - d)/d * w, a_ref = -b v - k d r, where w is the row's
approximate inverse inertia (the hand body's invweight0: translational w_t, rotational w_r) and,
for solref = (-k_s, -b_s) and solimp d_min = d_max = d, k = k_s / d^2 and b = b_s / d. When d -> 0,
R dwarfs A and f -> -(k_s r + b_s v) / ((1 - d) w): a spring-damper that no longer depends on the
unconstrained acceleration a0 (error ~ d). So solref = -(1 - d) w_t (K, B) gives the translational
stiffness K [N/m] and damping B [N s/m]. The rotational rows carry torquescale s times the quaternion
error (~ s theta / 2) through a Jacobian s/2, so their stiffness is (s^2 / 4) (w_t / w_r) K; s is
chosen to make it K radius^2 [N m/rad] (damping likewise). w_t, w_r come from compiling the model
once without its meshes: invweight0 is computed at qpos0 and is a constant of the model.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco

from .mjcf_xml import num, nums

HUMAN_HANDS = {"left": "human_hand_left", "right": "human_hand_right"}
"""Mocap body (and site) of the human hand that leads each robot hand; its weld is ``<body>_weld``."""
WELD_IMPEDANCE = 1e-4  # MuJoCo's smallest (mjMINIMP): the weld is a spring to 1e-4 relative


def set_weld_springs(root: ET.Element, stiffness: float, damping: float, radius: float) -> None:
    """Set solref, solimp, torquescale and active on every <weld> of the document root (in place).

    stiffness [N/m], damping [N s/m]; rotation: stiffness radius^2 [N m/rad], damping radius^2
    [N m s/rad], radius [m]. A stiffness of 0 leaves the welds inactive (the plant may enable them).
    """
    compiled = _compile_without_meshes(root)
    d = WELD_IMPEDANCE
    for weld in root.iter("weld"):
        site = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_SITE, weld.get("site2"))
        if site < 0:
            raise ValueError(f"weld {weld.get('name')!r} names no robot site {weld.get('site2')!r}")
        w_trans, w_rot = compiled.body_invweight0[compiled.site_bodyid[site]]
        scale = (1.0 - d) * w_trans
        weld.set("solref", nums([-stiffness * scale, -damping * scale]))
        weld.set("solimp", nums([d, d, 0.001, 0.5, 2.0]))
        weld.set("torquescale", num(2.0 * radius * math.sqrt(w_rot / w_trans)))
        weld.set("active", "true" if stiffness > 0.0 else "false")
        weld.append(ET.Comment(
            f" spring: {num(stiffness)} N/m, {num(damping)} N s/m; {num(stiffness * radius**2)} N m/rad, "
            f"{num(damping * radius**2)} N m s/rad (robot hand invweight0 {num(w_trans)}, {num(w_rot)}) "))


def _compile_without_meshes(root: ET.Element) -> mujoco.MjModel:
    probe = ET.fromstring(ET.tostring(root))
    for parent in probe.iter():
        for child in list(parent):
            if child.tag in ("mesh", "contact") or child.tag == "geom" and child.get("type") == "mesh":
                parent.remove(child)
    return mujoco.MjModel.from_xml_string(ET.tostring(probe, encoding="unicode"))
