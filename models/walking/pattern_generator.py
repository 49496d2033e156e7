"""The walking pattern generator entity ``pg`` (paper 001 III): its public names, from the package :mod:`.pg`.

The pattern generator is split into modules of one concept each in
``models/walking/pg/`` (see its docstring); this module keeps every name that was
importable from here (``from cosot.models.walking import pattern_generator as pg``).
"""

from .pg import (  # noqa: F401
    EPS_T, INPUTS, NPREVIEW, NQ, NSLOT, NTABLE, OUTPUTS, PARAM, PARAMETERS, STATE, TALOS_COM_HEIGHT,
    TALOS_FEET_Y, TALOS_SOLE_SIZE, TIMES, U, Y, PatternGeneratorFunctions, build_functions,
    pattern_generator_entity, pg_parameter_values, pg_parameter_vector,
)
from .pg import __all__  # noqa: F401
