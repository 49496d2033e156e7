"""`cosot export-ssp` on every shipped config, FMI 3.0 (the default build) and FMI 2.0 (--fmi 2), with the real
entity FMUs of fmus/build: cosot runs each export back to the same traces as the TOML, events included; libcosim
and FMPy's SSP runner run the FMI 2.0 exports (where they can), and where they cannot the reason is asserted.

Time alignment (what each tool's sample k holds), as in tests/test_ssp.py:

* cosot: row 0 is t0 after initialization (the initial outputs), row k the outputs at t0 + k h;
* libcosim: the last-value observer read after the k-th ``execution.step()`` holds the outputs at t0 + k h
  (``status().current_time``, integer nanoseconds): cosot row k. Both exchange the initial outputs during
  initialization and step Jacobi-style, so they are compared against cosot's Jacobi run of the same .ssp;
* FMPy's ``simulate_ssp``: row k is stamped t0 + k h (``time += step``) but holds the outputs after the step
  from there, at t0 + (k + 1) h: cosot row k + 1. Its master is Jacobi too, but it starts every connector at
  0.0 and feeds those zeros to the connected inputs at its first step.

Tolerance: 1e-9 of each signal's scale (its largest magnitude, at least 1). libcosim hands the FMUs time points
made from integer nanoseconds, cosot t0 + k h in floating point; they differ in the last bit, which the FMUs that
read the time (the pattern generator's schedule, the human's trajectory) carry on and the robot's stiff contacts
amplify (measured: at most 1e-10 of a signal's scale, walk_forward's foot wrenches; the lag/gain system of
tests/test_ssp.py, which reads no time, is bit-identical in libcosim).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from cosot.orchestrator import cli
from cosot.orchestrator.api import load_system, read_system
from cosot.orchestrator.ssp import read_ssp
from test_ssp import assert_same, run_fmpy, run_libcosim

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
CONFIGS = tuple(sorted(p.stem for p in CONFIG_DIR.glob("*.toml")))  # every shipped config, as it is
FMPY_FAILS = {  # config -> the FMU error of FMPy's first step (zeros on every connected input)
    "stand": "output 'base_pose_des[1]' is not finite (-nan).",  # the SoT: zero foot quaternions
    "walk_forward": "output 'base_pose_des[1]' is not finite (-nan).",
    "step_change": "output 'base_pose_des[1]' is not finite (-nan).",
    "follow_human": "output 'pose[1]' is not finite (-nan).",  # the grip: a zero hand quaternion
}
SHORT = 0.5  # [s], the other tools' runs
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One extraction and initialization cache for the module (the robot settles once per build)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSOT_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="module")
def exports(cache, tmp_path_factory):
    """(config, fmi) -> (the .ssp cosot export-ssp wrote, what it printed on stderr)."""
    root = tmp_path_factory.mktemp("ssp")
    out = {}
    for name in CONFIGS:
        for fmi in (3, 2):
            ssp = root / f"{name}_fmi{fmi}.ssp"
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = cli.main(["export-ssp", str(CONFIG_DIR / f"{name}.toml"), str(ssp), "--no-build",
                                 *(["--fmi", "2"] if fmi == 2 else [])])
            assert code == 0, err.getvalue()
            out[name, fmi] = ssp, err.getvalue()
    return out


def toml_system(name: str, fmi: int):
    loaded = load_system(CONFIG_DIR / f"{name}.toml")
    for comp in loaded.system.components:
        comp.fmi = fmi
    return loaded


@pytest.mark.parametrize("fmi", (3, 2))
@pytest.mark.parametrize("name", CONFIGS)
def test_every_config_exports_and_runs_back_the_same(name, fmi, exports):
    ssp, warnings = exports[name, fmi]
    system = read_ssp(ssp)
    versions = {c.name: int(etree.fromstring(_member(c.path, "modelDescription.xml")).get("fmiVersion")[0])
                for c in system.components}
    assert set(versions.values()) == {fmi}
    toml = read_system(CONFIG_DIR / f"{name}.toml")
    assert [len(e.unplug) + len(e.plug) + len(e.set) > 0 for e in system.events] == [True] * len(toml.events)
    assert (system.start_time, system.stop_time, system.step, system.master) == \
        (toml.start_time, toml.stop_time, toml.step, toml.master)
    # what the command said: events are cosot's own; FMI 3.0 components run in cosot only
    assert ("will not fire them" in warnings) == bool(toml.events)
    assert ("FMI 3.0 components" in warnings) == (fmi == 3)

    # to the end when there are events (every one fires), else 2 s: 400 exchanges of every connection
    stop = {} if toml.events else {"stop_time": min(toml.stop_time, 2.0)}
    ours = load_system(ssp).run(**stop)
    ref = toml_system(name, fmi).run(**stop)
    assert ours.status == ref.status == "ok", ours.error
    assert ours.summary["events"] == ref.summary["events"]
    assert sum(len(t) for t in ref.summary["events"].values()) == len(toml.events)  # every event fired
    np.testing.assert_array_equal(ours.time, ref.time)
    assert ours.traces.keys() == ref.traces.keys()
    for signal in ref.traces:
        np.testing.assert_array_equal(ours.traces[signal], ref.traces[signal], err_msg=signal)


def _member(path: Path, name: str) -> bytes:
    import zipfile

    with zipfile.ZipFile(path) as z:
        return z.read(name)


def test_the_events_matter(exports):
    """pg_walk read back without its events walks on where the export stops: the annotation is what carries them."""
    system = read_ssp(exports["pg_walk", 3][0])
    assert [e.name for e in system.events] == ["stop after the sequence"]
    assert system.events[0].set == {"pg.stop_request": 1.0}
    with_events = load_system(exports["pg_walk", 3][0]).run()
    bare = load_system(exports["pg_walk", 3][0])
    bare.system.events = []
    without = bare.run()
    assert np.max(np.abs(with_events.traces["pg.walking"] - without.traces["pg.walking"])) == 1.0


def test_connector_units_come_from_the_fmus(exports):
    """The admittance's wrench: N for the forces, N.m for the torques (FMI 2.0 per scalar, FMI 3.0 from the
    element list of its description), each unit defined once with its SI exponents."""
    for fmi in (3, 2):
        ssd = etree.fromstring(_member(exports["hand_admittance", fmi][0], "SystemStructure.ssd"))
        adm = ssd.find("ssd:System/ssd:Elements/ssd:Component[@name='adm']", NS)
        units = {c.get("name"): c.find("ssc:Real", NS).get("unit") for c in adm.iterfind("ssd:Connectors/*", NS)}
        assert [units[f"wrench[{i}]"] for i in range(1, 7)] == ["N"] * 3 + ["N.m"] * 3
        assert units["displacement[1]"] == "m" and units["displacement[4]"] == "rad"
        defined = {u.get("name"): dict(u.find("ssc:BaseUnit", NS).attrib) for u in ssd.iterfind("ssd:Units/*", NS)}
        assert defined["N"] == {"kg": "1", "m": "1", "s": "-2"} and defined["N.m"] == {"kg": "1", "m": "2", "s": "-2"}
        used = {c.get("unit") for c in ssd.iter("{%s}Real" % NS["ssc"]) if c.get("unit")}
        assert used <= set(defined)


# ---------------------------------------------------------------------- other tools


@pytest.mark.parametrize("name", CONFIGS)
def test_libcosim_runs_the_fmi2_exports_like_cosot(name, exports):
    ssp = exports[name, 2][0]
    ours = load_system(ssp).run(master="jacobi", stop_time=SHORT)
    assert ours.status == "ok"
    times, theirs = run_libcosim(ssp, SHORT, list(ours.traces))
    np.testing.assert_allclose(times, ours.time[1:], rtol=0, atol=1e-12)
    assert_same(theirs, {k: v[1:] for k, v in ours.traces.items()})


def test_fmpy_runs_pg_walk_like_cosot(exports):
    """pg_walk has no connection: FMPy's zero connectors feed nothing, and its run is cosot's."""
    ssp = exports["pg_walk", 2][0]
    ours = load_system(ssp).run(master="jacobi", stop_time=SHORT)
    theirs = run_fmpy(ssp, SHORT, 0.005)
    np.testing.assert_allclose(theirs["time"] + 0.005, ours.time[1:], rtol=0, atol=1e-12)
    assert_same(theirs, {k: v[1:] for k, v in ours.traces.items()})
    assert np.ptp(ours.traces["pg.com[2]"]) > 0.01  # the CoM sways: a real comparison


def test_fmpy_feeds_zeros_at_its_first_step(exports, tmp_path, monkeypatch):
    """FMPy's first step sees 0.0 on every connected input where cosot and libcosim see the initial outputs.

    hand_admittance: the coupling's first wrench in FMPy is that of a leader and follower at the origin,
    -K rest (the spring's rest offset), where cosot's is 0 (the leader starts at that offset); the follower
    then moves. The walking configs with the robot: the SoT's (or follow_human's grip's) first doStep gets
    zero quaternions and fails (FMPY_FAILS)."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # FMPy leaves its extractions when a step fails
    theirs = run_fmpy(exports["hand_admittance", 2][0], SHORT, 0.005)
    ours = load_system(exports["hand_admittance", 2][0]).run(master="jacobi", stop_time=SHORT)
    k, rest = 300.0, (0.4, -0.25, 1.0)
    assert [theirs[f"coupling.wrench[{i}]"][0] for i in (1, 2, 3)] == [-k * r for r in rest]
    assert [ours.traces[f"coupling.wrench[{i}]"][1] for i in (1, 2, 3)] == [0.0, 0.0, 0.0]
    assert abs(theirs["adm.displacement[3]"][-1] - ours.traces["adm.displacement[3]"][-1]) > 1e-3

    # in a process of its own: FMPy's FMI 2.0 logger is one per process, and cosot's runs here took it over
    code = ("import sys\n"
            "from fmpy.ssp.simulation import simulate_ssp\n"
            "from fmpy.ssp.ssd import read_ssv\n"
            "for ssp in sys.argv[1:]:\n"
            "    try:\n"
            "        simulate_ssp(ssp, stop_time=0.5, step_size=0.005,\n"
            "                     parameter_set=read_ssv(ssp, resource='resources/parameters.ssv'))\n"
            "        print('ran', flush=True)\n"
            "    except Exception as exc:\n"
            "        print(f'FAILED: {type(exc).__name__}: {exc}', flush=True)\n")
    names = sorted(FMPY_FAILS)
    proc = subprocess.run([sys.executable, "-c", code, *(str(exports[n, 2][0]) for n in names)],
                          capture_output=True, text=True, env={**os.environ, "TMPDIR": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "".join(f"[ERROR] fmi2DoStep at t = 0.005 s: {FMPY_FAILS[n]}\n"
                                  "FAILED: FMICallException: fmi2DoStep failed with status 3 (error).\n"
                                  for n in names)
    assert load_system(exports["stand", 2][0]).run(master="jacobi", stop_time=SHORT).status == "ok"


def test_fmi3_exports_run_in_cosot_only(exports, tmp_path, monkeypatch):
    """FMPy's SSP runner opens every FMU that is not FMI 1.0 as FMI 2.0 (it looks for binaries/linux64, which
    an FMI 3.0 FMU does not have: x86_64-linux); libcosim refuses the FMI version."""
    from libcosimpy._internal import get_last_error_message

    ssp = exports["pg_walk", 3][0]
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(Exception, match=r"^Cannot find shared library .*/binaries/linux64/pg\.so\.$"):
        run_fmpy(ssp, SHORT, 0.005)
    with pytest.raises(AssertionError, match="Unable to create execution from path"):
        run_libcosim(ssp, SHORT, ["pg.com[1]"])
    assert re.fullmatch(r"Unsupported feature: Unsupported FMI version for FMU '.*/resources/pg\.fmu'",
                        get_last_error_message())
    assert load_system(ssp).run(stop_time=SHORT).status == "ok"
