"""SSP in and out: cosot's export run by cosot, FMPy and libcosim; hand-written OMSimulator/FMPy/SSP 2.0 files
read; bad files refused.

Two small FMUs are built inline (FMI 2.0 and 3.0): ``lag`` (two first-order lags
x' = (u + r - x) / tau, y = x) and ``gain`` (y = k u, total = k (u1 + u2)).
The system feeds them into each other element by element; ``lag.u[2]`` is
driven by its start value only. With x0 = 0 every connected output is 0 at
t = 0, which is what FMPy's master assumes (see test_fmpy_starts_inputs_at_zero).

Time alignment of the three runners on the same .ssp (h = 2^-6 s, exact in binary and in nanoseconds):

* cosot: row 0 is t0 after initialization (the initial outputs), row k the outputs at t0 + k h;
* FMPy's ``simulate_ssp``: row k is stamped t0 + k h but holds the outputs after the step from there, at
  t0 + (k + 1) h, so FMPy row k is cosot row k + 1 (it has no row for t0); it starts every connector at 0.0;
* libcosim: the last-value observer read after the k-th ``execution.step()`` holds the outputs at t0 + k h
  (``status().current_time`` in integer nanoseconds): cosot row k, for k >= 1.

FMPy and libcosim both step Jacobi-style (every component from the same communication point, then the
exchange), so they are compared against cosot's Jacobi run.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from lxml import etree
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter as FmpyParameter
from fmpy.ssp.ssd import ParameterSet, read_ssd, read_ssv

from cosot.fmus.build import build
from cosot.models.entity import CasadiKernel, Entity, Parameter, Port
from cosot.orchestrator import cli
from cosot.orchestrator.api import load_system, read_system
from cosot.orchestrator.ssp import read_ssp, write_ssp
from cosot.orchestrator.system import ConfigError

H = 2.0 ** -6  # [s]; a power of two, so FMPy's `time += step` lands exactly on cosot's t0 + n h
STOP = 1.0
OUTPUTS = ("lag.y[1]", "lag.y[2]", "gain.y[1]", "gain.total")
CONNECTIONS = {("lag.y[1]", "gain.u[2]"), ("lag.y[2]", "gain.u[1]"), ("gain.y[1]", "lag.u[1]"),
               ("gain.total", "lag.r")}
PARAMETERS = {"lag": {"tau": 0.25, "u[2]": 1.0}, "gain": {"k": 0.3}}


def lag_spec() -> Entity:
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 3), ca.SX.sym("p", 3)  # u = (u[1], u[2], r); p = (tau, x0)
    init = ca.Function("init", [p], [p[1:3]])
    step = ca.Function("step", [t, h, x, u, p], [x + h * (u[0:2] + u[2] - x) / p[0]])  # explicit Euler
    output = ca.Function("output", [t, x, u, p], [x])
    return Entity(name="lag", description="two first-order lags", inputs=(Port("u", 2), Port("r", 1)),
                      outputs=(Port("y", 2),),
                      parameters=(Parameter("tau", 1, "s", start=0.2, min=1e-6), Parameter("x0", 2)),
                      kernel=CasadiKernel(init, step, output), default_step=H, default_stop=STOP)


def gain_spec() -> Entity:
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, u, p = ca.SX.sym("x", 0), ca.SX.sym("u", 2), ca.SX.sym("p", 1)
    none = ca.SX(0, 1)
    output = ca.vertcat(p[0] * u, p[0] * (u[0] + u[1]))
    return Entity(name="gain", description="a gain and the gained sum", inputs=(Port("u", 2),),
                      outputs=(Port("y", 2), Port("total", 1)), parameters=(Parameter("k", 1, "", start=1.0),),
                      kernel=CasadiKernel(ca.Function("init", [p], [none]),
                                          ca.Function("step", [t, h, x, u, p], [none]),
                                          ca.Function("output", [t, x, u, p], [output])),
                      default_step=H, default_stop=STOP)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("build")
    return {s.name: build(s, root=root) for s in (lag_spec(), gain_spec())}


@pytest.fixture(scope="module")
def fmus(built) -> dict[str, Path]:
    return {name: b.fmi2 for name, b in built.items()}


@pytest.fixture(scope="module")
def fmus3(built) -> dict[str, Path]:
    return {name: b.fmi3 for name, b in built.items()}


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    """Packages are extracted under the test's own folder, not the user's cache."""
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))


def write_toml(folder: Path, fmus: dict[str, Path], lag_extra: str = "", tail: str = "") -> Path:
    path = folder / "lag_gain.toml"
    path.write_text(f"""
[system]
name = "lag_gain"
stop_time = {STOP}
step = {H}
master = "jacobi"

[[components]]
name = "lag"
fmu = "{fmus['lag']}"
parameters = {{ tau = 0.25, "u[2]" = 1.0{lag_extra} }}

[[components]]
name = "gain"
fmu = "{fmus['gain']}"
parameters = {{ k = 0.3 }}

[[connections]]
from = "lag.y[1]"
to = "gain.u[2]"

[[connections]]
from = "lag.y[2]"
to = "gain.u[1]"

[[connections]]
from = "gain.y[1]"
to = "lag.u[1]"

[[connections]]
from = "gain.total"
to = "lag.r"
{tail}""")
    return path


def bound_parameters(ssp: Path) -> ParameterSet:
    """FMPy applies only the parameter_set it is given, named 'component.variable': gather the SSD's bindings."""
    pset = ParameterSet(name="bindings")
    ssd = read_ssd(str(ssp))
    for holder in [ssd.system, *ssd.system.elements]:
        scope = "" if holder is ssd.system else holder.name + "."
        for binding in holder.parameterBindings:
            for values in binding.parameterValues:
                for p in values.parameters:
                    pset.parameters.append(FmpyParameter(name=scope + (binding.prefix or "") + p.name,
                                                         type=p.type, value=p.value))
    return pset


def same_system(a, b) -> None:
    assert [c.name for c in a.components] == [c.name for c in b.components]
    for ca_, cb in zip(a.components, b.components):
        assert ca_.parameters == cb.parameters, ca_.name
        assert Path(ca_.fmu).read_bytes() == Path(cb.fmu).read_bytes()
    assert {(str(c.source), str(c.target)) for c in a.connections} == \
        {(str(c.source), str(c.target)) for c in b.connections}
    assert (a.start_time, a.stop_time) == (b.start_time, b.stop_time)


# ---------------------------------------------------------------------- the other runners


def run_fmpy(ssp: Path, stop_time: float, step: float):
    """FMPy's SSP runner as a user runs cosot's export: the values from resources/parameters.ssv (FMPy applies
    only the parameter_set it is given) and the step and stop time (it reads neither from the SSD)."""
    return simulate_ssp(str(ssp), stop_time=stop_time, step_size=step,
                        parameter_set=read_ssv(str(ssp), resource="resources/parameters.ssv"))


def run_libcosim(ssp: Path, stop_time: float, signals: list[str]):
    """libcosim's run of an .ssp, its step from the SSD's com.opensimulationplatform annotation: the times
    [s] and, per signal 'component.variable', the value after each step (see the module docstring)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    slaves = {s.name.decode(): s.index for s in execution.slave_infos()}
    wanted: dict[str, list[tuple[str, int]]] = {}
    for signal in signals:
        comp, variable = signal.split(".", 1)
        if comp not in wanted:
            wanted[comp] = []
            refs = {v.name.decode(): v.reference for v in execution.slave_variables(slaves[comp])}
        wanted[comp].append((signal, refs[variable]))
    stop_ns = round(stop_time * 1e9)
    times: list[int] = []
    values: dict[str, list[float]] = {signal: [] for signal in signals}
    while not times or times[-1] < stop_ns:
        assert execution.step(1)
        times.append(execution.status().current_time)
        for comp, items in wanted.items():
            for (signal, _), v in zip(items, observer.last_real_values(slaves[comp], [r for _, r in items])):
                values[signal].append(v)
    return np.array(times) / 1e9, {signal: np.array(v) for signal, v in values.items()}


def assert_same(theirs, ours: dict[str, np.ndarray], tolerance: float = 1e-9) -> None:
    """Every signal of ``ours`` within ``tolerance`` of its own scale (largest magnitude, at least 1)."""
    assert ours
    for signal, expected in ours.items():
        got = np.asarray(theirs[signal])
        assert got.shape == expected.shape, signal
        scale = max(1.0, float(np.max(np.abs(expected))))
        error = float(np.max(np.abs(got - expected))) / scale
        assert error <= tolerance, f"{signal}: {error:.3g} of its scale {scale:.3g}"


@pytest.fixture(scope="module")
def reference(fmus, tmp_path_factory):
    """The TOML system and its Jacobi run: what every SSP variant below must reproduce."""
    toml = write_toml(tmp_path_factory.mktemp("toml"), fmus)
    return read_system(toml), load_system(toml).run(master="jacobi")


# ---------------------------------------------------------------------- (a) export, run by cosot, FMPy, libcosim


def test_three_runners_agree_on_the_export(reference, tmp_path):
    system, ref = reference
    ssp = write_ssp(system, tmp_path / "lag_gain.ssp")
    back = read_ssp(ssp)
    same_system(back, system)
    assert (back.step, back.master, back.record.signals) == (H, "jacobi", ["*"])
    # FMPy's parameter set holds the SSD's bindings, named component.variable
    fmpy_set = read_ssv(str(ssp), resource="resources/parameters.ssv")
    assert [(p.name, float(p.value)) for p in fmpy_set.parameters] == \
        [(p.name, float(p.value)) for p in bound_parameters(ssp).parameters] == \
        [("lag.tau", 0.25), ("lag.u[2]", 1.0), ("gain.k", 0.3)]

    ours = load_system(ssp).run(master="jacobi")
    for name in OUTPUTS:
        np.testing.assert_array_equal(ours.traces[name], ref.traces[name])
    assert abs(ours.traces["lag.y[2]"][-1]) > 0.5  # the system moved
    theirs = run_fmpy(ssp, STOP, H)
    assert len(theirs) == len(ours.time) - 1 == round(STOP / H)
    np.testing.assert_array_equal(theirs["time"] + H, ours.time[1:])
    for name in OUTPUTS:
        assert np.max(np.abs(theirs[name] - ours.traces[name][1:])) <= 1e-12, name
    times, lc = run_libcosim(ssp, STOP, list(OUTPUTS))
    np.testing.assert_array_equal(times, ours.time[1:])
    for name in OUTPUTS:  # no FMU here reads the time: libcosim's run is bit-identical
        np.testing.assert_array_equal(lc[name], ours.traces[name][1:], err_msg=name)


def test_fmpy_starts_inputs_at_zero(fmus, tmp_path):
    """FMPy sets every input connector to 0.0 before the first step; cosot and libcosim give the inputs the
    initial outputs during initialization."""
    system = read_system(write_toml(tmp_path, fmus, lag_extra=", x0 = [0.5, 0.0]"))
    ssp = write_ssp(system, tmp_path / "x0.ssp")
    ours = load_system(ssp).run(master="jacobi")
    theirs = run_fmpy(ssp, STOP, H)
    assert ours.traces["gain.total"][1] == pytest.approx(0.3 * 0.5)  # gain saw lag.y(0) = (0.5, 0)
    assert theirs["gain.total"][0] == 0.0  # gain saw the connectors' initial 0.0
    assert theirs["lag.y[1]"][0] != ours.traces["lag.y[1]"][1]
    _, lc = run_libcosim(ssp, STOP, list(OUTPUTS))
    for name in OUTPUTS:
        np.testing.assert_array_equal(lc[name], ours.traces[name][1:], err_msg=name)


def test_multi_rate_in_libcosim_and_fmpy(fmus, tmp_path):
    """A component step (gain at 2 h) goes to libcosim as its StepSizeHint, which it honours, but libcosim makes a
    slow component's outputs visible at the end of its step, where cosot gives them from the macro step that
    takes it (README, "Multi-rate"): gain's first result is cosot's at t = 3 h, libcosim's at 4 h."""
    toml = write_toml(tmp_path, fmus)
    toml.write_text(toml.read_text().replace('name = "gain"\n', f'name = "gain"\nstep = {2 * H}\n'))
    ssp = write_ssp(read_system(toml), tmp_path / "multi.ssp")
    assert read_ssp(ssp).components[1].step == 2 * H
    ssd = _member(ssp, "SystemStructure.ssd").decode()
    assert f'<osp:StepSizeHint value="{2 * H!r}"/>' in ssd
    ours = load_system(ssp).run(master="jacobi")
    _, lc = run_libcosim(ssp, STOP, list(OUTPUTS))
    first = ours.traces["gain.y[1]"][3]
    assert first != 0.0
    np.testing.assert_array_equal(ours.traces["gain.y[1]"][1:6], [0.0, 0.0, first, first, ours.traces["gain.y[1]"][5]])
    np.testing.assert_array_equal(lc["gain.y[1]"][:4], [0.0, 0.0, 0.0, first])
    assert lc["gain.y[1]"][4] == first  # held over libcosim's next macro step too: its step is 2 h
    assert np.max(np.abs(lc["lag.y[2]"] - ours.traces["lag.y[2]"][1:])) > 0.01
    # FMPy reads no step from the SSD: it steps gain every step_size, as if it had no step of its own
    (tmp_path / "one").mkdir()
    single = write_ssp(read_system(write_toml(tmp_path / "one", fmus)), tmp_path / "one.ssp")
    multi, one = run_fmpy(ssp, STOP, H), run_fmpy(single, STOP, H)
    for name in OUTPUTS:
        np.testing.assert_array_equal(multi[name], one[name])


def test_unconnected_inputs_have_no_connector(reference, tmp_path):
    """lag.u[2] is set by its binding only. FMPy would set an input connector at every step, to 0.0 when
    nothing drives it: with one (hand-added here), FMPy loses the bound 1.0 and the lags never rise."""
    system, _ = reference
    ssp = write_ssp(system, tmp_path / "lag_gain.ssp")
    ssd = _member(ssp, "SystemStructure.ssd").decode()
    lag = etree.fromstring(ssd.encode()).find(f"{{{SSD_NS}}}System/{{{SSD_NS}}}Elements/*[@name='lag']")
    assert [c.get("name") for c in lag.iter(f"{{{SSD_NS}}}Connector")] == ["y[1]", "y[2]", "u[1]", "r"]
    assert [p.get("name") for p in lag.iter(f"{{{SSV_NS}}}Parameter")] == ["tau", "u[2]"]
    added = ssd.replace('<ssd:Connector name="r" kind="input">',
                        '<ssd:Connector name="u[2]" kind="input"><ssc:Real/></ssd:Connector>'
                        '<ssd:Connector name="r" kind="input">', 1)
    edited = _repack(ssp, tmp_path / "with_connector.ssp", added)
    assert run_fmpy(ssp, STOP, H)["lag.y[2]"][-1] > 0.5
    assert abs(run_fmpy(edited, STOP, H)["lag.y[2]"][-1]) < 1e-12


SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


def _member(path: Path, name: str) -> bytes:
    with zipfile.ZipFile(path) as z:
        return z.read(name)


def _repack(ssp: Path, out: Path, ssd: str) -> Path:
    with zipfile.ZipFile(ssp) as z, zipfile.ZipFile(out, "w") as w:
        for info in z.infolist():
            w.writestr(info, ssd if info.filename == "SystemStructure.ssd" else z.read(info))
    return out


EVENTS = """
[[events]]
name = "switch"
when = "lag.y[2] > 0.2"
unplug = ["gain.total -> lag.r"]
plug = [{ from = "gain.y[2]", to = "lag.r" }]
set = { "gain.k" = 0.1, "lag.u[2]" = 0.5 }

[[events]]
name = "late"
when = "time >= 0.75"
once = false
set = { "lag.x0" = [1, 2], "lag.tau" = 0.5 }
"""


def test_fmi3_components_and_events_round_trip(fmus3, tmp_path):
    """FMI 3.0 components (arrays: connectors y[1], y[2]) and events export; cosot runs the .ssp like the TOML."""
    toml = write_toml(tmp_path, fmus3, tail=EVENTS)
    system = read_system(toml)
    ssp = write_ssp(system, tmp_path / "events.ssp")
    back = read_ssp(ssp)
    same_system(back, system)
    assert [(e.name, e.when, e.once, e.set) for e in back.events] == [
        ("switch", "lag.y[2] > 0.2", True, {"gain.k": 0.1, "lag.u[2]": 0.5}),
        ("late", "time >= 0.75", False, {"lag.x0": [1.0, 2.0], "lag.tau": 0.5})]
    assert [str(c) for c in back.events[0].unplug] == ["gain.total -> lag.r"]
    assert [str(c) for c in back.events[0].plug] == ["gain.y[2] -> lag.r"]
    line = next(i for i, text in enumerate(_member(ssp, "SystemStructure.ssd").decode().splitlines(), 1)
                if 'name="switch"' in text)
    assert str(back.events[0].origin) == f"{ssp}!/SystemStructure.ssd:{line}"
    read_ssd(str(ssp))  # FMPy's schema validation accepts cosot's annotation

    ours, ref = load_system(ssp).run(), load_system(toml).run()
    assert ours.summary["events"] == ref.summary["events"]
    assert len(ref.summary["events"]["switch"]) == 1 and ref.summary["events"]["late"]
    for name in ref.traces:
        np.testing.assert_array_equal(ours.traces[name], ref.traces[name], err_msg=name)
    quiet = load_system(ssp)
    quiet.system.events = []
    assert np.max(np.abs(quiet.run().traces["lag.y[1]"] - ours.traces["lag.y[1]"])) > 0.01


@pytest.mark.parametrize("edit, expected", [
    (('once="true"', 'once="maybe"'), "cosot:Event once='maybe' must be 'true' or 'false'"),
    ((' when="lag.y[2] &gt; 0.2"', ""), "a cosot:Event without a 'when' condition"),
    (('value="0.1"', 'value="fast"'), "cosot:Set value 'fast' must be finite numbers"),
    (('variable="gain.k"', 'variable="k"'), "cosot:Set variable 'k' must be component.variable"),
    (('<cosot:Unplug startElement="gain"', '<cosot:Unplug startElement="nope"'),
     "the event's startElement 'nope' is not a component of the top-level system"),
    (('<cosot:Set variable="gain.k"', '<cosot:Fire variable="gain.k"'), "cosot:Fire in a cosot:Event"),
])
def test_bad_events_are_one_line_errors(edit, expected, fmus3, tmp_path):
    ssp = write_ssp(read_system(write_toml(tmp_path, fmus3, tail=EVENTS)), tmp_path / "events.ssp")
    ssd = _member(ssp, "SystemStructure.ssd").decode()
    assert edit[0] in ssd
    bad = _repack(ssp, tmp_path / "bad.ssp", ssd.replace(edit[0], edit[1], 1))
    line = next(i for i, text in enumerate(ssd.splitlines(), 1) if edit[0] in text)
    with pytest.raises(ConfigError) as err:
        read_ssp(bad)
    assert str(err.value).startswith(f"{bad}!/SystemStructure.ssd:") and expected in str(err.value)
    assert str(err.value).split(":")[1] == str(line)  # the line of the element at fault


def test_export_is_reproducible_and_checked(reference, fmus, tmp_path):
    system, _ = reference
    a, b = write_ssp(system, tmp_path / "a.ssp"), write_ssp(system, tmp_path / "b.ssp")
    assert a.read_bytes() == b.read_bytes()
    bad = read_system(write_toml(tmp_path, fmus, tail='\n[[events]]\nwhen = "time > 0.5"\nset = { "gain.nope" = 1 }\n'))
    with pytest.raises(ConfigError, match=r"lag_gain\.toml:\d+: set: 'gain' has no input or parameter 'nope'"):
        write_ssp(bad, tmp_path / "bad.ssp")
    system = read_system(write_toml(tmp_path, fmus))
    system.components[0].commands = ":tau 0.5"
    with pytest.raises(ConfigError, match="component 'lag': no command parser for model 'lag'"):
        write_ssp(system, tmp_path / "bad.ssp")
    assert not (tmp_path / "bad.ssp").exists()


def test_libcosim_needs_the_osp_annotation_as_written(reference, tmp_path):
    """libcosim 0.0.6 reads the step from com.opensimulationplatform in the DefaultExperiment: without it
    (cosot's export before) it crashes; with xmlns:osp declared on osp:Algorithm (where a hand edit puts it)
    its property-tree parser sees the declaration as a child element and refuses it."""
    from libcosimpy._internal import get_last_error_message

    system, _ = reference
    ssp = write_ssp(system, tmp_path / "lag_gain.ssp")
    ssd = _member(ssp, "SystemStructure.ssd").decode()
    annotation = re.search(r"\s*<ssd:Annotations>\s*<ssc:Annotation type=\"com.opensimulationplatform\">.*?"
                           r"</ssd:Annotations>", ssd, re.S)
    bare = _repack(ssp, tmp_path / "bare.ssp", ssd.replace(annotation.group(0), ""))
    code = "import sys; from libcosimpy.CosimExecution import CosimExecution as E; E.from_ssp_file(sys.argv[1])"
    env = {**os.environ, "TMPDIR": str(tmp_path)}  # where the crashed libcosim leaves its extraction
    proc = subprocess.run([sys.executable, "-c", code, str(bare)], capture_output=True, env=env)
    assert proc.returncode == -11  # SIGSEGV: no algorithm to build the execution with
    local = ssd.replace(' xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"', "", 1).replace(
        "<osp:Algorithm>", '<osp:Algorithm xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">')
    with pytest.raises(AssertionError, match="Unable to create execution"):
        run_libcosim(_repack(ssp, tmp_path / "local.ssp", local), STOP, ["gain.total"])
    assert get_last_error_message() == "Unknown algorithm: <xmlattr>"


# ---------------------------------------------------------------------- (b) hand-written SSDs

NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
OMS = 'xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"'


def connector(name: str, kind: str, real: str = "Real") -> str:
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:{real}/></ssd:Connector>'


def connection(a: str, b: str) -> str:
    (ea, ca_), (eb, cb) = a.split(".", 1), b.split(".", 1)
    return f'<ssd:Connection startElement="{ea}" startConnector="{ca_}" endElement="{eb}" endConnector="{cb}"/>'


def ssv(version: str, values: dict[str, str], real: str = "Real") -> str:
    params = "".join(f'<ssv:Parameter name="{n}"><ssv:{real} value="{v}"/></ssv:Parameter>' for n, v in values.items())
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet {NS} version="{version}" name="p">'
            f'<ssv:Parameters>{params}</ssv:Parameters></ssv:ParameterSet>\n')


def package(path: Path, files: dict[str, str | bytes | Path]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for name, content in files.items():
            z.writestr(name, content.read_bytes() if isinstance(content, Path) else content)
    return path


OMS_SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} {OMS} name="lag_gain" version="1.0">
  <ssd:System name="root">
    <ssd:Annotations>
      <ssc:Annotation type="org.openmodelica">
        <oms:SimulationInformation>
          <oms:FixedStepMaster description="oms-ma" stepSize="0.015625" relativeTolerance="0.000100"/>
        </oms:SimulationInformation>
      </ssc:Annotation>
    </ssd:Annotations>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/root.ssv"/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="lag" type="application/x-fmu-sharedlibrary" source="resources/0001_lag.fmu">
        <ssd:Connectors>
          {connector("u[1]", "input")}{connector("r", "input")}
          {connector("y[1]", "output")}{connector("y[2]", "output")}{connector("tau", "parameter")}
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/lag.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="gain" type="application/x-fmu-sharedlibrary" source="resources/0002_gain.fmu">
        <ssd:Connectors>
          {connector("u[1]", "input")}{connector("u[2]", "input")}
          {connector("y[1]", "output")}{connector("total", "output")}{connector("k", "parameter")}
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      {"".join(connection(a, b) for a, b in sorted(CONNECTIONS))}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.000000" stopTime="1.000000">
    <ssd:Annotations>
      <ssc:Annotation type="org.openmodelica">
        <oms:SimulationInformation resultFile="lag_gain_res.mat" loggingInterval="0.000000" bufferSize="10"/>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def test_omsimulator_conventions(fmus, reference, tmp_path):
    """A root .ssv with component.variable names overrides the component's own .ssv (SSP precedence)."""
    system, ref = reference
    ssp = package(tmp_path / "oms.ssp", {
        "SystemStructure.ssd": OMS_SSD,
        "resources/0001_lag.fmu": fmus["lag"], "resources/0002_gain.fmu": fmus["gain"],
        "resources/lag.ssv": ssv("1.0", {"tau": "0.5"}),
        "resources/root.ssv": ssv("1.0", {"lag.tau": "0.25", "lag.u[2]": "1", "gain.k": "0.3"}),
    })
    got = read_ssp(ssp)
    same_system(got, system)
    assert got.step == H and got.source == ssp
    line = next(i for i, text in enumerate(OMS_SSD.splitlines(), 1) if '<ssd:Component name="lag"' in text)
    assert str(got.components[0].origin) == f"{ssp}!/SystemStructure.ssd:{line}"
    run = load_system(ssp).run(master="jacobi")
    for name in ref.traces:
        np.testing.assert_array_equal(run.traces[name], ref.traces[name])


FMPY_SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="Lag and gain">
  <ssd:System name="LagGain" description="written like the SSP standard's SampleSystem that FMPy runs">
    <ssd:Connectors>{connector("Total", "output")}</ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding prefix="gain."><ssd:ParameterValues>
        <ssv:ParameterSet version="1.0" name="gain"><ssv:Parameters>
          <ssv:Parameter name="k"><ssv:Real value="0.3"/></ssv:Parameter>
        </ssv:Parameters></ssv:ParameterSet>
      </ssd:ParameterValues></ssd:ParameterBinding>
      <ssd:ParameterBinding><ssd:ParameterValues>
        <ssv:ParameterSet version="1.0" name="lag"><ssv:Parameters>
          <ssv:Parameter name="lag.tau"><ssv:Real value="0.25"/></ssv:Parameter>
          <ssv:Parameter name="lag.u[2]"><ssv:Real value="1.0"/></ssv:Parameter>
        </ssv:Parameters></ssv:ParameterSet>
      </ssd:ParameterValues></ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="lag" source="resources/lag.fmu">
        <ssd:Connectors>{connector("u[1]", "input")}{connector("r", "input")}{connector("y[1]", "output")}
          {connector("y[2]", "output")}</ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="gain" source="resources/gain.fmu">
        <ssd:Connectors>{connector("u[1]", "input")}{connector("u[2]", "input")}{connector("y[1]", "output")}
          {connector("total", "output")}</ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      {connection("lag.y[1]", "gain.u[2]")}{connection("lag.y[2]", "gain.u[1]")}{connection("gain.total", "lag.r")}
      <!-- start/end do not give the direction of data flow in SSP: the connector kinds do -->
      {connection("lag.u[1]", "gain.y[1]")}
      <ssd:Connection startElement="gain" startConnector="total" endConnector="Total"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0"/>
</ssd:SystemStructureDescription>
"""


def test_fmpy_conventions(fmus, reference, tmp_path):
    """A bare .ssd beside resources/, system-level bindings with a prefix, no step: FMPy's 1/100 of the run."""
    system, ref = reference
    folder = tmp_path / "fmpy"
    (folder / "resources").mkdir(parents=True)
    for name, path in fmus.items():
        shutil.copy(path, folder / "resources" / f"{name}.fmu")
    (folder / "SystemStructure.ssd").write_text(FMPY_SSD)
    got = read_ssp(folder / "SystemStructure.ssd")
    same_system(got, system)
    assert got.step == pytest.approx(STOP / 100) and got.name == "Lag and gain"
    run = load_system(folder / "SystemStructure.ssd").run(master="jacobi", step=H)
    for name in ref.traces:
        np.testing.assert_array_equal(run.traces[name], ref.traces[name])
    # FMPy itself reads the same file the same way
    ssp = package(tmp_path / "fmpy.ssp", {"SystemStructure.ssd": FMPY_SSD, "resources/lag.fmu": fmus["lag"],
                                           "resources/gain.fmu": fmus["gain"]})
    theirs = simulate_ssp(str(ssp), stop_time=STOP, step_size=H, parameter_set=bound_parameters(ssp))
    for name in OUTPUTS:
        assert np.max(np.abs(theirs[name] - ref.traces[name][1:])) <= 1e-12, name
    np.testing.assert_array_equal(theirs["Total"], theirs["gain.total"])


NESTED_SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="nested">
  <ssd:System name="top">
    <ssd:Elements>
      <ssd:Component name="lag" source="resources/lag.fmu">
        <ssd:Connectors>{connector("u[1]", "input")}{connector("r", "input")}{connector("y[1]", "output")}
          {connector("y[2]", "output")}</ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="lag"><ssv:Parameters>
            <ssv:Parameter name="tau"><ssv:Real value="0.25"/></ssv:Parameter>
            <ssv:Parameter name="u[2]"><ssv:Real value="1.0"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:System name="ctrl">
        <ssd:Connectors>{connector("a", "input")}{connector("b", "input")}{connector("out", "output")}
          {connector("sum", "output")}</ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="ctrl"><ssv:Parameters>
            <ssv:Parameter name="gain.k"><ssv:Real value="0.3"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
        <ssd:Elements>
          <ssd:Component name="gain" source="resources/gain.fmu">
            <ssd:Connectors>{connector("u[1]", "input")}{connector("u[2]", "input")}{connector("y[1]", "output")}
              {connector("total", "output")}</ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="a" endElement="gain" endConnector="u[2]"/>
          <ssd:Connection startConnector="b" endElement="gain" endConnector="u[1]"/>
          <ssd:Connection startElement="gain" startConnector="y[1]" endConnector="out"/>
          <ssd:Connection startElement="gain" startConnector="total" endConnector="sum"/>
        </ssd:Connections>
      </ssd:System>
    </ssd:Elements>
    <ssd:Connections>
      {connection("lag.y[1]", "ctrl.a")}{connection("lag.y[2]", "ctrl.b")}
      {connection("ctrl.out", "lag.u[1]")}{connection("ctrl.sum", "lag.r")}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""


def test_nested_systems_are_flattened(fmus, reference, tmp_path):
    _, ref = reference
    ssp = package(tmp_path / "nested.ssp", {"SystemStructure.ssd": NESTED_SSD, "resources/lag.fmu": fmus["lag"],
                                             "resources/gain.fmu": fmus["gain"]})
    got = read_ssp(ssp)
    assert [c.name for c in got.components] == ["lag", "ctrl_gain"]
    assert got.components[1].parameters == {"k": 0.3}
    assert {(str(c.source), str(c.target)) for c in got.connections} == \
        {(a.replace("gain.", "ctrl_gain."), b.replace("gain.", "ctrl_gain.")) for a, b in CONNECTIONS}
    run = load_system(ssp).run(master="jacobi", step=H)
    for name in ref.traces:
        np.testing.assert_array_equal(run.traces[name.replace("gain.", "ctrl_gain.")], ref.traces[name])


# ---------------------------------------------------------------------- (c) SSP 2.0


def test_ssp2(fmus, reference, tmp_path):
    """Version 2.0 (same namespace URIs as 1.0), Float64 types, an array value for a vector parameter."""
    system, ref = reference
    ssd = (OMS_SSD.replace('name="lag_gain" version="1.0"', 'name="lag_gain" version="2.0"')
           .replace("<ssc:Real/>", "<ssc:Float64/>"))
    ssp = package(tmp_path / "two.ssp", {
        "SystemStructure.ssd": ssd,
        "resources/0001_lag.fmu": fmus["lag"], "resources/0002_gain.fmu": fmus["gain"],
        "resources/lag.ssv": ssv("2.0", {"tau": "0.5", "x0": "0 0"}, real="Float64"),
        "resources/root.ssv": ssv("2.0", {"lag.tau": "0.25", "lag.u[2]": "1", "gain.k": "0.3"}, real="Float64"),
    })
    got = read_ssp(ssp)
    assert got.components[0].parameters == {"x0": [0.0, 0.0], "tau": 0.25, "u[2]": 1.0}
    run = load_system(ssp).run(master="jacobi")
    for name in ref.traces:
        np.testing.assert_array_equal(run.traces[name], ref.traces[name])
    assert system.step == got.step


# ---------------------------------------------------------------------- (d) malformed inputs

XXE = '<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY secret SYSTEM "file:///etc/passwd">]>\n'


@pytest.mark.parametrize("case, expected", [
    ("external entity", "declares a DOCTYPE or entities"),
    ("zip slip", "the archive entry '../evil.txt' points outside the package"),
    ("missing fmu", "component 'gain': source 'resources/0002_gain.fmu' is not in the package"),
    ("unknown connector", "unknown connector 'nope': 'gain' declares no such connector"),
])
def test_malformed_inputs_are_one_line_errors(case, expected, fmus, tmp_path, capsys):
    ssd = OMS_SSD
    files: dict[str, object] = {"resources/0001_lag.fmu": fmus["lag"], "resources/0002_gain.fmu": fmus["gain"],
                                "resources/lag.ssv": ssv("1.0", {"tau": "0.5"}),
                                "resources/root.ssv": ssv("1.0", {"gain.k": "0.3"})}
    if case == "external entity":
        ssd = XXE + ssd.split("\n", 1)[1].replace("<ssd:Elements>", "<ssd:Elements>&secret;")
    elif case == "zip slip":
        files["../evil.txt"] = "outside"
    elif case == "missing fmu":
        del files["resources/0002_gain.fmu"]
    else:
        ssd = ssd.replace('endElement="gain" endConnector="u[1]"', 'endElement="gain" endConnector="nope"')
    ssp = package(tmp_path / "bad.ssp", {"SystemStructure.ssd": ssd, **files})
    with pytest.raises(ConfigError) as err:
        read_ssp(ssp)
    message = str(err.value)
    assert expected in message and str(ssp) in message and "\n" not in message
    assert not (tmp_path / "evil.txt").exists()
    # the command line prints it as one line and exits 2, without a traceback
    assert cli.main(["run", str(ssp), "--no-build", "--out", str(tmp_path / "run")]) == 2
    err_text = capsys.readouterr().err
    assert err_text.count("\n") == 1 and "Traceback" not in err_text and str(ssp) in err_text
