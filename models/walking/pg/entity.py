"""The ``pg`` entity description and its parameter values, the preview gains included (paper 001 III-C).

:func:`pg_parameter_values` checks the overrides (names, sizes, ranges, durations
that are whole numbers of ticks) and recomputes the preview gains of Kajita's
controller (:func:`preview.preview_gains`) from z_c, g and the tick unless they
are given. :func:`pattern_generator_entity` builds the kernel once per prefix.
"""

from __future__ import annotations

import numpy as np

from ..preview import preview_gains
from ...entity import CasadiKernel, Entity
from .declaration import INPUTS, NPREVIEW, NQ, OUTPUTS, PARAMETERS, STATE, TIMES
from .kernel import build_functions


def pg_parameter_values(**overrides) -> dict[str, np.ndarray]:
    """Every parameter's value (name -> array), with the preview gains recomputed from z_c, g and tick.

    Durations must be whole numbers of ticks (the window's boundaries then fall on
    ticks); a ValueError says which one is not.
    """
    known = {prm.name: prm for prm in PARAMETERS}
    for name in overrides:
        if name not in known:
            raise ValueError(f"pg: no parameter named '{name}'; known: {', '.join(known)}")
    values = {name: np.asarray(prm.start, float) for name, prm in known.items()}
    for name, v in overrides.items():
        v = np.atleast_1d(np.asarray(v, float)).ravel()
        if name == "initial_footprints" and v.size <= 3 * NQ:
            if v.size % 3:
                raise ValueError("pg: initial_footprints needs (x, y, theta) triples")
            values["initial_footprint_count"] = np.array([v.size // 3], float)   # a full queue too
            v = np.concatenate([v, np.zeros(3 * NQ - v.size)])
        if v.size == 1 and known[name].size > 1:
            v = np.full(known[name].size, v[0])
        if v.size != known[name].size:
            raise ValueError(f"pg: parameter '{name}' needs {known[name].size} values, got {v.size}")
        values[name] = v
    tick = float(values["tick"][0])
    for name in TIMES:
        n = float(values[name][0]) / tick
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"pg: {name} = {values[name][0]} s is not a whole number of ticks "
                             f"({tick} s); choose a multiple of the tick")
    for name, prm in known.items():
        v = values[name]
        if np.any(v < prm.min) or np.any(v > prm.max):
            raise ValueError(f"pg: parameter '{name}' = {v if v.size < 8 else '...'} is outside "
                             f"[{prm.min}, {prm.max}]")
    gains_given = {"preview_gain_integral", "preview_gain_state", "preview_moments"} & set(overrides)
    if not gains_given:
        g = preview_gains(float(values["com_height"][0]), float(values["gravity"][0]), tick, NPREVIEW)
        values["preview_gain_integral"] = np.array([g.gain_integral])
        values["preview_gain_state"] = g.gain_state
        values["preview_moments"] = g.moments.ravel()
    return values


def pg_parameter_vector(**overrides) -> np.ndarray:
    values = pg_parameter_values(**overrides)
    return np.concatenate([values[prm.name] for prm in PARAMETERS])




def pattern_generator_entity(prefix: str = "pg") -> Entity:
    """The ``pg`` entity: ports, parameters and kernel; its step advances one control tick (a doStep of h
    runs h / tick of them), and its ``parsecmd`` language is :func:`..parsecmd.pg_commands`."""
    from ..parsecmd import pg_commands

    f = build_functions(prefix)
    return Entity(
        name=prefix,
        description="Walking pattern generator after Morisawa (paper 001 III): analytical CoM/ZMP on a "
                    "three-step window, on-line footprint modification with time shift, orthogonal ZMP "
                    "correction by preview control, swing-foot trajectories.",
        inputs=INPUTS, outputs=OUTPUTS, parameters=PARAMETERS,
        kernel=CasadiKernel(f.init, f.step, f.output, substep="tick"),
        documentation=_documentation(),
        default_stop=12.0,
        commands=pg_commands,
        extra={"functions": f, "state_layout": STATE},
    )


def _documentation() -> str:
    """The pattern generator's documentation: the package's overview and each concept's module docstring."""
    from . import correction, modification, steps, swing, window
    from .. import pg

    return "\n\n".join(m.__doc__.strip() for m in (pg, window, steps, modification, correction, swing))
