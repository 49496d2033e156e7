"""The ``stabilizer`` entity: what HRP-2's built-in stabilizer did for paper 001 (II-A), for Talos.

It sits between the pattern generator and the stack of tasks: it takes the
generator's references and the robot's measured ZMP and ankle forces, and hands
the SoT corrected references. The robot is position controlled and the SoT runs
a kinematic loop (it integrates its own base), so the stabilizer is the only
place where the measured state enters the walking loop. Two feedback laws, both
from Kajita et al., "Biped walking stabilization based on linear inverted
pendulum tracking" (IROS 2010), written here for a stiff position-controlled
plant, and one feed-forward:

**Foot force difference control** (double support). The pattern generator's ZMP
reference splits the weight between the soles: the left sole's share is
``alpha = clamp(<p_ref - p_R, p_L - p_R> / |p_L - p_R|^2, 0, 1)`` (the reference
soles' positions). The measured normal forces f_L, f_R should differ by
``df_des = (2 alpha - 1)(f_L + f_R)``; the left sole's reference is raised and the
right's lowered by half of ``dz`` (a negative dz presses the left sole harder):

    d(dz)/dt = -K_z w (df_des - (f_L - f_R)) - dz / T_z,     |dz| <= dz_max

with ``w = min(w_L, w_R)``, ``w_i = clamp((f_i - f_min) / f_min, 0, 1)``: active
while both soles are loaded, leaking back to 0 otherwise. On bent knees servoed
at finite stiffness the legs are vertical springs; without this law the weight
transfer of a double support lags the reference, the stance rolls onto the sole
edges and the robot rocks (measured: 24 % of the weight still on the old
support foot when the reference has moved all of it).

**ZMP feedback on the CoM** (x, y, every phase). The CoM reference is shifted
by ``dc``, a first-order lag of the ZMP error less its slow bias ``b``:

    e = p_m - p_ref,   d(b)/dt = (e - b) / T_b  (b starts at the first e),
    d(dc)/dt = A_c (e - b) - dc / T_c,     |dc| <= dc_max

A position-controlled body that leans beyond its command (servo and contact
compliance) pushes the measured ZMP the same way; moving the CoM command with
it takes energy out of that oscillation (the stance's 1-2 Hz pitch and roll
modes). ``A_c T_c`` is the static gain of the shift per metre of ZMP error; it
must stay below 1 (the shift itself moves the measured ZMP). The bias removes
the static part -- a robot standing on sagging servos has its ZMP a few mm from
the reference for good -- which the loop would otherwise amplify into a
standing drift of 1 / (1 - A_c T_c) times that offset.
``com_cmd = com_ref + dc``, ``com_vel_cmd = com_vel_ref + d(dc)/dt``.

**DCM feedback** (``dcm_gain`` k_xi > 0; Englsberger et al., "Three-dimensional bipedal walking
control based on divergent component of motion", IEEE T-RO 2015; Caron et al., "Stair climbing
stabilization of the HRP-4 humanoid robot", ICRA 2019). The ZMP error above is taken against
the ZMP the divergent component of motion asks for, not against the reference itself:

    xi = c + c_dot / omega,   xi_ref = c_ref + c_dot_ref / omega,   omega = sqrt(g / z_c),
    e = p_m - (p_ref + k_xi (xi - xi_ref))

with c the measured CoM (the robot's ``com``) and c_dot its finite difference over h,
low-passed over T_v. Without it the law above only damps: a body that leans (the ankles'
compliance, a push, a footprint that landed short) keeps its ZMP error's sign, the CoM
shift follows the lean, and nothing brings the CoM back -- a robot pushed at 200 N
diagonally or sideways while standing fell, and 0.30 m or backward steps ended 5-7 cm off
their footprints (configs/suite). With k_xi the aimed ZMP moves ahead of a divergent
component that runs ahead, which pulls it back (the LIPM's xi_dot = omega (xi - p)).

**Feet twists** (feed-forward). The SoT's foot tasks are first order
(``de*/dt = -lambda e + feed-forward``); without the references' velocity a
swing foot lags its reference by v / lambda (5 cm at 0.5 m/s and lambda = 10).
The twist of each sole reference over the last step, (R_k = exp([w h]) R_{k-1},
world axes), is output for the tasks' velocity inputs.

Explicit Euler over the macro step h. The outputs depend directly on the
references (the pattern generator's outputs of the same step); the measurements
(the robot's outputs of the previous step) enter through the state only. All
gains at 0 make the entity a pass-through.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca

from .. import entity as el
from ..entity import CasadiKernel, Entity, Layout, parameter, port
from ..robot import so3, talos

IDENTITY = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
POSE = "position [m] then unit quaternion (w, x, y, z), world frame"
WRENCH = "world axes, about the ankle sensor: force [N] then torque [N m]; the normal force f_z is used"

INPUTS = (
    port("com_ref", 3, "m", "CoM reference (the pattern generator's com)"),
    port("com_vel_ref", 3, "m/s", "CoM velocity reference (the pattern generator's com_vel)"),
    port("zmp_ref", 2, "m", "ZMP reference (the pattern generator's zmp_ref)"),
    port("left_foot_ref", 7, "", f"left sole reference, {POSE}", IDENTITY, elements=el.POSE),
    port("right_foot_ref", 7, "", f"right sole reference, {POSE}", IDENTITY, elements=el.POSE),
    port("zmp", 2, "m", "measured ZMP (the robot's zmp)"),
    port("left_foot_wrench", 6, "", f"measured left ankle wrench, {WRENCH}", elements=el.WRENCH),
    port("right_foot_wrench", 6, "", f"measured right ankle wrench, {WRENCH}", elements=el.WRENCH),
    port("com", 3, "m", "measured CoM (the robot's com); unconnected with dcm_gain 0"),
)

OUTPUTS = (
    port("com_cmd", 3, "m", "CoM reference for the SoT: com_ref + dc"),
    port("com_vel_cmd", 3, "m/s", "CoM velocity reference for the SoT: com_vel_ref + d(dc)/dt"),
    port("left_foot_cmd", 7, "", f"left sole reference for the SoT (raised by dz / 2), {POSE}", elements=el.POSE),
    port("right_foot_cmd", 7, "", f"right sole reference for the SoT (lowered by dz / 2), {POSE}", elements=el.POSE),
    port("left_foot_vel_cmd", 6, "", "left sole reference twist, world axes: linear [m/s] then angular "
         "[rad/s] (left_foot_ref's change over the last step)", elements=el.TWIST),
    port("right_foot_vel_cmd", 6, "", "right sole reference twist, world axes (as left_foot_vel_cmd)", elements=el.TWIST),
    port("com_offset", 2, "m", "dc, the CoM shift of the ZMP feedback (x, y)"),
    port("height_difference", 1, "m", "dz, the force difference control's height of the left sole "
         "reference relative to the right one"),
    port("left_share", 1, "1", "alpha, the left sole's share of the weight the ZMP reference asks"),
)

PARAMETERS = (
    parameter("force_difference_gain", 1, "m/N.s", "K_z: rate of dz per N of force-difference error", 2e-3,
              0.0, 1.0),
    parameter("force_difference_time", 1, "s", "T_z: time constant of dz's return to 0", 0.5, 1e-3, 1e3),
    parameter("force_difference_max", 1, "m", "dz_max, the largest |dz|", 0.02, 0.0, 0.5),
    parameter("min_force", 1, "N", "f_min: normal force below which a sole counts as unloaded "
              "(fully loaded from 2 f_min)", 30.0, 1e-3, 1e4),
    parameter("com_admittance", 1, "1/s", "A_c: rate of dc per m of ZMP error", 5.0, 0.0, 1e3),
    parameter("com_offset_time", 1, "s", "T_c: time constant of dc (A_c T_c < 1)", 0.1, 1e-3, 1e3),
    parameter("com_offset_max", 1, "m", "dc_max, the largest |dc| per axis", 0.05, 0.0, 1.0),
    parameter("dcm_gain", 1, "1", "k_xi: the ZMP the CoM shift aims at is p_ref + k_xi (xi - xi_ref), xi the "
              "measured divergent component of motion (0: p_ref, the measured CoM unused)", 0.0, 0.0, 100.0),
    parameter("dcm_share", 1, "1", "s: the force difference control splits the weight at p_ref + s k_xi "
              "(xi - xi_ref) (0: at p_ref, 1: at the aimed ZMP)", 0.0, 0.0, 1.0),
    parameter("com_height", 1, "m", "z_c of the DCM's omega = sqrt(g / z_c)", talos.WALKING_COM_HEIGHT, 0.1, 10.0),
    parameter("com_velocity_time", 1, "s", "T_v: time constant of the low-pass of the measured CoM's velocity",
              0.02, 1e-3, 10.0),
    parameter("zmp_bias_time", 1, "s", "T_b: time constant of the ZMP error's bias estimate (the error "
              "fed back is the error less its low-pass, which starts at the first error)", 5.0, 1e-3, 1e6),
)

U = Layout([(p.name, p.size, p.description) for p in INPUTS])
P = Layout([(p.name, p.size, p.description) for p in PARAMETERS])
X = Layout([
    ("dz", 1, "feet height difference [m]"),
    ("dc", 2, "CoM shift [m]"),
    ("dc_rate", 2, "d(dc)/dt over the last step [m/s]"),
    ("bias", 2, "low-pass of the ZMP error [m]"),
    ("last_left_ref", 7, "left_foot_ref at the last step"),
    ("last_right_ref", 7, "right_foot_ref at the last step"),
    ("left_vel", 6, "left sole reference twist over the last step"),
    ("right_vel", 6, "right sole reference twist over the last step"),
    ("com_last", 2, "measured CoM (x, y) at the last step [m]"),
    ("com_vel", 2, "low-passed measured CoM velocity (x, y) [m/s]"),
    ("aim", 2, "k_xi (xi - xi_ref): the aimed ZMP's offset from the reference at the last step [m]"),
    ("started", 1, "1 after the first step"),
])


def _clamp(v, bound):
    return ca.fmin(ca.fmax(v, -bound), bound)


def _load(fz, fmin):
    return ca.fmin(ca.fmax((fz - fmin) / fmin, 0), 1)


def left_share(zmp_ref, left, right):
    """alpha: where the ZMP reference lies between the soles, 1 on the left one, 0 on the right one."""
    axis = left[0:2] - right[0:2]
    return ca.fmin(ca.fmax(ca.dot(zmp_ref - right[0:2], axis) / ca.fmax(ca.dot(axis, axis), 1e-12), 0), 1)


def _twist(last, now, h, started):
    """World twist (v, w) taking the pose ``last`` to ``now`` over h: R_now = exp([w h]) R_last."""
    R0 = so3.rotation_from_quaternion_wxyz(last[3:7])
    R1 = so3.rotation_from_quaternion_wxyz(now[3:7])
    h = ca.fmax(h, 1e-12)
    twist = ca.vertcat((now[0:3] - last[0:3]) / h, so3.log3(R1 @ R0.T) / h)
    return ca.if_else(started, twist, ca.DM.zeros(6))


def _step(t, h, x, u, p):
    xs, us, ps = X.view(x), U.view(u), P.view(p)
    fmin = ps["min_force"][0]
    fl, fr = us["left_foot_wrench"][2], us["right_foot_wrench"][2]
    both = ca.fmin(_load(fl, fmin), _load(fr, fmin))
    started = xs["started"][0] > 0.5
    com = us["com"][0:2]
    rate = ca.if_else(started, (com - xs["com_last"]) / ca.fmax(h, 1e-12), ca.DM.zeros(2))
    com_vel = xs["com_vel"] + h / (ps["com_velocity_time"][0] + h) * (rate - xs["com_vel"])
    omega = ca.sqrt(talos.GRAVITY / ps["com_height"][0])
    xi_error = (com + com_vel / omega) - (us["com_ref"][0:2] + us["com_vel_ref"][0:2] / omega)
    aim = ps["dcm_gain"][0] * ca.if_else(started, xi_error, ca.DM.zeros(2))     # p_d - p_ref
    alpha = left_share(us["zmp_ref"] + ps["dcm_share"][0] * aim, us["left_foot_ref"], us["right_foot_ref"])
    df_des = (2 * alpha - 1) * (fl + fr)
    dz_rate = -ps["force_difference_gain"][0] * both * (df_des - (fl - fr)) - xs["dz"] / ps["force_difference_time"][0]
    dz = _clamp(xs["dz"] + h * dz_rate, ps["force_difference_max"][0])
    error = us["zmp"] - us["zmp_ref"] - aim
    bias = ca.if_else(started, xs["bias"], error)
    dc_rate = ps["com_admittance"][0] * (error - bias) - xs["dc"] / ps["com_offset_time"][0]
    dc = _clamp(xs["dc"] + h * dc_rate, ps["com_offset_max"][0])
    bias = bias + h * (error - bias) / ps["zmp_bias_time"][0]
    return X.pack(xs, dz=dz, dc=dc, bias=bias, com_last=com, com_vel=com_vel, aim=aim, dc_rate=(dc - xs["dc"]) / ca.fmax(h, 1e-12),
                  last_left_ref=us["left_foot_ref"], last_right_ref=us["right_foot_ref"],
                  left_vel=_twist(xs["last_left_ref"], us["left_foot_ref"], h, started),
                  right_vel=_twist(xs["last_right_ref"], us["right_foot_ref"], h, started),
                  started=[ca.SX(1.0)])


def _output(t, x, u, p):
    xs, us = X.view(x), U.view(u)
    com = us["com_ref"] + ca.vertcat(xs["dc"], 0)
    vel = us["com_vel_ref"] + ca.vertcat(xs["dc_rate"], 0)
    lift = ca.vertcat(0, 0, xs["dz"][0] / 2, 0, 0, 0, 0)
    alpha = left_share(us["zmp_ref"] + P.view(p)["dcm_share"][0] * xs["aim"], us["left_foot_ref"],
                       us["right_foot_ref"])
    return ca.vertcat(com, vel, us["left_foot_ref"] + lift, us["right_foot_ref"] - lift, xs["left_vel"],
                      xs["right_vel"], xs["dc"], xs["dz"], alpha)


@dataclass(frozen=True)
class StabilizerFunctions:
    init: ca.Function
    step: ca.Function
    output: ca.Function


@functools.cache  # one casadi build per prefix and process
def build_functions(prefix: str = "stabilizer") -> StabilizerFunctions:
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, u, p = ca.SX.sym("x", X.size), ca.SX.sym("u", U.size), ca.SX.sym("p", P.size)
    init = ca.Function(f"{prefix}_init", [p], [ca.densify(ca.SX.zeros(X.size, 1))], ["p"], ["x0"])
    step = ca.Function(f"{prefix}_step", [t, h, x, u, p], [_step(t, h, x, u, p)], ["t", "h", "x", "u", "p"],
                       ["x_next"])
    output = ca.Function(f"{prefix}_output", [t, x, u, p], [_output(t, x, u, p)], ["t", "x", "u", "p"], ["y"])
    return StabilizerFunctions(init, step, output)




def stabilizer_entity(prefix: str = "stabilizer") -> Entity:
    """The ``stabilizer`` entity: ports, parameters, state size and kernel."""
    f = build_functions(prefix)
    return Entity(
        name=prefix,
        description="Walking stabilizer (the role of HRP-2's, paper 001 II-A): foot force difference control, "
                    "ZMP feedback on the CoM reference, feet reference twists.",
        inputs=INPUTS, outputs=OUTPUTS, parameters=PARAMETERS,
        kernel=CasadiKernel(f.init, f.step, f.output),
        documentation=__doc__,
    )
