"""The builder: generated modelDescription, rebuild only what changed, deterministic output, the CLI."""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile

import casadi as ca
import fmpy
import pytest

from cosot.fmus import units
from cosot.fmus.build import build
from cosot.models.entity import CasadiKernel, Entity, Parameter, Port, EntityError

from conftest import mass_damper_spec


def test_rebuilds_only_what_changed(tmp_path):
    spec = mass_damper_spec("rebuilt")
    first = build(spec, root=tmp_path)
    assert first.rebuilt
    bytes2, bytes3 = first.fmi2.read_bytes(), first.fmi3.read_bytes()
    again = build(mass_damper_spec("rebuilt"), root=tmp_path)
    assert not again.rebuilt
    forced = build(spec, root=tmp_path, force=True)
    assert forced.rebuilt
    # same inputs, same bytes (fixed zip timestamps, deterministic token and C)
    assert forced.fmi2.read_bytes() == bytes2 and forced.fmi3.read_bytes() == bytes3
    guid = fmpy.read_model_description(str(forced.fmi2)).guid
    changed = Entity(**{**spec.__dict__, "default_stop": 2.0})
    assert build(changed, root=tmp_path).rebuilt
    assert fmpy.read_model_description(str(forced.fmi2)).guid != guid  # another spec, another token


def test_fmu_layout(toy):
    with zipfile.ZipFile(toy.fmi2) as z:
        names = set(z.namelist())
    assert {"modelDescription.xml", "binaries/linux64/toy.so", "sources/buildDescription.xml",
            "sources/model.c", "sources/toy_kernel.c", "sources/runtime.c", "sources/fmi2_api.c"} <= names
    assert "sources/fmi3_api.c" not in names
    with zipfile.ZipFile(toy.fmi3) as z:
        names3 = set(z.namelist())
    assert {"binaries/x86_64-linux/toy.so", "sources/fmi3_api.c", "sources/fmi3Functions.h"} <= names3


def test_exports_only_fmi_functions(toy, tmp_path):
    with zipfile.ZipFile(toy.fmi2) as z:
        z.extract("binaries/linux64/toy.so", tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries/linux64/toy.so")],
                         capture_output=True, text=True, check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if " T " in line]
    assert symbols and all(s.startswith("fmi2") for s in symbols), symbols


def test_sources_rebuild_into_a_working_binary(toy, tmp_path):
    """sources/ is complete: compiling it alone gives a binary that FMPy can run."""
    with zipfile.ZipFile(toy.fmi3) as z:
        z.extractall(tmp_path / "fmu")
    src = tmp_path / "fmu" / "sources"
    lib = tmp_path / "fmu" / "binaries" / "x86_64-linux" / "toy.so"
    lib.unlink()
    cfiles = sorted(str(p) for p in src.glob("*.c"))
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-DCASADI_SYMBOL_EXPORT=", f"-I{src}", *cfiles, "-o", str(lib),
                    "-lm"], check=True, capture_output=True)
    res = fmpy.simulate_fmu(str(tmp_path / "fmu"), start_values={"f": 1.0}, stop_time=0.1)
    assert res["vel"][-1] > 0


def test_units_become_unit_definitions(toy):
    md = fmpy.read_model_description(str(toy.fmi3))
    defs = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert set(defs) == {"N", "m", "m/s", "kg", "N.s/m"}
    assert (defs["N"].kg, defs["N"].m, defs["N"].s) == (1, 1, -2)
    assert units.base_exponents("N.m.s/rad") == {"kg": 1, "m": 2, "s": -1, "rad": -1}
    assert units.base_exponents("m/s2") == {"m": 1, "s": -2}
    with pytest.raises(units.UnitError):
        units.base_exponents("furlong")


def test_spec_rejects_bad_entities():
    base = mass_damper_spec()
    bad = [
        dict(name="no spaces"),
        dict(inputs=(Port("f", 1), Port("f", 2))),
        dict(inputs=(Port("time", 1),)),
        dict(parameters=(Parameter("mass", 1, start=-1.0, min=0.0),)),
        dict(outputs=(Port("pos", 0),)),
        dict(default_step=0.0),
    ]
    for change in bad:
        with pytest.raises(EntityError):
            Entity(**{**base.__dict__, **change})
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 3)
    with pytest.raises(EntityError, match="kernel function 'step' has inputs"):
        Entity(**{**base.__dict__, "kernel": CasadiKernel(ca.Function("i", [ca.SX.sym("p", 3)], [x[:1] * 0]),
                                                                base.kernel.step, base.kernel.output)})
    with pytest.raises(EntityError, match="start values"):
        Port("v", 2, start=(1.0, math.nan)).start_values


def _cosot(*args):
    return subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", *args], capture_output=True, text=True)


def test_cli_check_gives_a_verdict(toy):
    proc = _cosot("check", str(toy.fmi2), str(toy.fmi3))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("OK (8/8 checks passed)") == 2


def test_cli_check_reports_a_broken_fmu(tmp_path):
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(broken, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription fmiVersion='2.0'/>")
    proc = _cosot("check", str(broken))
    assert proc.returncode == 1
    assert "FAIL" in proc.stdout and "NOT OK" in proc.stdout
    assert "Traceback" not in proc.stdout + proc.stderr


def test_cli_build_rejects_unknown_entity():
    proc = _cosot("build", "nosuchentity")
    assert proc.returncode == 2
    assert "unknown entity nosuchentity" in proc.stderr
