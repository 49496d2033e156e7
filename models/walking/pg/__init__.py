"""The walking pattern generator entity ``pg`` (paper 001 III, paper 000 III-B.8), one concept a module.

What it computes, per 5 ms tick:

* CoM and ZMP along x and y in closed form (Morisawa, eq. 1-2, :mod:`lipm`) on a
  window of seven slots, three steps with the robot stopping at the third (III-A):
  :mod:`.window`;
* the feet: five footprints F0..F4 of the window; slot 2i is double support on
  (F_i, F_i+1), slot 2i+1 single support on F_i+1 with the other foot swinging
  from F_i to F_i+2. Even footprints are one foot, odd ones the other:
  :mod:`.swing`;
* the orthogonal ZMP correction of III-C (:mod:`preview`): the deviation of the
  first interval's polynomial ZMP from the ideal one goes through Kajita's preview
  controller; its CoM/ZMP output is added to the polynomial ones: :mod:`.correction`.

When the window changes (each a short-circuit casadi branch, run only on its tick):

* start from standing, and the step boundary where the window slides by one step
  and takes the next footprint from the queue (or a step on the spot, V-A):
  :mod:`.steps`. The pg reports ``step_begin`` = 1 on that tick: the footprint it
  takes is the one that follows the two already planned, and it must be given
  relative to its own support foot, the foot that supports now;
* on-line modification with time shift (III-B): :mod:`.modification`.

The rest:

* :mod:`.declaration` — the ports, the parameters, the state layout, the
  structural sizes and the robot's numbers;
* :mod:`.context` — one symbolic (t, x, p) with the quantities every branch reads;
* :mod:`.kernel` — ``init``, ``output`` and the ``step`` chain of the branches;
* :mod:`.entity` — the parameter values (preview gains) and the entity description.

``support_phase``: 0 double support (and standing), 1 single support on the left
foot, 2 single support on the right foot. The step function assumes h == ``tick``
(the preview gains are for that tick).
"""

from .declaration import (
    EPS_T, INPUTS, NPREVIEW, NQ, NSLOT, NTABLE, OUTPUTS, PARAM, PARAMETERS, STATE, TALOS_COM_HEIGHT,
    TALOS_FEET_Y, TALOS_SOLE_SIZE, TIMES, U, Y,
)
from .entity import pattern_generator_entity, pg_parameter_values, pg_parameter_vector
from .kernel import PatternGeneratorFunctions, build_functions

__all__ = [
    "EPS_T", "INPUTS", "NPREVIEW", "NQ", "NSLOT", "NTABLE", "OUTPUTS", "PARAM", "PARAMETERS", "STATE",
    "TALOS_COM_HEIGHT", "TALOS_FEET_Y", "TALOS_SOLE_SIZE", "TIMES", "U", "Y",
    "PatternGeneratorFunctions", "build_functions",
    "pattern_generator_entity", "pg_parameter_values", "pg_parameter_vector",
]
