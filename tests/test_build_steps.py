"""The builder in steps (generate, compile, package), the builder's sources in the fingerprint, and the
build stamps: an up-to-date check that calls no entity factory, and what makes an entity stale."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosot.fmus import build as builder
from cosot.fmus import entities, stamp
from cosot.fmus.build import build, compile_binaries, fingerprint, generate, package

from conftest import mass_damper_spec

REPO = Path(__file__).resolve().parent.parent


def test_steps_give_the_bytes_of_build(tmp_path):
    """generate -> compile_binaries -> package, run by hand elsewhere, give build()'s FMUs byte for byte."""
    spec = mass_damper_spec("stepped")
    built = build(spec, root=tmp_path / "a")
    fp = fingerprint(spec)
    work = tmp_path / "b" / spec.name
    gen = generate(spec, work, fp)
    assert {"model.c", "model_layout.h", "runtime.c", "fmi2_api.c", "fmi3_api.c", "stepped_kernel.c"} <= set(
        p.name for p in gen.src.iterdir())
    assert "fmi3_api.c" not in gen.sources[2] and "fmi2_api.c" not in gen.sources[3]
    assert gen.xml[2].read_bytes().startswith(b"<?xml") and b'fmiVersion="3.0"' in gen.xml[3].read_bytes()
    binaries = compile_binaries(spec.name, gen, work / "obj")
    for v, result_path in ((2, built.fmi2), (3, built.fmi3)):
        target = tmp_path / "b" / f"fmi{v}" / f"{spec.name}.fmu"
        package(spec, v, target, gen, binaries[v])
        assert target.read_bytes() == result_path.read_bytes()


def test_builder_sources_are_fingerprinted(tmp_path, monkeypatch):
    sources = builder.builder_sources()
    names = {p.name for p in sources}
    assert {"build.py", "model_description.py", "units.py", "runtime.c", "fmi2_api.c", "cosot_runtime.h"} <= names
    spec = mass_damper_spec("fp")
    before = fingerprint(spec)
    extra = tmp_path / "generator.py"
    extra.write_text("# a builder source\n")
    monkeypatch.setattr(builder, "builder_sources", lambda: [*sources, extra])
    with_extra = fingerprint(spec)
    assert with_extra != before
    extra.write_text("# a builder source, edited\n")
    assert fingerprint(spec) != with_extra


# ---------------------------------------------------------------------------- stamps, with a toy entity


@pytest.fixture
def toy_entity(tmp_path, monkeypatch):
    """A registered toy entity whose factory reads a data file and globs a folder; returns
    (name, root, data file, folder, calls) with calls counting the factory's runs."""
    name = "stamped"
    data = tmp_path / "inputs" / "description.txt"
    folder = tmp_path / "inputs" / "extras"
    folder.mkdir(parents=True)
    data.write_text("a toy entity")
    calls = []

    def factory():
        calls.append(1)
        extras = sorted(p.name for p in folder.glob("*.txt"))
        try:  # an optional input: looked for, absent at first
            with open(data.parent / "optional.txt") as f:
                extras.append(f.read())
        except FileNotFoundError:
            pass
        return dataclasses.replace(mass_damper_spec(name), description=data.read_text() + " ".join(extras))

    monkeypatch.setitem(entities.ENTITIES, name, factory)
    return name, tmp_path / "build", data, folder, calls


def _refuse():
    raise AssertionError("the factory must not be called when the stamp says up to date")


def test_noop_check_calls_no_factory(toy_entity, monkeypatch):
    name, root, data, folder, calls = toy_entity
    assert stamp.stale_reason(name, root) == "no build stamp"
    first = stamp.build_entity(name, root=root)
    assert first.rebuilt and len(calls) == 1
    assert stamp.is_up_to_date(name, root)
    monkeypatch.setitem(entities.ENTITIES, name, _refuse)
    again = stamp.build_entity(name, root=root)
    assert not again.rebuilt and again.fmi2 == first.fmi2 and again.fmi3 == first.fmi3


def test_stamp_lists_what_the_build_depended_on(toy_entity):
    name, root, data, folder, calls = toy_entity
    result = stamp.build_entity(name, root=root)
    s = json.loads((root / name / "stamp.json").read_text())
    assert s["entity"] == name and s["format"] == stamp.FORMAT
    assert s["fingerprint"] == (root / name / "fingerprint").read_text()
    assert s["casadi"] and s["compiler"]["flags"] == builder.compile_flags() and s["compiler"]["version"]
    for v, path in (("2", result.fmi2), ("3", result.fmi3)):
        assert s["fmus"][v]["path"] == str(path) and s["fmus"][v]["sha256"] == stamp.sha256(path)
    python, files, listings = s["inputs"]["python"], s["inputs"]["data"], s["inputs"]["listings"]
    for module in (builder, stamp, sys.modules[__name__]):  # the builder, the stamp, the factory's module
        assert str(Path(module.__file__).resolve()) in python
    assert str(data) in files and str(folder) in listings
    assert str(builder.RUNTIME / "runtime.c") in files
    assert files[str(data)]["sha256"] == stamp.sha256(data)
    assert not any(p.startswith(str(root / name) + os.sep) for p in files)  # its own outputs are not inputs
    assert s["inputs"]["environment"]["python"] == sys.version


def test_touched_input_stays_up_to_date_and_changed_input_rebuilds(toy_entity, monkeypatch):
    name, root, data, folder, calls = toy_entity
    first = stamp.build_entity(name, root=root)
    bytes3 = first.fmi3.read_bytes()
    st = data.stat()
    os.utime(data, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # touched: same bytes, another mtime
    assert stamp.is_up_to_date(name, root)
    data.write_text("a toy entity, described anew")
    assert stamp.stale_reason(name, root) == f"{data} changed"
    rebuilt = stamp.build_entity(name, root=root)
    assert rebuilt.rebuilt and len(calls) == 2 and rebuilt.fmi3.read_bytes() != bytes3
    monkeypatch.setitem(entities.ENTITIES, name, _refuse)
    assert not stamp.build_entity(name, root=root).rebuilt


def test_new_file_in_a_listed_folder_makes_it_stale(toy_entity):
    name, root, data, folder, calls = toy_entity
    stamp.build_entity(name, root=root)
    (folder / "more.txt").write_text("")
    assert stamp.stale_reason(name, root) == f"files added or removed in {folder}"
    assert stamp.build_entity(name, root=root).rebuilt  # the factory saw it: another description


def test_missing_file_that_appears_makes_it_stale(toy_entity):
    name, root, data, folder, calls = toy_entity
    stamp.build_entity(name, root=root)
    (data.parent / "optional.txt").write_text("now here")
    assert stamp.stale_reason(name, root) == f"{data.parent / 'optional.txt'} changed"
    assert stamp.build_entity(name, root=root).rebuilt


def test_stale_but_same_fingerprint_rewrites_the_stamp_without_rebuilding(toy_entity):
    name, root, data, folder, calls = toy_entity
    stamp.build_entity(name, root=root)
    st = data.stat()
    data.write_text("a toy entity")  # same content...
    os.utime(data, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    (root / name / "stamp.json").write_text("{}")  # ...but the stamp is lost
    again = stamp.build_entity(name, root=root)
    assert not again.rebuilt and len(calls) == 2 and stamp.is_up_to_date(name, root)


def test_changed_or_missing_fmu_makes_it_stale(toy_entity):
    name, root, data, folder, calls = toy_entity
    result = stamp.build_entity(name, root=root)
    good = result.fmi2.read_bytes()
    result.fmi2.write_bytes(good + b"\0")
    assert stamp.stale_reason(name, root) == "stamped.fmu (FMI 2.0) missing or changed"
    assert stamp.build_entity(name, root=root).rebuilt  # written again, although the fingerprint is the same
    assert result.fmi2.read_bytes() == good and stamp.is_up_to_date(name, root)
    result.fmi3.unlink()
    assert stamp.stale_reason(name, root) == "stamped.fmu (FMI 3.0) missing or changed"
    assert stamp.build_entity(name, root=root).rebuilt and stamp.is_up_to_date(name, root)


def test_force_rebuilds(toy_entity):
    name, root, data, folder, calls = toy_entity
    stamp.build_entity(name, root=root)
    assert stamp.build_entity(name, root=root, force=True).rebuilt and len(calls) == 2


def test_file_changed_while_building_is_recorded_stale(tmp_path):
    f = tmp_path / "x.txt"
    f.write_text("one")
    first = stamp._stat_key(str(f))
    f.write_text("three")
    entry = stamp.file_entry(f, first)
    assert entry["sha256"] is None and not stamp.file_unchanged(str(f), entry)


# ---------------------------------------------------------------------------- real entities


def test_real_entity_no_op_imports_neither_casadi_nor_the_registry(tmp_path, monkeypatch):
    """admittance built into a temporary folder: its stamp names the Modelica file rumoca read; then
    `cosot build admittance` in a fresh interpreter is a no-op that loads no numpy, casadi or pyarrow."""
    root = tmp_path / "build"
    stamp.build_entity("admittance", root=root)
    s = json.loads((root / "admittance" / "stamp.json").read_text())
    assert str(REPO / "models" / "modelica" / "Admittance.mo") in s["inputs"]["data"]
    assert any(p.endswith(os.path.join("modelica", "translate.py")) for p in s["inputs"]["python"])
    monkeypatch.setitem(entities.ENTITIES, "admittance", _refuse)
    assert not stamp.build_entity("admittance", root=root).rebuilt

    script = ("import sys\nfrom cosot.orchestrator.cli import main\n"
              f"code = main(['build', 'admittance', '--out', {str(root)!r}])\n"
              "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'casadi', 'pyarrow'))\n"
              "print('heavy:', heavy, 'registry:', 'cosot.fmus.entities' in sys.modules)\nsys.exit(code)\n")
    for _ in range(2):  # the first writes the registry's stamp, the second reads it
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "admittance: up to date" in proc.stdout
    assert "heavy: [] registry: False" in proc.stdout
    assert json.loads((root / "registry.json").read_text())["entities"] == sorted(
        n for n in entities.ENTITIES)
