"""The shared C runtime through real FMI 2.0 and 3.0 calls: validation, rollback, bad input, misuse."""

from __future__ import annotations

import ctypes
import math
import shutil

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosot.orchestrator.check import Instance, check_fmu

ERROR = 3


def fmu_path(toy, version):
    return toy.fmi2 if version == 2 else toy.fmi3


@pytest.mark.parametrize("version", [2, 3])
def test_validation_has_no_findings(toy, version):
    assert validate_fmu(str(fmu_path(toy, version))) == []


@pytest.mark.parametrize("version", [2, 3])
def test_cosot_check_passes(toy, version):
    findings = check_fmu(fmu_path(toy, version))
    assert all(f.ok for f in findings), [f for f in findings if not f.ok]
    assert len(findings) == 8  # the archive check (what cosot run refuses), validate_fmu, six FMI checks


@pytest.mark.parametrize("version", [2, 3])
def test_simulate_fmu_matches_euler_by_hand(toy, version):
    """fmpy.simulate_fmu runs it; the trace equals the explicit Euler recursion."""
    res = fmpy.simulate_fmu(str(fmu_path(toy, version)), start_values={"f": 1.0, "damping": 2.0, "mass": 0.5},
                            stop_time=1.0, step_size=0.01, output_interval=0.01)
    x, v, h = 0.0, 0.0, 0.01
    for k in range(1, len(res)):
        x, v = x + h * v, v + h * (1.0 - 2.0 * v) / 0.5
        assert res["pos"][k] == pytest.approx(x, rel=1e-12, abs=1e-15)
        assert res["vel"][k] == pytest.approx(v, rel=1e-12, abs=1e-15)
    assert np.all(res["twice_f"] == 2.0)


def test_model_structure_declares_feedthrough(toy):
    md = fmpy.read_model_description(str(toy.fmi2))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps == {"pos": [], "vel": [], "twice_f": ["f"]}
    md3 = fmpy.read_model_description(str(toy.fmi3))
    deps3 = {u.variable.name: [d.name for d in u.dependencies] for u in md3.outputs}
    assert deps3 == deps


@pytest.mark.parametrize("version", [2, 3])
def test_state_rollback_is_bit_identical(toy, version):
    inst = Instance(fmu_path(toy, version))
    try:
        inst.initialize(values={"f": 3.0})
        for _ in range(7):
            inst.step(0.01)
        state = inst.get_state()
        t0 = inst.time
        first = []
        for k in range(20):
            inst.set("f", math.sin(k))
            inst.step(0.01)
            first.append(np.concatenate([inst.get("pos"), inst.get("vel")]))
        for restore in ("copy", "serialized"):
            inst.set_state(state if restore == "copy" else inst.deserialize(inst.serialize(state)))
            inst.time = t0
            again = []
            for k in range(20):
                inst.set("f", math.sin(k))
                inst.step(0.01)
                again.append(np.concatenate([inst.get("pos"), inst.get("vel")]))
            assert np.array_equal(np.array(first), np.array(again)), restore
        inst.free_state(state)
    finally:
        inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_nan_input_is_an_error_naming_the_variable_then_reset_and_free(toy, version):
    inst = Instance(fmu_path(toy, version))
    try:
        inst.initialize(values={"f": 1.0})
        inst.step(0.01)
        with pytest.raises(FMICallException):
            inst.set("f", float("nan"))
        assert "'f'" in inst.last_error and "NaN" in inst.last_error
        # the rejected value changed nothing: the input keeps its value and the run goes on
        assert inst.get("f")[0] == 1.0 and inst.get("twice_f")[0] == 2.0
        inst.step(0.01)
        assert inst.get("vel")[0] == pytest.approx(0.01 + 0.01 * (1 - 0.5 * 0.01))
        inst.raw.reset()
        inst.initialize()
        inst.step(0.01)
    finally:
        inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_parameter_range_and_fixed_parameters(toy, version):
    inst = Instance(fmu_path(toy, version))
    try:
        with pytest.raises(FMICallException):
            inst.set("mass", -1.0)
        assert "'mass'" in inst.last_error and "outside its valid range" in inst.last_error
        inst.initialize(values={"mass": 2.0})
        with pytest.raises(FMICallException):
            inst.set("mass", 3.0)  # fixed: only before initialization ends
        assert "fixed parameter" in inst.last_error
        inst.set("damping", 0.1)  # tunable: fine in step mode
        inst.step(0.01)
    finally:
        inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_two_instances_do_not_disturb_each_other(toy, version):
    a, b = Instance(fmu_path(toy, version), name="a"), Instance(fmu_path(toy, version), name="b")
    try:
        a.initialize(values={"f": 1.0})
        b.initialize(values={"f": -5.0, "x0": 2.0})
        for _ in range(50):
            a.step(0.01)
            b.step(0.01)
        alone = Instance(fmu_path(toy, version), name="alone")
        alone.initialize(values={"f": 1.0})
        for _ in range(50):
            alone.step(0.01)
        assert np.array_equal(a.get("pos"), alone.get("pos"))
        assert b.get("pos")[0] != a.get("pos")[0]
        alone.free()
    finally:
        a.free()
        b.free()


# ---------------------------------------------------------------- API misuse, raw calls

class Raw:
    """Raw ctypes calls into the FMU binary: statuses are returned, never raised."""

    def __init__(self, fmu, version):
        self.inst = Instance(fmu)
        self.version = version
        self.dll = self.inst.raw.dll
        self.c = self.inst.raw.component
        self.vr = {name: vrs for name, (vrs, _) in self.inst.ports.items()}

    def call(self, name, *args):
        return getattr(self.dll, name)(*args)

    def messages(self):
        return [m for s, m in self.inst.log]

    def refs(self, *vrs):
        return (ctypes.c_uint32 * len(vrs))(*vrs)

    def doubles(self, *values):
        return (ctypes.c_double * max(1, len(values)))(*values)


def _misuse_cases_fmi2(r: Raw):
    vr_f, vr_pos = r.vr["f"][0], r.vr["pos"][0]
    v = r.doubles(0.0)
    c = r.c
    yield "doStep before initialization", lambda: r.call("fmi2DoStep", c, 0.0, 0.01, 1)
    yield "getReal before initialization", lambda: r.call("fmi2GetReal", c, r.refs(vr_pos), 1, v)
    yield "exitInitializationMode before enter", lambda: r.call("fmi2ExitInitializationMode", c)
    yield "terminate before initialization", lambda: r.call("fmi2Terminate", c)
    yield "set an output", lambda: r.call("fmi2SetReal", c, r.refs(vr_pos), 1, r.doubles(1.0))
    yield "unknown value reference", lambda: r.call("fmi2SetReal", c, r.refs(9999), 1, r.doubles(1.0))
    yield "NULL value references", lambda: r.call("fmi2SetReal", c, None, 1, r.doubles(1.0))
    yield "NULL values", lambda: r.call("fmi2SetReal", c, r.refs(vr_f), 1, None)
    yield "Integer variables that do not exist", lambda: r.call(
        "fmi2GetInteger", c, r.refs(vr_f), 1, (ctypes.c_int * 1)())
    yield "NULL instance", lambda: r.call("fmi2DoStep", None, 0.0, 0.01, 1)
    yield "GetFMUstate with NULL pointer", lambda: r.call("fmi2GetFMUstate", c, None)
    yield "SetFMUstate with NULL state", lambda: r.call("fmi2SetFMUstate", c, None)
    garbage = ctypes.create_string_buffer(b"\x01" * 200, 200)
    yield "deserialize garbage", lambda: r.call("fmi2DeSerializeFMUstate", c, garbage, 200,
                                                ctypes.byref(ctypes.c_void_p()))
    # now initialize properly and misuse in step mode
    assert r.call("fmi2SetupExperiment", c, 0, 0.0, 0.0, 1, 1.0) == 0
    assert r.call("fmi2EnterInitializationMode", c) == 0
    yield "enterInitializationMode twice", lambda: r.call("fmi2EnterInitializationMode", c)
    yield "setupExperiment in initialization mode", lambda: r.call("fmi2SetupExperiment", c, 0, 0.0, 0.0, 0, 0.0)
    assert r.call("fmi2ExitInitializationMode", c) == 0
    yield "doStep at the wrong time", lambda: r.call("fmi2DoStep", c, 0.5, 0.01, 1)
    yield "doStep with a negative step", lambda: r.call("fmi2DoStep", c, 0.0, -0.01, 1)
    yield "doStep past the stop time", lambda: r.call("fmi2DoStep", c, 0.0, 2.0, 1)
    yield "set a fixed parameter in step mode", lambda: r.call(
        "fmi2SetReal", c, r.refs(r.vr["mass"][0]), 1, r.doubles(2.0))
    yield "input derivatives (not supported)", lambda: r.call(
        "fmi2SetRealInputDerivatives", c, r.refs(vr_f), 1, (ctypes.c_int * 1)(1), r.doubles(1.0))
    yield "cancelStep (synchronous FMU)", lambda: r.call("fmi2CancelStep", c)
    yield "getStatus (never pending)", lambda: r.call("fmi2GetStatus", c, 0, ctypes.byref(ctypes.c_int()))
    assert r.call("fmi2Terminate", c) == 0
    yield "doStep after terminate", lambda: r.call("fmi2DoStep", c, 0.0, 0.01, 1)
    yield "setReal after terminate", lambda: r.call("fmi2SetReal", c, r.refs(vr_f), 1, r.doubles(1.0))


def _misuse_cases_fmi3(r: Raw):
    vr_f, vr_pos = r.vr["f"][0], r.vr["pos"][0]
    v = r.doubles(0.0)
    c = r.c
    flags = [ctypes.c_bool() for _ in range(3)]
    last = ctypes.c_double()
    out = [ctypes.byref(f) for f in flags] + [ctypes.byref(last)]
    yield "doStep before initialization", lambda: r.call("fmi3DoStep", c, 0.0, 0.01, True, *out)
    yield "getFloat64 before initialization", lambda: r.call("fmi3GetFloat64", c, r.refs(vr_pos), 1, v, 1)
    yield "exitInitializationMode before enter", lambda: r.call("fmi3ExitInitializationMode", c)
    yield "set an output", lambda: r.call("fmi3SetFloat64", c, r.refs(vr_pos), 1, r.doubles(1.0), 1)
    yield "set time", lambda: r.call("fmi3SetFloat64", c, r.refs(0), 1, r.doubles(1.0), 1)
    yield "unknown value reference", lambda: r.call("fmi3SetFloat64", c, r.refs(9999), 1, r.doubles(1.0), 1)
    yield "nValues too small", lambda: r.call("fmi3SetFloat64", c, r.refs(vr_f, vr_f), 2, r.doubles(1.0), 1)
    yield "NULL values", lambda: r.call("fmi3SetFloat64", c, r.refs(vr_f), 1, None, 1)
    yield "Int32 variables that do not exist", lambda: r.call(
        "fmi3GetInt32", c, r.refs(vr_f), 1, (ctypes.c_int32 * 1)(), 1)
    yield "NULL instance", lambda: r.call("fmi3Terminate", None)
    yield "enterStepMode outside event mode", lambda: r.call("fmi3EnterStepMode", c)
    yield "configuration mode (no structural parameters)", lambda: r.call("fmi3EnterConfigurationMode", c)
    yield "model-exchange function", lambda: r.call("fmi3SetTime", c, 1.0)
    yield "GetFMUState with NULL pointer", lambda: r.call("fmi3GetFMUState", c, None)
    garbage = ctypes.create_string_buffer(b"\x01" * 200, 200)
    garbage = ctypes.cast(garbage, ctypes.POINTER(ctypes.c_uint8))
    yield "deserialize garbage", lambda: r.call("fmi3DeserializeFMUState", c, garbage, 200,
                                                ctypes.byref(ctypes.c_void_p()))
    assert r.call("fmi3EnterInitializationMode", c, False, 0.0, 0.0, True, 1.0) == 0
    yield "enterInitializationMode twice", lambda: r.call("fmi3EnterInitializationMode", c, False, 0.0, 0.0,
                                                          False, 0.0)
    assert r.call("fmi3ExitInitializationMode", c) == 0
    yield "doStep at the wrong time", lambda: r.call("fmi3DoStep", c, 0.5, 0.01, True, *out)
    yield "doStep with zero step", lambda: r.call("fmi3DoStep", c, 0.0, 0.0, True, *out)
    yield "doStep with NULL output pointers", lambda: r.call("fmi3DoStep", c, 0.0, 0.01, True, None, None, None,
                                                             None)
    yield "enterEventMode without eventModeUsed", lambda: r.call("fmi3EnterEventMode", c)
    yield "set a fixed parameter in step mode", lambda: r.call(
        "fmi3SetFloat64", c, r.refs(r.vr["mass"][0]), 1, r.doubles(2.0), 1)
    yield "output derivatives (not supported)", lambda: r.call(
        "fmi3GetOutputDerivatives", c, r.refs(vr_pos), 1, (ctypes.c_int32 * 1)(1), v, 1)
    assert r.call("fmi3Terminate", c) == 0
    yield "doStep after terminate", lambda: r.call("fmi3DoStep", c, 0.0, 0.01, True, *out)


@pytest.mark.parametrize("version", [2, 3])
def test_api_misuse_matrix(toy, version):
    """Every illegal call returns an error with a log message; the process survives; free works."""
    r = Raw(fmu_path(toy, version), version)
    cases = _misuse_cases_fmi2(r) if version == 2 else _misuse_cases_fmi3(r)
    count = 0
    for label, call in cases:
        seen = len(r.inst.log)
        status = call()
        assert status == ERROR, f"{label}: status {status}"
        if "NULL instance" not in label:
            assert len(r.inst.log) > seen, f"{label}: no log message"
        count += 1
    assert count >= 20
    r.inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_instantiate_refuses_wrong_token_and_kind(toy, version):
    inst = Instance(fmu_path(toy, version))
    dll = inst.raw.dll
    if version == 2:
        from fmpy.fmi2 import fmi2CoSimulation, fmi2ModelExchange

        assert not dll.fmi2Instantiate(b"x", fmi2CoSimulation, b"{wrong}", None, ctypes.byref(inst.slave._callbacks),
                                       0, 0)
        assert "does not match" in inst.last_error
        assert not dll.fmi2Instantiate(b"x", fmi2ModelExchange, inst.md.guid.encode(), None,
                                       ctypes.byref(inst.slave._callbacks), 0, 0)
        assert "co-simulation FMU only" in inst.last_error
        dll.fmi2FreeInstance(None)  # allowed, a no-op
    else:
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback

        log = inst.raw.logMessage
        assert not dll.fmi3InstantiateCoSimulation(b"x", b"{wrong}", None, False, False, False, False, None, 0,
                                                   None, log, fmi3IntermediateUpdateCallback())
        assert "does not match" in inst.last_error
        assert not dll.fmi3InstantiateModelExchange(b"x", inst.md.guid.encode(), None, False, False, None, log)
        assert "co-simulation FMU only" in inst.last_error
        dll.fmi3FreeInstance(None)
    inst.free()


def test_fmi3_event_mode_round_trip(toy):
    """With eventModeUsed the FMU enters Event Mode after initialization and steps after EnterStepMode."""
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(str(toy.fmi3))
    unzip = fmpy.extract(str(toy.fmi3))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="toy", instanceName="ev")
    fmu.instantiate(eventModeUsed=True)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.updateDiscreteStates()
    fmu.enterStepMode()
    fmu.doStep(0.0, 0.01)
    fmu.enterEventMode()
    fmu.enterStepMode()
    fmu.doStep(0.01, 0.01)
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
