"""What the ``pg`` entity declares: its ports, its parameters and the layout of its state.

The robot's numbers (Talos) are gathered at the top; every other default is the
gait of paper 001 (timings of III-A, the step height) or the tick of the 5 ms loop.
Sizes that are structural (the seven-slot window of III-A, the footprint queue,
the preview horizon of III-C) are module constants: changing them needs a new
build. The equations that use these quantities are in the sibling modules.
"""

from __future__ import annotations

from ...entity import FOOTPRINT, POSE, Layout, parameter, port
from ...robot import talos
from .. import lipm
from ..preview import NMOMENTS, preview_gains

# Robot numbers (models/robot/talos.py) --------------------------------------------------------
TALOS_COM_HEIGHT = talos.WALKING_COM_HEIGHT   # [m] z_c of the LIPM
TALOS_FEET_Y = talos.WALKING_FEET_Y           # [m] the initial soles at y = +-TALOS_FEET_Y
TALOS_SOLE_SIZE = talos.SOLE_SIZE             # [m] sole length and width (the support polygon)

# Structural sizes ----------------------------------------------------------------------------
NSLOT = 7
NQ = 64              # footprint queue capacity (structural): a 50-step plan in one parsecmd
NPREVIEW = 320       # preview horizon in ticks (structural): 1.6 s at 5 ms
NTABLE = NMOMENTS * (NPREVIEW + 1)
EPS_T = 1e-7         # [s] tolerance on slot boundaries

STATE = Layout([
    ("tb", NSLOT + 1, "slot boundaries [s]: slot j spans [tb[j], tb[j+1]); tb[7] is the end of the plan"),
    ("A", 2 * NSLOT * lipm.NCOEF, "CoM polynomial coefficients A_i per axis (x, y) and slot [m/s^i]"),
    ("V", 2 * NSLOT, "cosh coefficient V per axis and slot [m] (eq. 2)"),
    ("W", 2 * NSLOT, "sinh coefficient W per axis and slot [m] (eq. 2)"),
    ("K", 2 * (NSLOT + 1), "ideal ZMP knots per axis: value at the start of each slot and at the end [m]"),
    ("dev_t", 2, "start time and duration of the first interval of the window [s]"),
    ("dev", 2 * lipm.NCOEF, "polynomial ZMP minus ideal ZMP on the first interval, per axis [m/s^i]"),
    ("F", 15, "footprints F0..F4 (x, y, theta) of the window in the world frame [m, m, rad]"),
    ("r", 9, "F2, F3, F4 relative to F1, F2, F3 [m, m, rad]"),
    ("side", 1, "1 if the even footprints (F0, F2, F4) are the left foot"),
    ("sw_t", 2, "start time and duration of the swing of slot 1 [s]"),
    ("sw", 25, "swing of slot 1: x, y, theta (degree 5) and z (degree 6) polynomials in s in [0, 1]"),
    ("queue", 3 * NQ, "footprint queue, each relative to its support foot [m, m, rad]"),
    ("nq", 1, "number of footprints in the queue"),
    ("stopping", 1, "1 once a stop was requested: the window is no longer extended"),
    ("prev_step_request", 1, "step_request at the previous tick (edge detection)"),
    ("prev_modify_request", 1, "modify_request at the previous tick (edge detection)"),
    ("mod_status", 1, "status of the last modification request"),
    ("time_shift", 1, "time shift applied to the current single support [s]"),
    ("corr", 14, "preview correction per axis: c, c', c'' [m, m/s, m/s^2], their change over the last "
             "tick, and the jerk [m/s^3]"),
])

INPUTS = (
    port("next_footprint", 3, "", "next footprint (x [m], y [m], theta [rad]) relative to its support foot", elements=FOOTPRINT),
    port("step_request", 1, "1", "1: take next_footprint (rising edge at any tick, or held at a step boundary)"),
    port("modify_request", 1, "1", "rising edge: move the landing of the swinging foot to modified_footprint"),
    port("modified_footprint", 3, "", "new landing (x [m], y [m], theta [rad]) relative to the support foot", elements=FOOTPRINT),
    port("stop_request", 1, "1", "1 at a step boundary: finish the planned steps and stop"),
)

OUTPUTS = (
    port("com", 3, "m", "CoM reference in the world frame"),
    port("com_vel", 3, "m/s", "CoM velocity reference"),
    port("com_acc", 3, "m/s2", "CoM acceleration reference"),
    port("zmp_ref", 2, "m", "ZMP reference on the ground (polynomial ZMP + orthogonal correction)"),
    port("zmp_ideal", 2, "m", "ideal ZMP: foot centres joined by cubics, without the window's deviation"),
    port("left_foot_ref", 7, "", "left sole pose: position [m] then unit quaternion (w, x, y, z)", (0, 0, 0, 1, 0, 0, 0), elements=POSE),
    port("right_foot_ref", 7, "", "right sole pose: position [m] then unit quaternion (w, x, y, z)", (0, 0, 0, 1, 0, 0, 0), elements=POSE),
    port("support_phase", 1, "1", "0 double support or standing, 1 left foot support, 2 right foot support"),
    port("step_begin", 1, "1", "1 on the tick a step boundary takes the next footprint"),
    port("time_shift", 1, "s", "time shift applied to the current single support by the last modification"),
    port("modification_status", 1, "1", "0 none, 1 accepted, -1 refused too late, -2 refused not in single support"),
    port("walking", 1, "1", "1 while a plan runs, 0 standing"),
    port("queue_size", 1, "1", "footprints waiting in the queue"),
)


def _default_parameters():
    g = preview_gains(TALOS_COM_HEIGHT, talos.GRAVITY, 0.005, NPREVIEW)
    return (
        parameter("single_support_time", 1, "s", "single support duration", 0.78, 0.05, 10.0),
        parameter("double_support_time", 1, "s", "double support duration between steps", 0.1, 0.005, 5.0),
        parameter("initial_double_support_time", 1, "s", "double support before the first step from rest", 0.8, 0.05, 10.0),
        parameter("final_double_support_time", 1, "s", "double support ending at rest after the last step", 1.2, 0.05, 20.0),
        parameter("com_height", 1, "m", "constant CoM height z_c above the ground (LIPM)", TALOS_COM_HEIGHT, 0.1, 5.0),
        parameter("gravity", 1, "m/s2", "gravity g", talos.GRAVITY, 0.1, 100.0),
        parameter("step_height", 1, "m", "swing foot apex height", 0.05, 0.0, 0.5),
        parameter("step_width", 1, "m", "lateral distance of a step on the spot", 2 * TALOS_FEET_Y, 0.0, 1.0),
        parameter("left_foot_initial", 7, "", "initial left sole pose (position [m], quaternion w, x, y, z)",
                  (0.0, TALOS_FEET_Y, 0.0, 1.0, 0.0, 0.0, 0.0), -100.0, 100.0, elements=POSE),
        parameter("right_foot_initial", 7, "", "initial right sole pose (position [m], quaternion w, x, y, z)",
                  (0.0, -TALOS_FEET_Y, 0.0, 1.0, 0.0, 0.0, 0.0), -100.0, 100.0, elements=POSE),
        parameter("sole_size", 2, "m", "sole length and width (the support polygon; not used by the trajectories)",
                  TALOS_SOLE_SIZE, 0.0, 1.0),
        parameter("tick", 1, "s", "control period; the step size h must equal it", 0.005, 1e-4, 0.1),
        parameter("preview_correction", 1, "1", "1: add the orthogonal ZMP correction by preview control (III-C)",
                  1.0, 0.0, 1.0),
        parameter("preview_gain_integral", 1, "", "Kajita preview control G_i (from preview_gains)", g.gain_integral),
        parameter("preview_gain_state", 3, "", "Kajita preview control G_x on (c, c', c'')", g.gain_state),
        parameter("preview_moments", NTABLE, "", "moments M_l(n) of the preview gains, l = 0..4, n = 0..N",
                  g.moments.ravel()),
        parameter("time_shift_min", 1, "s", "lowest time shift of a modification", -0.2, -5.0, 0.0),
        parameter("time_shift_max", 1, "s", "highest time shift of a modification", 0.4, 0.0, 5.0),
        parameter("initial_footprints", 3 * NQ, "", "footprints queued at start (relative, x y theta each)",
                  0.0, -10.0, 10.0),
        parameter("initial_footprint_count", 1, "1", "how many of initial_footprints are queued", 0.0, 0.0, NQ),
    )


PARAMETERS = _default_parameters()
PARAM = Layout([(p.name, p.size, p.description) for p in PARAMETERS])
U = Layout([(p.name, p.size, p.description) for p in INPUTS])
Y = Layout([(p.name, p.size, p.description) for p in OUTPUTS])
TIMES = ("single_support_time", "double_support_time", "initial_double_support_time", "final_double_support_time")
