"""Walking: the pattern generator ``pg`` and the footstep decider ``footsteps`` (paper 001 III, V).

* :func:`pattern_generator_entity` / :func:`footstep_decider_entity` — the entities (ports,
  parameters, casadi kernel ``init``/``step``/``output``); the pattern generator's modules are in
  :mod:`.pg`;
* :func:`pg_parameter_vector`, :func:`footsteps_parameter_vector` — parameter vectors;
* :func:`parse_pg_commands` — ``:singlesupporttime 0.780 ...`` -> parameter values;
* :mod:`.reference` — plain numpy references of the same equations.
"""

from .footsteps import footstep_decider_entity, footsteps_parameter_vector
from .parsecmd import parse_pg_commands
from .pg import pattern_generator_entity, pg_parameter_values, pg_parameter_vector

__all__ = [
    "footstep_decider_entity", "footsteps_parameter_vector", "parse_pg_commands",
    "pattern_generator_entity", "pg_parameter_values", "pg_parameter_vector",
]
