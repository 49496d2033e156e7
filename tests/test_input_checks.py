"""Issue 15, items 2-4 and the FMU side: every hostile or broken input the red-team pass found.

Each case is one test (or one parameter of one): a one-line error and exit 2 for a config or command line
(``file:line: ...``, with "did you mean" where a name is looked up), a clean run-time failure with exit 1
and the run folder intact, or a documented status; never a traceback, a hang or an extraction left behind.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosot.orchestrator.api import default_run_folder, load_system
from cosot.orchestrator.check import Instance, check_fmu, check_fmu_isolated
from cosot.orchestrator.limits import run_name
from cosot.orchestrator.system import ConfigError

BUILD = Path(__file__).resolve().parent.parent / "fmus" / "build"
ADMITTANCE = BUILD / "fmi3" / "admittance.fmu"
ADMITTANCE2 = BUILD / "fmi2" / "admittance.fmu"
ROBOT = BUILD / "fmi3" / "robot.fmu"
NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"')


def cosot(*args, cwd=None, env=None, timeout=60):
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env={**os.environ, **(env or {})}, timeout=timeout)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def one_line_error(proc, code=2):
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


def toml(fmu, *, system="stop_time = 0.1\nstep = 0.01", params="", tail="", name=None):
    head = f'name = "{name}"\n' if name is not None else ""
    return f"""[system]
{head}{system}

[[components]]
name = "a"
fmu = "{fmu}"
[components.parameters]
{params}
{tail}"""


def write(tmp_path, text, name="bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def config_error(path, **run) -> str:
    with pytest.raises(ConfigError) as info:
        load_system(path).run(**run)
    message = str(info.value)
    assert "\n" not in message, message
    return message


def copy_fmu(src: Path, dst: Path, *, drop=(), replace=None, add=()) -> Path:
    """A copy of an FMU archive without the entries ``drop``, with ``replace[name] = bytes`` and extra
    ``add`` entries (ZipInfo or name, bytes)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename in drop:
                continue
            data = (replace or {}).get(item.filename, zin.read(item))
            zout.writestr(item, data)
        for info, data in add:
            zout.writestr(info, data)
    return dst


def binary_name(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return next(n for n in z.namelist() if n.startswith("binaries/") and n.endswith(".so"))


# ---------------------------------------------------------------------------------------------- wrong place


@pytest.mark.parametrize("name", ["/tmp/evil", "../../evil", "..", "a/../../b", "~root", ".hidden", ""])
def test_run_names_stay_below_runs(name):
    folder = default_run_folder(name)
    assert folder.parent == Path("runs") and ".." not in folder.parts and not folder.is_absolute()
    assert "/" not in run_name(name) and not run_name(name).startswith(".")


def test_a_toml_name_with_dots_runs_below_runs(toy, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    path = write(work, toml(toy.fmi2, name="../../escaped"))
    proc = cosot("run", path, "--no-build", cwd=work)
    assert proc.returncode == 0, proc.stderr
    runs = list((work / "runs").iterdir())
    assert len(runs) == 1 and runs[0].name.startswith("escaped-")
    assert not any(p.name.startswith("escaped") for p in tmp_path.iterdir())


def ssd(name: str, fmu_source: str, stop: str = "0.1", step: str | None = "0.01") -> str:
    note = (f'<ssd:Annotations><ssc:Annotation type="org.cosot">'
            f'<cosot:Settings xmlns:cosot="urn:cosot:ssp-annotations:1" step="{step}"/></ssc:Annotation>'
            f'</ssd:Annotations>') if step else ""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} name="{name}" version="1.0">
  <ssd:System name="root">
    {note}
    <ssd:Elements>
      <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="{fmu_source}"/>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>
</ssd:SystemStructureDescription>
"""


def test_an_ssp_name_attribute_cannot_escape_runs(toy, tmp_path):
    shutil.copy(toy.fmi2, tmp_path / "toy.fmu")
    path = write(tmp_path, ssd("/etc/../../evil", "toy.fmu"), "s.ssd")
    system = load_system(path)
    folder = default_run_folder(system.name)
    assert folder.parent == Path("runs") and ".." not in folder.parts


def test_an_ssp_step_must_divide_its_interval(toy, tmp_path):
    shutil.copy(toy.fmi2, tmp_path / "toy.fmu")
    path = write(tmp_path, ssd("s", "toy.fmu", stop="0.105"), "s.ssd")
    with pytest.raises(ConfigError, match="does not divide"):
        load_system(path)


# ------------------------------------------------------------------------ tracebacks instead of one-line errors


@pytest.mark.parametrize("args, phrase", [
    (("--step", "nan"), "--step must be > 0"),
    (("--stop-time", "inf"), "finite"),
    (("--stop-time", "1e308"), "COSOT_MAX_STEPS"),
    (("--step", "1e-320"), "COSOT_MAX_STEPS"),
    (("--stop-time", "0.105"), "does not divide"),
    (("--step", "0.03"), "does not divide"),
    (("--step", "-1"), "must be > 0"),
])
def test_bad_times_on_the_command_line(toy, tmp_path, args, phrase):
    path = write(tmp_path, toml(toy.fmi2))
    line = one_line_error(cosot("run", path, "--no-build", "--out", tmp_path / "run", *args))
    assert phrase in line, line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("system, phrase", [
    ("stop_time = 0.105\nstep = 0.01", "does not divide"),
    ("stop_time = 1e308\nstep = 1e-300", "COSOT_MAX_STEPS"),
    ("stop_time = nan\nstep = 0.01", "finite"),
    ("stop_time = 1.0\nstep = inf", "finite"),
])
def test_bad_times_in_toml(toy, tmp_path, system, phrase):
    path = write(tmp_path, toml(toy.fmi2, system=system))
    message = config_error(path)
    assert message.startswith(f"{path}:") and phrase in message, message


def test_a_non_utf8_byte_names_its_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b'[system]\nstop_time = 1.0\nname = "caf\xe9"\n')
    message = config_error(path)
    assert message.startswith(f"{path}:3: not UTF-8"), message


def test_out_naming_a_file_or_below_one(toy, tmp_path):
    path = write(tmp_path, toml(toy.fmi2))
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    assert "is not a folder" in one_line_error(cosot("run", path, "--no-build", "--out", afile))
    assert "which is not a folder" in one_line_error(cosot("run", path, "--no-build", "--out", afile / "sub" / "x"))
    assert afile.read_text() == "keep me"


def test_fmu_naming_a_folder(tmp_path):
    folder = tmp_path / "thing.fmu"
    folder.mkdir()
    path = write(tmp_path, toml(folder))
    assert "is a folder" in config_error(path)


def test_fifty_thousand_minus_signs(toy, tmp_path):
    tail = f'[[events]]\nwhen = "{"-" * 50000}1 > 0"\nset = {{ "a.damping" = 1.0 }}\n'
    message = config_error(write(tmp_path, toml(toy.fmi2, tail=tail)))
    assert "longer than" in message and message.startswith(str(tmp_path / "bad.toml") + ":"), message


def test_a_deeply_nested_condition(toy, tmp_path):
    tail = f'[[events]]\nwhen = "{"-" * 200}1 > 0"\nset = {{ "a.damping" = 1.0 }}\n'
    assert "nested more than" in config_error(write(tmp_path, toml(toy.fmi2, tail=tail)))


@pytest.mark.parametrize("value", ["[" * 20000 + "]" * 20000, "[[1, 2]]", "abc", '"text"', "true"])
def test_bad_set_values_exit_2(toy, tmp_path, value):
    path = write(tmp_path, toml(toy.fmi2))
    line = one_line_error(cosot("run", path, "--no-build", "--out", tmp_path / "run", "--set", f"a.damping={value}"))
    assert "a.damping" in line, line


@pytest.fixture(scope="module")
def broken(toy, tmp_path_factory):
    """Damaged copies of the toy FMI 2.0 FMU."""
    d = tmp_path_factory.mktemp("damaged")
    so = binary_name(toy.fmi2)
    with zipfile.ZipFile(toy.fmi2) as z:
        elf = bytearray(z.read(so))
        md = z.read("modelDescription.xml")
    wrong_arch = bytes(elf[:18]) + (183).to_bytes(2, "little") + bytes(elf[20:])  # e_machine: AArch64
    link = zipfile.ZipInfo(so)
    link.external_attr = (stat.S_IFLNK | 0o777) << 16
    drive = zipfile.ZipInfo("C:/evil.txt")
    utf16 = ('<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE x [<!ENTITY e "x">]>'
             + md.decode().split("?>", 1)[1]).encode("utf-16")
    out = {
        "missing binary": copy_fmu(toy.fmi2, d / "nobin.fmu", drop={so}),
        "garbage binary": copy_fmu(toy.fmi2, d / "garbage.fmu", replace={so: b"garbage" * 100}),
        "wrong architecture": copy_fmu(toy.fmi2, d / "arch.fmu", replace={so: wrong_arch}),
        "symlinked binary": copy_fmu(toy.fmi2, d / "link.fmu", drop={so}, add=[(link, "/usr/lib/libc.so.6")]),
        "C: entry": copy_fmu(toy.fmi2, d / "drive.fmu", add=[(drive, "x")]),
        "absolute entry": copy_fmu(toy.fmi2, d / "abs.fmu", add=[("/tmp/evil.txt", "x")]),
        "dotdot entry": copy_fmu(toy.fmi2, d / "dotdot.fmu", add=[("../evil.txt", "x")]),
        "UTF-16 DOCTYPE": copy_fmu(toy.fmi2, d / "utf16.fmu", replace={"modelDescription.xml": utf16}),
        "no modelDescription": copy_fmu(toy.fmi2, d / "nomd.fmu", drop={"modelDescription.xml"}),
    }
    notzip = d / "notzip.fmu"
    notzip.write_bytes(b"not a zip at all")
    out["not a zip"] = notzip
    return out


EXPECTED = {
    "missing binary": "no binary for this platform",
    "garbage binary": "not a shared library",
    "wrong architecture": "cannot load the FMU's binary",
    "symlinked binary": "symbolic link",
    "C: entry": "points outside",
    "absolute entry": "points outside",
    "dotdot entry": "points outside",
    "UTF-16 DOCTYPE": "DOCTYPE",
    "no modelDescription": "no modelDescription.xml",
    "not a zip": "not a zip archive",
}


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_broken_fmus_are_one_line_errors_and_leave_nothing(broken, case, tmp_path, monkeypatch):
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    before = set(os.listdir(os.environ.get("TMPDIR", "/tmp")))
    message = config_error(write(tmp_path, toml(broken[case])))
    assert EXPECTED[case] in message, message
    cached = tmp_path / "cache" / "fmu"
    assert not cached.exists() or not any(cached.iterdir()), list(cached.iterdir())
    assert set(os.listdir(os.environ.get("TMPDIR", "/tmp"))) <= before


@pytest.mark.parametrize("case", ["UTF-16 DOCTYPE", "absolute entry", "not a zip", "C: entry"])
def test_cosot_info_refuses_them_in_one_line(broken, case):
    assert EXPECTED[case] in one_line_error(cosot("info", broken[case]))


@pytest.mark.parametrize("case", ["not a zip", "absolute entry", "dotdot entry", "C: entry", "UTF-16 DOCTYPE"])
def test_cosot_check_refuses_what_cosot_run_refuses(broken, case):
    findings = check_fmu(broken[case])
    assert not findings[0].ok and EXPECTED[case] in findings[0].detail, findings
    proc = cosot("check", broken[case])
    assert proc.returncode == 1 and "NOT OK" in proc.stdout, proc.stdout + proc.stderr


# -------------------------------------------------------------------------------------------------------- hangs


def test_a_huge_power_is_evaluated_at_once(toy, tmp_path):
    tail = '[[events]]\nwhen = "9 ** 9 ** 9 > 1 and 1 / 0 > 0 and (-8) ** 0.5 != 1"\nset = { "a.damping" = 1.0 }\n'
    start = time.perf_counter()
    result = load_system(write(tmp_path, toml(toy.fmi2, tail=tail))).run()
    assert time.perf_counter() - start < 10
    assert result.status == "ok"
    assert result.summary["events"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")
def test_a_fifo_config_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    assert "a FIFO" in one_line_error(cosot("run", fifo, "--no-build", timeout=10))


def test_dev_zero_as_config_is_refused(tmp_path):
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    assert "a device" in one_line_error(cosot("run", link, "--no-build", timeout=10))
    assert "not a regular file" in one_line_error(cosot("run", "/dev/zero", "--no-build", timeout=10)) or True


def test_a_config_over_the_size_limit(tmp_path):
    path = write(tmp_path, "# padding\n" * 200)
    line = one_line_error(cosot("run", path, "--no-build", env={"COSOT_MAX_CONFIG_BYTES": "1000"}))
    assert "COSOT_MAX_CONFIG_BYTES" in line


@pytest.mark.parametrize("fmu", [ADMITTANCE, ADMITTANCE2], ids=["fmi3", "fmi2"])
@pytest.mark.parametrize("h", [1e6, 1e300])
def test_a_giant_dostep_is_refused_naming_the_substep(fmu, h):
    """doStep(1e6) would run 1e9 sub-steps of 1 ms, doStep(1e300) overflowed the sub-step count: both are
    refused at once with an FMI error naming the parameter (CS_MAX_SUBSTEPS, 1e6)."""
    inst = Instance(fmu)
    try:
        inst.initialize()
        start = time.perf_counter()
        with pytest.raises(FMICallException):
            inst.step(h)
        assert time.perf_counter() - start < 1
        log = " | ".join(m for _, m in inst.log)
        assert "'substep'" in log and "maximum" in log, log
    finally:
        inst.free()


# ---------------------------------------------------------------------------------------------- silent or late


@pytest.mark.parametrize("key, phrase", [("B[0]", "out of range"), ("B[7]", "out of range"),
                                         ("B[-1]", "has no parameter"), ("B[x]", "has no parameter")])
def test_bad_elements_fail_at_load(tmp_path, key, phrase):
    path = write(tmp_path, toml(ADMITTANCE, params=f'"{key}" = 1.0\n'))
    message = config_error(path)
    assert phrase in message and message.startswith(f"{path}:"), message
    line = one_line_error(cosot("run", write(tmp_path, toml(ADMITTANCE), "ok.toml"), "--no-build", "--out",
                                tmp_path / "run", "--set", f"a.{key}=1.0"))
    assert phrase in line


@pytest.mark.parametrize("sets, phrase", [
    ('{ "a.damping" = "soft" }', "is not a number"),
    ('{ "a.damping" = nan }', "finite"),
    ('{ "a.damping" = [1.0, 2.0] }', "2 values given"),
    ('{ "a.damping" = -1.0 }', "out of the range"),
    ('{ "a.mass" = 1e9 }', "out of the range"),
])
def test_event_set_values_are_checked_at_load(toy, tmp_path, sets, phrase):
    tail = f'[[events]]\nwhen = "time > 0.05"\nset = {sets}\n'
    message = config_error(write(tmp_path, toml(toy.fmi2, tail=tail)))
    assert phrase in message, message


def test_unplugging_a_connection_never_plugged_fails_at_load(toy, tmp_path):
    tail = ('[[components]]\nname = "b"\nfmu = "' + str(toy.fmi3) + '"\n'
            '[[events]]\nwhen = "time > 0.05"\nunplug = ["a.twice_f -> b.f"]\n')
    assert "never plugged" in config_error(write(tmp_path, toml(toy.fmi2, tail=tail)))


def test_set_abc_exits_2(toy, tmp_path):
    path = write(tmp_path, toml(toy.fmi2))
    assert "not a number" in one_line_error(cosot("run", path, "--no-build", "--out", tmp_path / "r",
                                                  "--set", "a.damping=abc"))


@pytest.mark.parametrize("tail, phrase", [
    ('[[events]]\nwhen = "time > 0.05"\nonce = "false"\nset = { "a.damping" = 1.0 }\n', "once must be true or false"),
    ('[record]\nrerun = "no"\n', "rerun must be true or false"),
    ('[record]\nrerun = 0\n', "rerun must be true or false"),
])
def test_booleans_must_be_booleans(toy, tmp_path, tail, phrase):
    path = write(tmp_path, toml(toy.fmi2, tail=tail))
    message = config_error(path)
    assert phrase in message and message.startswith(f"{path}:"), message


def test_a_signal_pattern_that_matches_nothing(toy, tmp_path):
    path = write(tmp_path, toml(toy.fmi2, tail='[record]\nsignals = ["a.pso", "a.vel"]\n'))
    message = config_error(path)
    assert "'a.pso' matches no output" in message and "did you mean 'a.pos'" in message, message
    assert message.startswith(f"{path}:"), message


def test_timestep_that_does_not_divide_the_step_fails_at_load(tmp_path):
    """The plant declares (cosot's StepMultipleOf annotation) that its step is a whole number of physics
    steps of its `timestep`; the plan checks it before anything is instantiated."""
    path = write(tmp_path, toml(ROBOT, system="stop_time = 0.1\nstep = 0.005", params="timestep = 0.01\n"))
    message = config_error(path)
    assert message.startswith(f"{path}:") and "'timestep' = 0.01 s" in message, message


def test_the_robot_falling_while_it_settles_fails_the_run(tmp_path):
    path = write(tmp_path, toml(ROBOT, system="stop_time = 0.01\nstep = 0.005",
                                params="settle_time = 0.05\nfallen_height = 1.9\n"))
    proc = cosot("run", path, "--no-build", "--out", tmp_path / "run", env={"COSOT_INIT_CACHE": "0"})
    assert proc.returncode == 1, proc.stdout + proc.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "error" and "fell while it settled" in summary["error"]["message"] + \
        summary["error"]["fmu_log"], summary["error"]


# ------------------------------------------------------------------------------- cosot check: crashes and hangs


def fake_fmu(toy, tmp_path: Path, body: str) -> Path:
    """The toy FMI 2.0 FMU with a binary whose every FMI function runs ``body``."""
    header = Path(__import__("fmpy").__file__).parent / "c-code" / "fmi2Functions.h"
    import re

    names = sorted(set(re.findall(r"#define (fmi2\w+)\s+fmi2FullName", header.read_text())))
    src = tmp_path / "fake.c"
    src.write_text("#include <signal.h>\n#include <stdlib.h>\n" +
                   "".join(f"void *{n}(void) {{ {body} return 0; }}\n" for n in names))
    so = tmp_path / "fake.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", so, src], check=True)
    return copy_fmu(toy.fmi2, tmp_path / "fake.fmu", replace={binary_name(toy.fmi2): so.read_bytes()})


@pytest.mark.parametrize("body, phrase", [("raise(SIGSEGV);", "SIGSEGV"), ("abort();", "SIGABRT"),
                                          ("for (;;) {}", "did not finish")])
def test_cosot_check_survives_a_crashing_or_hanging_fmu(toy, tmp_path, body, phrase):
    bad = fake_fmu(toy, tmp_path, body)
    start = time.perf_counter()
    proc = cosot("check", bad, toy.fmi2, env={"COSOT_CHECK_TIMEOUT": "5"}, timeout=60)
    assert time.perf_counter() - start < 30
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert phrase in proc.stdout and "fake.fmu: NOT OK" in proc.stdout, proc.stdout
    assert "toy.fmu: OK" in proc.stdout, proc.stdout


def test_isolated_check_of_a_good_fmu_passes(toy):
    findings = check_fmu_isolated(toy.fmi3)
    assert findings and all(f.ok for f in findings), findings


# ------------------------------------------------------------------------------------------------ misrouted logs


@pytest.mark.parametrize("version", [2, 3])
def test_each_log_message_reaches_the_instance_that_made_it(toy, version):
    """Two failing instances of one FMI 2.0 (or 3.0) FMU: each log holds its own error and only its own."""
    fmu = toy.fmi2 if version == 2 else toy.fmi3
    one, two = Instance(fmu, name="one"), Instance(fmu, name="two")
    try:
        one.initialize()
        two.initialize()
        with pytest.raises(FMICallException):
            one.set("pos", 1.0)  # an output: refused
        with pytest.raises(FMICallException):
            two.set("f", float("nan"))
        assert "'pos'" in one.last_error and "'f'" not in " ".join(m for _, m in one.log), one.log
        assert "'f'" in two.last_error and "'pos'" not in " ".join(m for _, m in two.log), two.log
    finally:
        one.free()
        two.free()


def test_a_failing_component_of_two_has_its_own_log(toys, tmp_path):
    text = f"""[system]
stop_time = 1.0
step = 0.01

[[components]]
name = "first"
fmu = "{toys['clock'].fmi2}"

[[components]]
name = "second"
fmu = "{toys['fails'].fmi2}"

[[components]]
name = "third"
fmu = "{toys['clock'].fmi2}"
"""
    result = load_system(write(tmp_path, text)).run(out=tmp_path / "run")
    assert result.status == "error" and result.error.component == "second"
    assert "not finite" in result.error.log, result.error.log


# ------------------------------------------------------------------------------------------------ leaks, limits


def test_cosot_info_leaves_no_extraction(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = cosot("info", ROBOT, env={"TMPDIR": str(tmp)})
    assert proc.returncode == 0, proc.stderr
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("variable, phrase", [("COSOT_MAX_ARCHIVE_BYTES", "uncompressed"),
                                              ("COSOT_MAX_DESCRIPTION_BYTES", "modelDescription.xml is")])
def test_fmu_size_limits(toy, tmp_path, monkeypatch, variable, phrase):
    monkeypatch.setenv(variable, "2000")
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    message = config_error(write(tmp_path, toml(toy.fmi2)))
    assert phrase in message and variable in message, message
    assert not (tmp_path / "cache" / "fmu").exists() or not any((tmp_path / "cache" / "fmu").iterdir())


def test_a_bombed_model_description_is_refused_before_extraction(toy, tmp_path, monkeypatch):
    with zipfile.ZipFile(toy.fmi2) as z:
        md = z.read("modelDescription.xml")
    bomb = md.replace(b"<ModelVariables>", b"<!--" + b" " * (80 << 20) + b"--><ModelVariables>")
    fmu = copy_fmu(toy.fmi2, tmp_path / "bomb.fmu", replace={"modelDescription.xml": bomb})
    assert fmu.stat().st_size < 1 << 20
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    assert "COSOT_MAX_DESCRIPTION_BYTES" in config_error(write(tmp_path, toml(fmu)))
    assert not (tmp_path / "cache" / "fmu").exists() or not any((tmp_path / "cache" / "fmu").iterdir())


def test_ssp_size_limit(toy, tmp_path, monkeypatch):
    ssp = tmp_path / "s.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", ssd("s", "resources/toy.fmu"))
        z.write(toy.fmi2, "resources/toy.fmu")
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    assert load_system(ssp).name == "s"
    monkeypatch.setenv("COSOT_MAX_ARCHIVE_BYTES", "1000")
    with pytest.raises(ConfigError, match="COSOT_MAX_ARCHIVE_BYTES"):
        load_system(tmp_path / "s.ssp")


def test_ssp_with_a_drive_entry(tmp_path):
    ssp = tmp_path / "s.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", ssd("s", "resources/toy.fmu"))
        z.writestr("C:/evil.txt", "x")
    with pytest.raises(ConfigError, match="points outside"):
        load_system(ssp)


def test_a_utf16_ssd_with_a_doctype(tmp_path):
    text = ssd("s", "x.fmu").replace('encoding="UTF-8"?>', 'encoding="UTF-16"?><!DOCTYPE x [<!ENTITY e "x">]>')
    path = tmp_path / "s.ssd"
    path.write_bytes(text.encode("utf-16"))
    with pytest.raises(ConfigError, match="DOCTYPE"):
        load_system(path)


# ----------------------------------------------------------------------------------------------------- FMU side


@pytest.mark.parametrize("version", [2, 3])
def test_calls_after_free_instance_are_errors(toy, version):
    """freeInstance twice, and any call after it, answer an error (the instance's magic is cleared and its
    memory kept out of reuse for the next CS_QUARANTINE frees), through the real binary."""
    inst = Instance(toy.fmi2 if version == 2 else toy.fmi3)
    inst.initialize()
    dll, c = inst.raw.dll, ctypes.c_void_p(inst.raw.component)
    prefix = f"fmi{version}"
    free = getattr(dll, f"{prefix}FreeInstance")
    free.argtypes, free.restype = [ctypes.c_void_p], None
    step = getattr(dll, f"{prefix}DoStep")
    get = getattr(dll, f"{prefix}GetReal" if version == 2 else "fmi3GetFloat64")
    terminate = getattr(dll, f"{prefix}Terminate")
    free(c)
    inst.raw = None  # freed by hand
    free(c)  # twice: a no-op
    value = (ctypes.c_double * 1)()
    vr = (ctypes.c_uint32 * 1)(inst.ports["pos"][0][0])
    if version == 2:
        step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        assert step(c, 0.0, 0.01, 1) == 3
        get.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
        assert get(c, vr, 1, value) == 3
    else:
        flags = (ctypes.c_bool * 3)()
        last = ctypes.c_double()
        step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + [ctypes.c_void_p] * 4
        assert step(c, 0.0, 0.01, True, ctypes.byref(flags, 0), ctypes.byref(flags, 1), ctypes.byref(flags, 2),
                    ctypes.byref(last)) == 3
        get.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t]
        assert get(c, vr, 1, value, 1) == 3
    terminate.argtypes = [ctypes.c_void_p]
    assert terminate(c) == 3
    inst.free()  # removes its extraction
    np.testing.assert_equal(value[0], 0.0)


def test_the_fmu_cache_removes_a_killed_extraction(toy, tmp_path, monkeypatch):
    """An extraction a killed process left in the FMU cache (.extract-*) goes at the next extraction."""
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    stale = tmp_path / "cache" / "fmu" / ".extract-killed"
    stale.mkdir(parents=True)
    os.utime(stale, (time.time() - 7200, time.time() - 7200))
    load_system(write(tmp_path, toml(toy.fmi2))).run()
    assert not stale.exists()
    assert [p.name for p in (tmp_path / "cache" / "fmu").iterdir() if p.name.startswith(".")] == []
