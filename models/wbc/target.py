"""The ``reach_target`` entity: the hand goals of paper 003's Fig. 2-5 as a signal source.

    x(t) = offset + amplitude sin(2π t / period),   ẋ(t), ẍ(t) its derivatives (exact)

with ``offset`` and ``amplitude`` 3-vectors: Fig. 2-3's sinusoid (period 4 s, |amplitude| 0.6 m), or, with
no amplitude, Fig. 4-5's fixed goal. The wbc takes x as a goal relative to where the hand starts
(``<task>_relative = 1``) and ẋ, ẍ as its feed-forward. The outputs are functions of the time of the
communication point: no state, no input.
"""

from __future__ import annotations

import math

import casadi as cs

from ..entity import CasadiKernel, Entity, parameter, port


def entity(name: str = "reach_target") -> Entity:
    t, h = cs.SX.sym("t"), cs.SX.sym("h")
    x, u, p = cs.SX.sym("x", 1), cs.SX.sym("u", 0), cs.SX.sym("p", 7)
    offset, amplitude, period = p[0:3], p[3:6], p[6]
    w = 2 * math.pi / period
    s, c = cs.sin(w * t), cs.cos(w * t)
    y = cs.vertcat(offset + amplitude * s, amplitude * w * c, -amplitude * w * w * s)
    init = cs.Function(f"{name}_init", [p], [cs.DM.zeros(1)])
    step = cs.Function(f"{name}_step", [t, h, x, u, p], [x])
    output = cs.Function(f"{name}_output", [t, x, u, p], [cs.densify(y)])
    return Entity(
        name=name, description="a goal offset + amplitude sin(2 pi t / period) with its velocity and acceleration",
        inputs=(),
        outputs=(port("position", 3, "m", "goal, world axes"), port("velocity", 3, "m/s", "its velocity"),
                 port("acceleration", 3, "m/s2", "its acceleration")),
        parameters=(parameter("offset", 3, "m", "constant part of the goal", 0.0),
                    parameter("amplitude", 3, "m", "amplitude of the sinusoid, per axis", 0.0),
                    parameter("period", 1, "s", "period of the sinusoid", 4.0, 1e-3, 1e6)),
        kernel=CasadiKernel(init, step, output), default_step=0.001, default_stop=8.0, documentation=__doc__,
    )
