"""Kernel kind 2: a Modelica model -> casadi ODE (translate.py) -> a fixed-step :class:`Entity`.

The ODE ``xdot = f(t, x, u, p)`` from rumoca's flattened DAE is wrapped in a
classical Runge-Kutta step; the FMU runs ceil(h / substep) of them per doStep,
with ``substep`` [s] an extra parameter of the entity. The three Modelica
entities of cosot are declared at the end.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from .. import entity as el
from ..entity import CasadiKernel, Elements, Entity, Parameter, Port
from . import translate

HERE = Path(__file__).resolve().parent


def rk4_step(ode: ca.Function, np_model: int) -> ca.Function:
    """step(t, h, x, u, p) -> x_next: one RK4 step of h; p's last element (the substep) is unused."""
    nx, nu = ode.numel_in(1), ode.numel_in(2)
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, u, p = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", np_model + 1)
    pm = p[:np_model]
    k1 = ode(t, x, u, pm)
    k2 = ode(t + h / 2, x + h / 2 * k1, u, pm)
    k3 = ode(t + h / 2, x + h / 2 * k2, u, pm)
    k4 = ode(t + h, x + h * k3, u, pm)
    x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("step", [t, h, x, u, p], [x_next], ["t", "h", "x", "u", "p"], ["x_next"])


def entity_from_modelica(path, model: str, name: str, *, substep: float = 1e-3, default_step: float = 0.005,
                         default_stop: float = 10.0, elements: dict[str, Elements] | None = None) -> Entity:
    """An entity from a Modelica model; ``substep`` [s] is the default internal step; ``elements`` says what
    the elements of the named vectors are (Modelica gives an array one unit); the documentation is the model's
    own source."""
    elements = elements or {}
    m = translate.load(path, model)
    np_model = sum(v.size for v in m.parameters)
    t, x = ca.SX.sym("t"), ca.SX.sym("x", sum(v.size for v in m.states))
    u = ca.SX.sym("u", sum(v.size for v in m.inputs))
    p = ca.SX.sym("p", np_model + 1)
    output = ca.Function("output", [t, x, u, p], [m.output(t, x, u, p[:np_model])], ["t", "x", "u", "p"], ["y"])
    init = ca.Function("init", [p], [m.init(p[:np_model])], ["p"], ["x0"])
    parameters = tuple(
        Parameter(v.name, v.size, v.unit, description=v.description, start=v.start,
                  min=-float("inf") if v.min is None else v.min,
                  max=float("inf") if v.max is None else v.max)
        for v in m.parameters
    ) + (Parameter("substep", 1, "s", description="internal fixed step of the RK4 integrator [s]", start=substep,
                   min=1e-7, max=1.0),)
    return Entity(
        name=name,
        description=m.description or f"Modelica model {m.name}",
        inputs=tuple(Port(v.name, v.size, v.unit, v.description, v.start, elements=elements.get(v.name))
                     for v in m.inputs),
        outputs=tuple(Port(v.name, v.size, v.unit, v.description, elements=elements.get(v.name)) for v in m.outputs),
        parameters=parameters,
        kernel=CasadiKernel(init, rk4_step(m.ode, np_model), output, substep="substep"),
        default_step=default_step,
        default_stop=default_stop,
        documentation=f"Modelica model {m.name} ({Path(path).name}), translated by cosot through rumoca:\n\n"
                      + Path(path).read_text(),
    )


def admittance(name: str = "admittance") -> Entity:
    """The 6D admittance of paper 000 eq. 11 (Admittance.mo)."""
    return entity_from_modelica(HERE / "Admittance.mo", "Admittance", name,
                                elements={"wrench": el.WRENCH, "displacement": el.DISPLACEMENT, "velocity": el.TWIST})


def human(name: str = "human") -> Entity:
    """A human leader's hand trajectory (HumanOperator.mo)."""
    return entity_from_modelica(HERE / "HumanOperator.mo", "HumanOperator", name, default_stop=20.0,
                                elements={"hand_pose": el.POSE, "hand_twist": el.TWIST})


def coupling(name: str = "coupling") -> Entity:
    """The soft wrist coupling of DESIGN.md §2 without the robot: the wrench a leader's hand exerts on a
    follower's hand through a spring-damper (WristCoupling.mo)."""
    return entity_from_modelica(HERE / "WristCoupling.mo", "WristCoupling", name,
                                elements={"leader_pose": el.POSE, "leader_twist": el.TWIST, "wrench": el.WRENCH,
                                          "follower_displacement": el.DISPLACEMENT, "follower_velocity": el.TWIST})
