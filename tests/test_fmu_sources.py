"""Every FMU rebuilds from its own sources/ in a clean folder, as sources/buildDescription.xml says, into a
binary that gives the shipped binary's outputs; and every FMU carries its metadata and documentation."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosot import __version__
from cosot.fmus import entities
from cosot.fmus.build import build

PLATFORM = {2: "linux64", 3: "x86_64-linux"}
STEPS = 10


@pytest.fixture(scope="module")
def built():
    return {name: build(entities.spec(name)) for name in sorted(entities.ENTITIES)}


def _rebuild(fmu, folder, version: int, name: str) -> None:
    """Compile sources/ alone, with the include folders and libraries its buildDescription.xml names."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    src = folder / "sources"
    bindir = folder / "binaries" / PLATFORM[version]
    (bindir / f"{name}.so").unlink()
    conf = ET.parse(src / "buildDescription.xml").getroot().find("BuildConfiguration")
    files = [str(src / f.get("name")) for f in conf.iter("SourceFile")]
    includes = [f"-I{src}"] + [f"-I{src / d.get('name')}" for d in conf.iter("IncludeDirectory")]
    libs = []
    for lib in conf.iter("Library"):
        if lib.get("external") == "false":  # shipped next to the binary
            shipped = sorted(bindir.glob(f"lib{lib.get('name')}.so*"))
            assert shipped, f"{lib.get('name')} is not in binaries/"
            libs += [str(shipped[0]), "-Wl,-rpath,$ORIGIN"]
        else:
            libs.append(f"-l{lib.get('name')}")
    done = subprocess.run(["gcc", "-shared", "-fPIC", "-O0", "-DCASADI_SYMBOL_EXPORT=", *includes, *files,
                           "-o", str(bindir / f"{name}.so"), *libs], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]


def _run(path, md) -> np.ndarray:
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    step = float(md.defaultExperiment.stepSize)
    res = fmpy.simulate_fmu(str(path), stop_time=STEPS * step, step_size=step, output=outputs)
    return np.column_stack([np.asarray(res[n], float).reshape(len(res), -1) for n in res.dtype.names[1:]])


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", sorted(entities.ENTITIES))
def test_sources_rebuild_every_fmu(built, tmp_path, name, version):
    fmu = getattr(built[name], f"fmi{version}")
    md = fmpy.read_model_description(str(fmu))
    _rebuild(fmu, tmp_path / "fmu", version, name)
    np.testing.assert_array_equal(_run(tmp_path / "fmu", md), _run(fmu, md))


@pytest.mark.parametrize("version", [2, 3])
def test_metadata_units_and_documentation(built, version):
    for name, result in built.items():
        fmu = getattr(result, f"fmi{version}")
        assert validate_fmu(str(fmu)) == [], name
        md = fmpy.read_model_description(str(fmu))
        assert (md.author, md.version, md.license) == ("the cosot developers", __version__, "BSD-3-Clause")
        assert md.generationTool == f"cosot {__version__}"
        with zipfile.ZipFile(fmu) as z:
            page = z.read("documentation/index.html").decode()
        assert "<h2>Inputs</h2>" in page and "<h2>What it computes</h2>" in page and "fmpy.simulate_fmu" in page
        for p in entities.spec(name).inputs + entities.spec(name).outputs if name != "robot" else ():
            assert f"<code>{p.name}</code>" in page


def test_fmi2_scalars_carry_their_own_unit_and_element(built):
    md = fmpy.read_model_description(str(built["robot"].fmi2))
    by_name = {v.name: v for v in md.modelVariables}
    assert [by_name[f"left_foot_wrench[{i}]"].unit for i in range(1, 7)] == ["N"] * 3 + ["N.m"] * 3
    assert [by_name[f"base_pose[{i}]"].unit for i in (1, 4)] == ["m", "1"]
    assert by_name["q[3]"].description.endswith("[leg_left_3_joint]") and by_name["q[3]"].unit == "rad"


def test_fmi3_units_come_through_type_definitions(built):
    md = fmpy.read_model_description(str(built["robot"].fmi3))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["q"].unit is None and by_name["q"].declaredType.unit == "rad"
    assert by_name["left_foot_wrench"].declaredType is None          # mixed units: none, listed in the description
    assert "fx [N]" in by_name["left_foot_wrench"].description and "tz [N.m]" in by_name["left_foot_wrench"].description
    with zipfile.ZipFile(built["robot"].fmi3) as z:
        xml = z.read("modelDescription.xml").decode()
    assert 'unit="rad" ' not in xml.split("<ModelVariables>")[1]      # no unit placed directly on a variable


def test_the_robot_ships_the_mujoco_headers(built):
    with zipfile.ZipFile(built["robot"].fmi3) as z:
        names = set(z.namelist())
    assert "sources/include/mujoco/mujoco.h" in names and "sources/plant.c" in names
    shutil.which("gcc") or pytest.fail("gcc is needed")
