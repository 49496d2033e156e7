"""Parameter files a graph file includes (``include``), and the extracted-FMU cache (orchestrator/cache.py)."""

from __future__ import annotations

import pytest

from cosot.orchestrator.api import load_system
from cosot.orchestrator.fmu import load_model
from cosot.orchestrator.system import ConfigError
from cosot.orchestrator.toml_config import load_toml


def _graph(tmp_path, fmu, extra_component: str = "", params: str = "M = 2.0\n") -> object:
    (tmp_path / "params").mkdir(exist_ok=True)
    (tmp_path / "params" / "adm.toml").write_text("# shared\nM = [8, 8, 8, 1, 1, 1]\nB = 40.0\n")
    path = tmp_path / "g.toml"
    path.write_text(f'[system]\nstop_time = 0.1\nstep = 0.005\n\n[[components]]\nname = "adm"\nfmu = "{fmu}"\n'
                    f'{extra_component}[components.parameters]\n{params}')
    return path


def test_included_values_and_the_components_own_win(tmp_path, admittance_fmus):
    path = _graph(tmp_path, admittance_fmus.fmi3, 'include = "params/adm.toml"\n')
    comp = load_toml(path).components[0]
    assert comp.parameters == {"M": 2.0, "B": 40.0}   # M from the component, B from the file
    assert comp.parameter_origins["B"].file.endswith("params/adm.toml") and comp.parameter_origins["B"].line == 3
    assert load_toml(path).includes == [tmp_path / "params" / "adm.toml"]


def test_a_run_folder_holds_the_included_files(tmp_path, admittance_fmus):
    path = _graph(tmp_path, admittance_fmus.fmi3, 'include = "params/adm.toml"\n')
    out = tmp_path / "run"
    result = load_system(path).run(out=out, progress=False)
    assert result.status == "ok"
    assert (out / "g.toml").is_file() and (out / "params" / "adm.toml").read_text().startswith("# shared")
    again = load_system(out / "g.toml").run(progress=False)   # the copy runs as it is
    assert (again["adm.displacement[1]"] == result["adm.displacement[1]"]).all()


@pytest.mark.parametrize("include, where, message", [
    ('include = "params/missing.toml"\n', "g.toml:8", "cannot read the parameter file"),
    ('include = 3\n', "g.toml:8", "include must be a parameter file"),
    ('include = "params/bad.toml"\n', "bad.toml:2", "invalid TOML"),
    ('include = "params/table.toml"\n', "table.toml:1", "is a table"),
])
def test_include_errors_name_the_file_and_line(tmp_path, admittance_fmus, include, where, message):
    path = _graph(tmp_path, admittance_fmus.fmi3, include)
    (tmp_path / "params" / "bad.toml").write_text("B = 1.0\nM = = 2\n")
    (tmp_path / "params" / "table.toml").write_text("[B]\nx = 1\n")
    with pytest.raises(ConfigError) as err:
        load_toml(path)
    assert where in str(err.value) and message in str(err.value)


def test_an_fmu_is_extracted_once_and_shared(tmp_path, monkeypatch, admittance_fmus):
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    md, first, owned = load_model(admittance_fmus.fmi3)
    _, second, owned2 = load_model(admittance_fmus.fmi3)
    assert first == second and not owned and not owned2
    entries = list((tmp_path / "cache" / "fmu").iterdir())
    assert len(entries) == 1 and (entries[0] / ".complete").is_file() and (entries[0] / "modelDescription.xml").is_file()
    assert md.modelName == "admittance"


def test_the_cache_off_gives_a_private_folder_removed_after_the_run(tmp_path, monkeypatch, admittance_fmus):
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("COSOT_FMU_CACHE", "0")
    _, folder, owned = load_model(admittance_fmus.fmi3)
    assert owned and not (tmp_path / "cache" / "fmu").exists()
    import shutil

    shutil.rmtree(folder)
    path = _graph(tmp_path, admittance_fmus.fmi3)
    system = load_system(path)
    result = system.run(progress=False)
    assert result.status == "ok" and not (tmp_path / "cache" / "fmu").exists()


def test_a_changed_fmu_gets_its_own_entry(tmp_path, monkeypatch, admittance_fmus):
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    copy = tmp_path / "admittance.fmu"
    copy.write_bytes(admittance_fmus.fmi3.read_bytes())
    _, a, _ = load_model(copy)
    import zipfile

    with zipfile.ZipFile(copy, "a") as z:
        z.writestr("documentation/note.txt", "changed")
    _, b, _ = load_model(copy)
    assert a != b and (tmp_path / "cache" / "fmu").is_dir()
    assert len(list((tmp_path / "cache" / "fmu").iterdir())) == 2
