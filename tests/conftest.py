"""Shared fixtures: FMUs built through the real builder, loaded through real FMI calls."""

from __future__ import annotations

import casadi as ca
import pytest

from cosot.fmus.build import build
from cosot.fmus.spec import CasadiKernel, EntitySpec, Parameter, Port


def mass_damper_spec(name: str = "toy") -> EntitySpec:
    """A 1D mass-damper m a + b v = f, explicit Euler, written inline (no asset files).

    Outputs: position, velocity and 2 f (a direct feedthrough, to exercise the
    ModelStructure dependencies); parameters: mass (fixed), damping (tunable), x0.
    """
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 3)
    init = ca.Function("init", [p], [ca.vertcat(p[2], 0)])
    x_next = ca.vertcat(x[0] + h * x[1], x[1] + h * (u[0] - p[1] * x[1]) / p[0])
    step = ca.Function("step", [t, h, x, u, p], [x_next])
    output = ca.Function("output", [t, x, u, p], [ca.vertcat(x[0], x[1], 2 * u[0])])
    return EntitySpec(
        name=name,
        description="mass-damper test model",
        inputs=(Port("f", 1, "N", "force"),),
        outputs=(Port("pos", 1, "m"), Port("vel", 1, "m/s"), Port("twice_f", 1, "N")),
        parameters=(
            Parameter("mass", 1, "kg", 1.0, min=1e-6, max=1e3, tunable=False),
            Parameter("damping", 1, "N.s/m", 0.5, min=0.0),
            Parameter("x0", 1, "m", 0.0),
        ),
        kernel=CasadiKernel(init, step, output),
        default_step=0.01,
        default_stop=1.0,
    )


@pytest.fixture(scope="session")
def toy(tmp_path_factory):
    """The mass-damper built into FMI 2.0 and 3.0 FMUs in a temporary build folder."""
    return build(mass_damper_spec(), root=tmp_path_factory.mktemp("build"))


@pytest.fixture(scope="session")
def admittance_fmus():
    from cosot.fmus import entities

    return build(entities.spec("admittance"))


@pytest.fixture(scope="session")
def human_fmus():
    from cosot.fmus import entities

    return build(entities.spec("human"))
