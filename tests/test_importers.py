"""Every FMU cosot ships, run alone in importers other than FMPy, gives FMPy's outputs to 1e-9 (issue 18).

FMI 2.0: libcosim (libcosimpy), fmi-sim (the pure-Rust importer, `cargo install`ed by `make fmi-sim`), cosot's own
master and, where the ``ecospy`` wheel is installed, Ecos. FMI 3.0: FMPy and cosot's own master run every FMU;
libcosim and fmi-sim cannot and Ecos reads none of the arrays (every port but a few scalars): each of their
tests asserts the exact reason, so that it fails the day the importer changes (README "Other importers"
keeps the table).

Each run: one FMU alone, default parameters, STEPS communication steps of the FMU's default step size from
t = 0 (2 s at 5 ms: the robot's 400 steps are 2,000 MuJoCo steps), inputs unconnected at their start
values (case ``start``), and, for the entities whose outputs stay (nearly) still then, once more with
constant inputs set before initialization (case ``driven``, the values in DRIVEN), which every importer sets the
same way (FMPy ``start_values``, libcosim ``real_initial_value``, fmi-sim ``--init-values``, Ecos a
parameter set, cosot a ``[components.parameters]`` table).

What time each importer stamps a sample with, and whether it samples before or after a step:

* FMPy (``simulate_fmu``, the reference): one sample after exitInitializationMode at the start time, then
  one after each doStep, stamped with the step's end ``start + (n + 1) * h``. Row k: after k steps, k·h.
* libcosim: integer nanosecond time points; the time-series observer records step number 0 after
  initialization at 0 ns and step number k after the k-th step at k·h_ns. Row k is step number k (the
  test asserts the step numbers 0..N and the time points k·h_ns before comparing).
* fmi-sim: at ``t_k = start + k * h`` it records, then sets inputs and calls doStep(t_k, h): the row at
  t_k holds what the step that ended at t_k left (after initialization for k = 0), and it stops after the
  row at t_N = stop. Row k is FMPy's row k, and the time columns are the same doubles (the same formula).
* cosot's master: a row after initialization at the start time, then one after every macro step, at
  start + k·h.
* Ecos: ``init()`` then values at 0; ``step()`` returns the time after the step, which Ecos accumulates
  (t += h: 2e-14 from k·h after 400 steps). Row k: after k steps; times compared to FMPy's at 1e-12 s.

Tolerance: |other - fmpy| <= 1e-9 + 1e-9·|fmpy| at every sample (``assert_allclose(rtol=1e-9,
atol=1e-9)``). Every importer calls the same binary with the same inputs, parameters and step; what
differs is only the doubles each passes to doStep: the communication point (libcosim ns / 1e9, Ecos a
running sum, the others start + k·h) and the step (FMPy passes the difference of two such points, h to a
few ulps; the others h itself). These reach the outputs through the kernels that read the time or
integrate over the step, at rounding level: at most 2e-12 here (the driven SoT, which integrates joint
velocities over 400 steps; 4e-13 the driven pattern generator, 2e-15 the human), 500 times below the
tolerance. The relative part covers the large outputs (wrenches of hundreds of N), the absolute part
outputs at or near 0. A master that skips, repeats or misaligns a step, or sets an input differently, is
off by one step's change of a moving output, which ``test_a_one_sample_shift_is_seen`` checks is above the
tolerance for every entity that moves.
"""

from __future__ import annotations

import csv
import functools
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest

from cosot.fmus import entities
from cosot.fmus.build import build

NAMES = sorted(entities.ENTITIES)
STEPS = 400
RTOL = ATOL = 1e-9
FMI_SIM_VERSION = "0.7.0"  # the Makefile's FMI_SIM_VERSION

# constant inputs (FMI 2.0 names, 1-based elements) for the entities whose outputs do not move with their
# inputs at the start values; set before initialization, never changed
DRIVEN = {
    "admittance": {"wrench[1]": 20.0, "wrench[2]": -10.0, "wrench[3]": 5.0, "wrench[4]": 2.0, "wrench[5]": -1.0,
                   "wrench[6]": 0.5},
    "coupling": {"leader_pose[1]": 0.1, "leader_pose[2]": -0.05, "leader_pose[3]": 0.02, "leader_pose[4]": 1.0,
                 "leader_twist[1]": 0.2, "follower_displacement[2]": 0.01},
    "footsteps": {"hand_pose[1]": 0.5, "hand_pose[2]": -0.3, "hand_pose[3]": 1.0, "left_foot[2]": 0.1,
                  "right_foot[2]": -0.1, "step_begin": 1.0},
    "pg": {"next_footprint[1]": 0.2, "next_footprint[2]": -0.19, "step_request": 1.0},
    "sot": {"com_ref[1]": 0.0068361},  # 1 cm ahead of the standing CoM: the joints move
    "stabilizer": {"com_ref[3]": 0.87, "zmp_ref[1]": 0.01, "zmp[1]": 0.03, "zmp[2]": -0.01, "left_foot_ref[2]": 0.1,
                   "right_foot_ref[2]": -0.1, "left_foot_wrench[3]": 500.0, "right_foot_wrench[3]": 380.0},
}
CASES = [(name, "start") for name in NAMES] + [(name, "driven") for name in NAMES if name in DRIVEN]
# entities whose outputs are algebraic in their inputs: constant under constant inputs, whatever the master
ALGEBRAIC = {"coupling", "footsteps"}
# entities with a state, whose outputs move in one of their cases
MOVING = {"admittance", "human", "pg", "robot", "sot", "stabilizer"}


def _ids(case):
    return f"{case[0]}-{case[1]}"


@functools.cache
def _built(name: str):
    return build(entities.spec(name))  # a no-op when fmus/build is up to date


def _fmu(name: str, version: int) -> Path:
    return Path(getattr(_built(name), f"fmi{version}"))


def _inputs(case) -> dict[str, float]:
    name, kind = case
    return DRIVEN[name] if kind == "driven" else {}


@dataclass
class Run:
    """One importer's samples: ``time`` [s] (N+1,) and one (N+1,) array per scalar output, named as in FMI 2.0
    (``port[i]``, 1-based, for FMI 3.0 arrays too)."""

    time: np.ndarray
    values: dict[str, np.ndarray]


def _experiment(path: Path) -> tuple[fmpy.model_description.ModelDescription, float, float]:
    md = fmpy.read_model_description(str(path))
    h = float(md.defaultExperiment.stepSize)
    return md, h, STEPS * h


def _scalar_outputs(md) -> list[tuple[str, object, int | None]]:
    """(FMI 2.0 name, variable, element index or None) of every scalar output, arrays flattened."""
    out = []
    for v in md.modelVariables:
        if v.causality != "output":
            continue
        if v.dimensions:
            out += [(f"{v.name}[{i + 1}]", v, i) for i in range(int(np.prod(v.shape)))]
        else:
            out.append((v.name, v, None))
    return out


def _fmi3_starts(md, inputs: dict[str, float]) -> dict[str, object]:
    """FMI 2.0 element names -> FMI 3.0 start values (whole arrays, the other elements at their start)."""
    starts: dict[str, object] = {}
    by_name = {v.name: v for v in md.modelVariables}
    for key, value in inputs.items():
        m = re.fullmatch(r"(\w+)\[(\d+)\]", key)
        if m is None:
            starts[key] = value
            continue
        base, i = m.group(1), int(m.group(2)) - 1
        if base not in starts:
            starts[base] = [float(x) for x in by_name[base].start.split()]
        starts[base][i] = value
    return starts


def run_fmpy(path: Path, inputs: dict[str, float]) -> Run:
    md, h, stop = _experiment(path)
    start = inputs if md.fmiVersion == "2.0" else _fmi3_starts(md, inputs)
    res = fmpy.simulate_fmu(str(path), start_time=0.0, stop_time=stop, step_size=h, output_interval=h,
                            start_values=start)
    values = {}
    for name, v, i in _scalar_outputs(md):
        column = np.asarray(res[v.name], float)
        values[name] = column if i is None else column.reshape(len(res), -1)[:, i]
    return Run(np.asarray(res["time"], float), values)


def run_libcosim(path: Path, inputs: dict[str, float]) -> Run:
    from libcosimpy.CosimEnums import CosimErrorCode, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    md, h, _ = _experiment(path)
    h_ns = round(h * 1e9)
    assert h_ns == h * 1e9, "libcosim steps in whole nanoseconds"
    execution = CosimExecution.from_step_size(h_ns)
    slave = CosimLocalSlave(fmu_path=str(path), instance_name=md.modelName)
    index = execution.add_local_slave(slave)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    for name, value in inputs.items():
        assert execution.real_initial_value(index, refs[name], value)
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    outputs = [(name, v.valueReference) for name, v, _ in _scalar_outputs(md)]
    for _, vr in outputs:
        observer.start_time_series(index, vr, CosimVariableType.REAL)
    assert execution.step(STEPS)
    status = execution.status()
    assert CosimErrorCode(status.error_code) == CosimErrorCode.SUCCESS and status.current_time == STEPS * h_ns
    values, time = {}, None
    for name, vr in outputs:
        # libcosimpy 0.0.6 trims its result by the number of zero step numbers, which counts step 0 itself:
        # step 0 alone from a 2-sample read, steps 1..N from step 1 on
        t0, s0, v0 = observer.time_series_real_samples(index, vr, from_step=0, sample_count=2)
        t, s, v = observer.time_series_real_samples(index, vr, from_step=1, sample_count=STEPS)
        steps, times = np.array(s0[:1] + s), np.array(t0[:1] + t)
        np.testing.assert_array_equal(steps, np.arange(STEPS + 1))
        np.testing.assert_array_equal(times, np.arange(STEPS + 1) * h_ns)
        values[name] = np.array(v0[:1] + v, float)
        time = times / 1e9
    return Run(time, values)


def fmi_sim_binary() -> str:
    """fmi-sim where `make fmi-sim` puts it (cargo's bin folder), or $COSOT_FMI_SIM, or on PATH."""
    cargo_home = Path(os.environ.get("CARGO_HOME", Path.home() / ".cargo"))
    for candidate in (os.environ.get("COSOT_FMI_SIM"), shutil.which("fmi-sim"), cargo_home / "bin" / "fmi-sim"):
        if candidate and Path(candidate).is_file():
            return str(candidate)
    pytest.fail("fmi-sim is not installed: `make fmi-sim` (cargo install fmi-sim --version "
                f"{FMI_SIM_VERSION} --locked)")


def _fmi_sim(path: Path, out: Path, inputs: dict[str, float]) -> subprocess.CompletedProcess:
    _, h, stop = _experiment(path)
    args = [fmi_sim_binary(), "--model", str(path), "-o", str(out), "co-simulation", "--output-interval", repr(h),
            "-s", "0.0", "-f", repr(stop)]
    for name, value in inputs.items():
        args += ["--init-values", f"{name}={value!r}"]
    # RUST_LOG=error: fmi-sim's own errors and the FMU's error messages on stderr; no Rust backtraces
    env = {**os.environ, "RUST_LOG": "error", "RUST_BACKTRACE": "0"}
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)


def run_fmi_sim(path: Path, out: Path, inputs: dict[str, float]) -> Run:
    done = _fmi_sim(path, out, inputs)
    assert done.returncode == 0, done.stderr
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], float)
    assert header[0] == "time"
    return Run(data[:, 0], {name: data[:, j] for j, name in enumerate(header) if j})


def run_cosot(path: Path, folder: Path, inputs: dict[str, float]) -> Run:
    from cosot.orchestrator.api import load_system

    md, h, stop = _experiment(path)
    params = "".join(f'"{k}" = {v!r}\n' for k, v in inputs.items())
    config = folder / "one.toml"
    config.write_text(f'[system]\nstop_time = {stop!r}\nstep = {h!r}\n[[components]]\nname = "m"\n'
                      f'fmu = "{path}"\n[components.parameters]\n{params}[record]\nrerun = false\n')
    result = load_system(config).run()
    assert result.status == "ok", result.error
    return Run(np.asarray(result.time, float),
               {name: np.asarray(result[f"m.{name}"], float) for name, _, _ in _scalar_outputs(md)})


def run_ecos(path: Path, inputs: dict[str, float], outputs: list[str], on_init=None) -> Run:
    from ecospy import EcosSimulation, EcosSimulationStructure

    _, h, _ = _experiment(path)
    structure = EcosSimulationStructure()
    structure.add_model("m", str(path))
    if inputs:
        structure.add_parameter_set("inputs", {f"m::{k}": v for k, v in inputs.items()})
    times, rows = [], []
    with EcosSimulation(structure=structure, step_size=h) as sim:
        assert sim.init(parameter_set="inputs" if inputs else None)
        if on_init is not None:
            on_init(sim)
        times.append(sim.get_time())
        rows.append([sim.get_real(f"m::{o}") for o in outputs])
        for _ in range(STEPS):
            times.append(sim.step())
            rows.append([sim.get_real(f"m::{o}") for o in outputs])
        sim.terminate()
    data = np.array(rows, float).reshape(len(rows), len(outputs))
    return Run(np.array(times), {o: data[:, j] for j, o in enumerate(outputs)})


@pytest.fixture(scope="module")
def reference():
    """FMPy's run of (name, version, case), once per module."""
    cache: dict = {}

    def get(case, version: int = 2) -> Run:
        key = (*case, version)
        if key not in cache:
            cache[key] = run_fmpy(_fmu(case[0], version), _inputs(case))
        return cache[key]

    return get


def assert_same(run: Run, ref: Run, tool: str, time_atol: float = 0.0, names: list[str] | None = None) -> None:
    assert len(run.time) == len(ref.time) == STEPS + 1, (tool, len(run.time))
    np.testing.assert_allclose(run.time, ref.time, rtol=0, atol=time_atol, err_msg=f"{tool}: time")
    names = list(ref.values) if names is None else names
    assert set(names) <= set(run.values), (tool, sorted(set(names) - set(run.values))[:5])
    for name in names:
        np.testing.assert_allclose(run.values[name], ref.values[name], rtol=RTOL, atol=ATOL,
                                   err_msg=f"{tool}: {name}")


# ------------------------------------------------------------------------------------------------ FMI 2.0


@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_fmi2_libcosim_gives_fmpys_outputs(reference, case):
    assert_same(run_libcosim(_fmu(case[0], 2), _inputs(case)), reference(case), "libcosim", time_atol=1e-12)


@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_fmi2_fmi_sim_gives_fmpys_outputs(reference, tmp_path, case):
    run = run_fmi_sim(_fmu(case[0], 2), tmp_path / "out.csv", _inputs(case))
    ref = reference(case)
    assert set(run.values) == set(ref.values)
    assert_same(run, ref, "fmi-sim")  # the same time doubles: start + k * h in both


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_cosot_master_gives_fmpys_outputs(reference, tmp_path, case, version):
    assert_same(run_cosot(_fmu(case[0], version), tmp_path, _inputs(case)), reference(case, version), "cosot",
                time_atol=1e-12)


@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_fmi2_ecos_gives_fmpys_outputs(reference, case):
    pytest.importorskip("ecospy", reason="ecospy (pip) is not installed")
    ref = reference(case)
    run = run_ecos(_fmu(case[0], 2), _inputs(case), list(ref.values))
    assert_same(run, ref, "ecos", time_atol=1e-12)


def test_fmi_sim_is_the_pinned_version():
    # fmi-sim 0.7.0 answers --version on stderr, as an error, with exit status 1
    done = subprocess.run([fmi_sim_binary(), "--version"], capture_output=True, text=True,
                          env={**os.environ, "RUST_BACKTRACE": "0"})
    assert f"fmi-sim {FMI_SIM_VERSION}" in done.stdout + done.stderr


@pytest.mark.parametrize("name", sorted(MOVING & set(NAMES)))
def test_a_one_sample_shift_is_seen(reference, name):
    """The comparison can fail: in one of its cases, some output of each entity with state moves by more than
    the tolerance from one sample to the next, so a master one step early or late would not pass."""
    moves = []
    for case in [c for c in CASES if c[0] == name]:
        ref = reference(case)
        for column in ref.values.values():
            moves.append(np.max(np.abs(np.diff(column)) - (ATOL + RTOL * np.abs(column[1:]))))
    assert max(moves) > 0, name


@pytest.mark.parametrize("name", sorted(ALGEBRAIC & set(NAMES)))
def test_algebraic_entities_have_nonzero_outputs_when_driven(reference, name):
    """Their outputs cannot move under constant inputs; driven, some are non-zero, so the comparison is not
    between zeros."""
    ref = reference((name, "driven"))
    assert any(np.all(np.abs(c) > 1e-6) for c in ref.values.values()), name


# ------------------------------------------------------------------------------------------------ FMI 3.0

ARRAY_REASON = "fmi3GetFloat64: nValues (1) is smaller than the size of the variables requested."


def _annotation_children(path: Path) -> list[str]:
    """The tags of the elements inside the FMI 3.0 model description's <Annotation> elements."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return [child.tag for a in root.iter("Annotation") for child in a]


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmi_sim_cannot_run_cosots_fmus(reference, tmp_path, name):
    """fmi-sim 0.7.0 on FMI 3.0: an <Annotation> with elements inside (legal: xs:any) stops its XML reader
    (the robot's StepMultipleOf); otherwise it reads every Float64 output with nValues = 1, which the FMU
    refuses for an array (every cosot FMU has array outputs): fmi-sim ends with `Error: Error`. An FMU
    with neither runs, and must then give FMPy's outputs."""
    path = _fmu(name, 3)
    md = fmpy.read_model_description(str(path))
    done = _fmi_sim(path, tmp_path / "out.csv", {})
    children = _annotation_children(path)
    if children:
        assert done.returncode == 1
        assert f'Error: unexpected token in XML: "ElementStart {{ prefix: StrSpan(\\"\\" 0..0), local: StrSpan(\\"' \
               f'{children[0]}\\"' in done.stderr, done.stderr
    elif any(v.dimensions for v in md.modelVariables if v.causality == "output"):
        assert done.returncode == 1
        assert f"ERROR [fmu] {ARRAY_REASON}" in done.stderr, done.stderr
        assert done.stderr.rstrip().endswith("Error: Error"), done.stderr
    else:
        assert done.returncode == 0, done.stderr
        run = run_fmi_sim(path, tmp_path / "out.csv", {})
        assert_same(run, reference((name, "start"), 3), "fmi-sim")


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_libcosim_cannot_load_fmi3(name):
    """libcosim (0.0.6's) reads FMI 1.0 and 2.0 only: its local slave for an FMI 3.0 FMU is a NULL pointer
    with the error below (libcosimpy does not check it: adding that slave to an execution crashes)."""
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimSlave import CosimLocalSlave

    path = _fmu(name, 3)
    slave = CosimLocalSlave(fmu_path=str(path), instance_name=name)
    assert not slave.ptr()
    assert get_last_error_message() == f"Unsupported feature: Unsupported FMI version for FMU '{path}'"


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_ecos_reads_scalars_but_not_arrays(reference, capfd, name):
    """Ecos' partial FMI 3.0: it runs every FMU, but an array is one value to it: no element can be named, and
    after each step it asks fmi3GetFloat64 for one value per variable, which the FMU refuses (logged; Ecos
    ignores the status and hands back 0.0, or, where the values of a batch of variables fit, an array's
    elements in the places of the next variables). Every FMU here has arrays, so Ecos gives FMPy's scalars at
    the start (read before the first step) and 0.0 after it, which is FMPy's value only where that is 0 (not
    the wbc's torque_scale, 1.0)."""
    pytest.importorskip("ecospy", reason="ecospy (pip) is not installed")
    from ecospy import EcosLib

    ref = reference((name, "start"), 3)
    md = fmpy.read_model_description(str(_fmu(name, 3)))
    scalars = [v.name for v in md.modelVariables if v.causality == "output" and not v.dimensions]
    arrays = [v.name for v in md.modelVariables if v.causality == "output" and v.dimensions]
    unnamed = []

    def probe(sim):
        for a in arrays:
            with pytest.raises(Exception) as err:
                sim.get_real(f"m::{a}[1]")
            unnamed.append(str(err.value) == f"No real property m::{a}[1] found!")
        for a in arrays:
            sim.get_real(f"m::{a}")  # one value, of an array

    EcosLib.set_log_level("debug")  # the FMU's error messages
    try:
        run = run_ecos(_fmu(name, 3), {}, scalars, on_init=probe)
    finally:
        EcosLib.set_log_level("warn")
    assert arrays
    np.testing.assert_allclose(run.time, ref.time, rtol=0, atol=1e-12)
    for s in scalars:
        got, want = run.values[s], ref.values[s]
        np.testing.assert_allclose(got[0], want[0], rtol=RTOL, atol=ATOL, err_msg=f"ecos: {s} at the start")
        assert np.all(np.isclose(got[1:], want[1:], rtol=RTOL, atol=ATOL) | (got[1:] == 0.0)), s
    assert unnamed == [True] * len(arrays)
    if arrays:
        captured = capfd.readouterr()
        assert re.search(r"\[m\] Error fmi3GetFloat64: nValues \(\d+\) is smaller than the size of the variables "
                         r"requested\.", captured.out + captured.err)
