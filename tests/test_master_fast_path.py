"""The master's fast path: the C struct and its ctypes mirror, failures, the build of stepper.c, parsed keys."""

from __future__ import annotations

import ctypes
import dataclasses

import casadi as ca
import numpy as np
import pytest

from cosot.fmus.build import build
from cosot.models.entity import CasadiKernel, Entity, Parameter, Port
from cosot.orchestrator import native
from cosot.orchestrator.api import load_system
from cosot.orchestrator.master import FastUnit
from cosot.orchestrator.system import ConfigError, ParamKey


@pytest.fixture(scope="module")
def relay3(tmp_path_factory):
    """y = x, x_next = u on 3-vectors: the inputs of one step are the outputs of the next."""
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, u, p = ca.SX.sym("x", 3), ca.SX.sym("u", 3), ca.SX.sym("p", 1)
    spec = Entity(
        name="relay3", description="delays 3 reals by one step",
        inputs=(Port("u", 3, "", "input"),), outputs=(Port("y", 3, "", "output"),),
        parameters=(Parameter("x0", 1, "", start=0.0),),
        kernel=CasadiKernel(ca.Function("init", [p], [ca.repmat(p, 3, 1)]), ca.Function("step", [t, h, x, u, p], [u]),
                            ca.Function("output", [t, x, u, p], [x])),
        default_step=0.1, default_stop=1.0)
    return build(spec, root=tmp_path_factory.mktemp("relay3"))


@pytest.fixture
def fresh_stepper(monkeypatch, tmp_path):
    """load_stepper as in a new process, compiling into an empty cache folder."""
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    for name, value in (("_LIB", None), ("_BUILD_ERROR", None), ("_WARNED", False)):
        monkeypatch.setattr(native, name, value)
    return monkeypatch


def test_ctypes_mirror_matches_the_c_structs(fresh_stepper, tmp_path):
    fresh_stepper.setenv("COSOT_MASTER_LOOP", "native")
    lib = native.load_stepper(tmp_path / "cache")
    assert lib.cs_unit_size() == ctypes.sizeof(native.CsUnit)
    native.check_layout(lib)

    class Shorter(ctypes.Structure):
        _fields_ = native.CsUnit._fields_[:-1]

    class Swapped(ctypes.Structure):  # same size, an int and a double exchanged
        _fields_ = [native.CsUnit._fields_[i] for i in (0, 2, 1, *range(3, len(native.CsUnit._fields_)))]

    for wrong in (Shorter, Swapped):
        with pytest.raises(native.NativeStepperError, match="do not match stepper.c"):
            native.check_layout(lib, unit=wrong)


def test_every_cs_unit_field_is_a_fast_unit_field():
    fields = {f.name for f in dataclasses.fields(FastUnit)}
    assert {name for name, _ in native.CsUnit._fields_} <= fields


def _broken_source(tmp_path):
    source = tmp_path / "stepper.c"
    # an unused variable: only a warning, which -Werror makes an error
    source.write_text(native.SOURCE.read_text().replace("static double now(void) {",
                                                        "static double now(void) {\n    int unused_here;"))
    return source


def test_a_stepper_that_does_not_build_warns_and_falls_back(fresh_stepper, tmp_path, capsys):
    fresh_stepper.setattr(native, "SOURCE", _broken_source(tmp_path))
    fresh_stepper.delenv("COSOT_MASTER_LOOP", raising=False)
    with pytest.warns(RuntimeWarning, match="unused_here"):
        assert native.load_stepper(tmp_path / "cache") is None
    err = capsys.readouterr().err
    assert "the C step loop cannot be built" in err and "error: unused variable" in err


def test_asking_for_the_native_loop_that_does_not_build_is_an_error(fresh_stepper, tmp_path):
    fresh_stepper.setattr(native, "SOURCE", _broken_source(tmp_path))
    fresh_stepper.setenv("COSOT_MASTER_LOOP", "native")
    with pytest.raises(native.NativeStepperError, match="unused_here"):
        native.load_stepper(tmp_path / "cache")
    fresh_stepper.setenv("COSOT_MASTER_LOOP", "python")
    assert native.load_stepper(tmp_path / "cache") is None


def test_no_compiler(fresh_stepper, tmp_path):
    fresh_stepper.setenv("CC", "/nonexistent/cc")
    fresh_stepper.setenv("COSOT_MASTER_LOOP", "c")
    with pytest.raises(native.NativeStepperError, match="not found"):
        native.load_stepper(tmp_path / "cache")


def test_unknown_loop_name(fresh_stepper, tmp_path):
    fresh_stepper.setenv("COSOT_MASTER_LOOP", "fortran")
    with pytest.raises(native.NativeStepperError, match="COSOT_MASTER_LOOP"):
        native.load_stepper(tmp_path / "cache")


def _write(tmp_path, text):
    path = tmp_path / "system.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("loop", ["c", "python"])
def test_a_failure_names_component_phase_and_status(toys, tmp_path, monkeypatch, loop):
    monkeypatch.setenv("COSOT_MASTER_LOOP", loop)
    config = _write(tmp_path, f"""
[system]
stop_time = 1.0
step = 0.01
[[components]]
name = "clock"
fmu = "{toys['clock'].fmi3}"
[[components]]
name = "bad"
fmu = "{toys['fails'].fmi2}"
""")
    result = load_system(config).run()
    assert result.summary["step_loop"] == loop
    assert result.status == "error" and result.error.component == "bad"
    assert str(result.error).startswith("component 'bad' failed in doStep (status Error) at t = 0.49 s: ")


@pytest.mark.parametrize("version", [2, 3])
def test_element_parameters_and_event_sets_in_both_loops(relay3, tmp_path, monkeypatch, version):
    """'u[2]' sets one element of a vector input before initialization (FMI 2.0: one scalar; FMI 3.0: the
    whole array, the other elements at their start values), an event sets another one during the run (FMI
    3.0: the array read back and rewritten); both loops give the same traces."""
    fmu = relay3.fmi2 if version == 2 else relay3.fmi3
    config = _write(tmp_path, f"""
[system]
stop_time = 0.5
step = 0.1
[[components]]
name = "r"
fmu = "{fmu}"
[components.parameters]
"u[2]" = 5.0
x0 = 1.0
[[events]]
when = "time > 0.25"
set = {{ "r.u[3]" = 7.0 }}
""")
    results = {}
    for loop in ("c", "python"):
        monkeypatch.setenv("COSOT_MASTER_LOOP", loop)
        results[loop] = load_system(config).run()
        assert results[loop].status == "ok", results[loop].error
    r = results["c"]
    y = np.column_stack([r[f"r.y[{i}]"] for i in (1, 2, 3)])
    np.testing.assert_array_equal(y, [[1, 1, 1], [0, 5, 0], [0, 5, 0], [0, 5, 0], [0, 5, 7], [0, 5, 7]])
    for name in r.traces:
        assert np.array_equal(r[name], results["python"][name]), name


def test_an_element_out_of_range_is_a_config_error(relay3, tmp_path):
    config = _write(tmp_path, f"""
[system]
stop_time = 0.5
step = 0.1
[[components]]
name = "r"
fmu = "{relay3.fmi3}"
[components.parameters]
"u[4]" = 5.0
""")
    with pytest.raises(ConfigError) as info:
        load_system(config).run()
    assert str(info.value) == f"{config}:9: 'r.u[4]' is out of range: 'u' has 3 elements"


def test_param_key():
    assert ParamKey.parse("B") == ParamKey("B")
    assert ParamKey.parse("B[4]") == ParamKey("B", 4)
    assert ParamKey.parse("body.m[12]") == ParamKey("body.m", 12)
    assert ParamKey.parse("B[x]") == ParamKey("B[x]")  # no such port: reported as unknown
    assert str(ParamKey("B", 4)) == "B[4]"
