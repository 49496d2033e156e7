"""Shared fixtures: FMUs built through the real builder, loaded through real FMI calls."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import casadi as ca
import pytest

from cosot.fmus.build import build
from cosot.models.entity import CasadiKernel, Entity, Parameter, Port


_PRIVATE_TMP: Path | None = None


def pytest_configure(config):
    """The test session's temporary files go to a folder of its own (TMPDIR, inherited by the commands the
    tests start), so that what the session leaves behind can be counted without counting other sessions'.
    pytest's own tmp_path folders stay where they were."""
    global _PRIVATE_TMP
    factory = getattr(config, "_tmp_path_factory", None)
    if factory is not None:
        factory.getbasetemp()
    _PRIVATE_TMP = Path(tempfile.mkdtemp(prefix="cosot-tests-"))
    os.environ["TMPDIR"] = str(_PRIVATE_TMP)
    tempfile.tempdir = None  # gettempdir() reads TMPDIR again


def _temporary_folders() -> set[str]:
    """cosot's and FMPy's temporary folders (cosot-*, FMPy's and mkdtemp's tmp*, .extract-*) in gettempdir()."""
    root = Path(tempfile.gettempdir())
    return {p.name for p in root.iterdir() if p.is_dir() and p.name.startswith(("cosot", "tmp", ".extract-"))}


@pytest.fixture(scope="session", autouse=True)
def no_temporary_folder_left():
    """Every temporary extraction goes away: the folders in gettempdir() after the whole session are those
    before it (issue 15)."""
    before = _temporary_folders()
    yield
    left = sorted(_temporary_folders() - before)
    root = tempfile.gettempdir()
    if _PRIVATE_TMP is not None and not left:
        shutil.rmtree(_PRIVATE_TMP, ignore_errors=True)
    assert not left, f"temporary folders left in {root}: {left}"


def mass_damper_spec(name: str = "toy") -> Entity:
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
    return Entity(
        name=name,
        description="mass-damper test model",
        inputs=(Port("f", 1, "N", "force"),),
        outputs=(Port("pos", 1, "m"), Port("vel", 1, "m/s"), Port("twice_f", 1, "N")),
        parameters=(
            Parameter("mass", 1, "kg", start=1.0, min=1e-6, max=1e3, tunable=False),
            Parameter("damping", 1, "N.s/m", start=0.5, min=0.0),
            Parameter("x0", 1, "m", start=0.0),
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


def _scalar_spec(name, description, output_expr, *, with_state=False, inputs=("u",), params=()):
    """A one-output entity written inline: output_expr(t, x, u, p) -> y; optional Euler integrator state."""
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    nx = 1 if with_state else 0
    x, u, p = ca.SX.sym("x", nx), ca.SX.sym("u", len(inputs)), ca.SX.sym("p", len(params))
    init = ca.Function("init", [p], [ca.SX.zeros(nx) if not with_state else p[0]])
    x_next = x + h * u[0] if with_state else ca.SX.zeros(0)
    step = ca.Function("step", [t, h, x, u, p], [x_next])
    output = ca.Function("output", [t, x, u, p], [output_expr(t, x, u, p)])
    return Entity(
        name=name, description=description,
        inputs=tuple(Port(n, 1, "", n) for n in inputs),
        outputs=(Port("y", 1, "", "output"),),
        parameters=tuple(Parameter(n, 1, "", start=v) for n, v in params),
        kernel=CasadiKernel(init, step, output), default_step=0.01, default_stop=1.0,
    )


def toy_specs():
    nan = float("nan")
    return [
        # x' = u by explicit Euler, y = x (no direct feedthrough)
        _scalar_spec("integ", "integrator", lambda t, x, u, p: x[0], with_state=True, params=(("x0", 1.0),)),
        # y = -a u (direct feedthrough)
        _scalar_spec("gain", "gain", lambda t, x, u, p: -p[0] * u[0], params=(("a", 2.0),)),
        # y = k u + c (direct feedthrough), for algebraic loops
        _scalar_spec("affine", "affine map", lambda t, x, u, p: p[0] * u[0] + p[1], params=(("k", 0.5), ("c", 1.0))),
        # y = time (no inputs)
        _scalar_spec("clock", "clock", lambda t, x, u, p: t, inputs=()),
        # y = t until 0.5 s, then NaN: the runtime turns it into an FMI error
        _scalar_spec("fails", "fails at 0.5 s", lambda t, x, u, p: ca.if_else(t < 0.5 - 1e-9, t, nan), inputs=()),
    ]


@pytest.fixture(scope="session")
def toys(tmp_path_factory):
    """name -> BuildResult of the small test entities, built once per session."""
    root = tmp_path_factory.mktemp("toys")
    return {spec.name: build(spec, root=root) for spec in toy_specs()}
