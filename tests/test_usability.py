"""What a user meets: a name looked up and not found answered with the closest one, `cosot --version`, graph, simulate, --quiet and --log-fmu, the progress bar, results as Arrow or pandas, and the units, descriptions and joint names in the traces."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from cosot import __version__
from cosot.orchestrator.api import load_system
from cosot.orchestrator.system import ConfigError


def _cosot(*args):
    return subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", *args], capture_output=True, text=True)


def test_version():
    done = _cosot("--version")
    assert done.returncode == 0 and done.stdout.strip() == f"cosot {__version__}"


def test_build_suggests_the_entity():
    done = _cosot("build", "admitance")
    assert done.returncode == 2 and "did you mean 'admittance'?" in done.stderr


def test_set_suggests_the_component(admittance_fmus, tmp_path):
    graph = tmp_path / "g.toml"
    graph.write_text(f'[system]\nstop_time = 0.1\n\n[[components]]\nname = "adm"\nfmu = "{admittance_fmus.fmi3}"\n')
    with pytest.raises(ConfigError, match="no component named 'admm'; did you mean 'adm'"):
        load_system(graph).with_overrides(set={"admm.B": 1.0})


def test_an_entity_name_mistyped_suggests_the_built_one(admittance_fmus, tmp_path):
    graph = tmp_path / "g.toml"
    graph.write_text('[system]\nstop_time = 0.1\n\n[[components]]\nname = "adm"\nfmu = "admitance"\n')
    with pytest.raises(ConfigError, match="did you mean 'admittance'"):
        load_system(graph).run()
    graph.write_text('[system]\nstop_time = 0.1\n\n[[components]]\nname = "adm"\nfmu = "zzqq"\n')
    with pytest.raises(ConfigError, match="build it with `cosot build zzqq`"):
        load_system(graph).run()


def test_the_api_knows_cosot_s_command_parsers():
    """load_system(path).run() on a config with a pg's parsecmd, handed no parsers (issue 18)."""
    from pathlib import Path

    config = Path(__file__).resolve().parents[1] / "configs" / "pg_walk.toml"
    result = load_system(config).run(stop_time=0.2)
    assert result.status == "ok"


def test_results_as_arrow_and_pandas(admittance_fmus, tmp_path):
    graph = tmp_path / "g.toml"
    graph.write_text(f'[system]\nstop_time = 0.1\nstep = 0.01\n\n[[components]]\nname = "adm"\n'
                     f'fmu = "{admittance_fmus.fmi3}"\n[components.parameters]\nwrench = 1.0\n')
    result = load_system(graph).run()
    table = result.to_arrow()
    assert table.column_names[0] == "time" and table.num_rows == len(result.time) == 11
    frame = result.to_pandas()
    assert list(frame.index) == list(result.time)
    assert (frame["adm.displacement[1]"].to_numpy() == result["adm.displacement[1]"]).all()


CONFIGS = sorted((__import__("pathlib").Path(__file__).resolve().parents[1] / "configs").rglob("*.toml"))
CONFIGS = [c for c in CONFIGS if c.parent.name != "params"]


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: c.name)
def test_graph_draws_every_shipped_config(config, tmp_path):
    """cosot graph on every config: SVG through Graphviz, naming every component; PNG by the file's extension."""
    from cosot.orchestrator.toml_config import load_toml

    svg = tmp_path / "g.svg"
    done = _cosot("graph", str(config), "-o", str(svg))
    assert done.returncode == 0, done.stderr
    text = svg.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    assert all(c.name in text for c in load_toml(config).components)
    if config.name == "walk_forward.toml":
        png = tmp_path / "g.png"
        assert _cosot("graph", str(config), "-o", str(png)).returncode == 0
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_progress_bar_ends_at_100_percent():
    import io

    from cosot.orchestrator.master import _Progress

    out = io.StringIO()
    bar = _Progress(18.0, True, stream=out, delay=0.0)
    bar.update(4.5)
    assert "25%" in out.getvalue() and "4.50/18.00 s simulated" in out.getvalue()
    bar.close(finished=True)
    last = out.getvalue().replace("\r", "\n").strip().splitlines()[-1]
    assert "100%" in last and "18.00/18.00" in last and "<00:00" in last   # elapsed < remaining
    quiet = io.StringIO()
    unfinished = _Progress(18.0, True, stream=quiet, delay=0.0)
    unfinished.update(9.0)
    unfinished.close(finished=False)   # a failed run stops where it failed
    assert "100%" not in quiet.getvalue()


def test_quiet_and_log_fmu(admittance_fmus, tmp_path):
    graph = tmp_path / "g.toml"
    graph.write_text(f'[system]\nstop_time = 0.1\nstep = 0.01\n\n[[components]]\nname = "adm"\n'
                     f'fmu = "{admittance_fmus.fmi3}"\n')
    done = _cosot("run", str(graph), "--out", str(tmp_path / "a"), "--quiet", "--no-build")
    assert done.returncode == 0 and done.stdout == "" and done.stderr == ""
    done = _cosot("run", str(graph), "--out", str(tmp_path / "b"), "--quiet", "--log-fmu", "--no-build")
    assert done.returncode == 0 and "adm: OK: initialization" in done.stderr
    assert "adm: OK: initialization" in (tmp_path / "b" / "fmu.log").read_text()
    result = load_system(graph).run(log_fmu=True)
    assert result.fmu_log and all(line.startswith("adm: ") for line in result.fmu_log)


def test_simulate_one_fmu_like_fmpy(admittance_fmus, tmp_path):
    """`cosot simulate` on one FMU: the same outputs as FMPy's simulate_fmu, the CSV and the plot written."""
    import csv

    import fmpy

    out, png = tmp_path / "adm.csv", tmp_path / "adm.png"
    done = _cosot("simulate", str(admittance_fmus.fmi2), "--stop-time", "2", "--step", "0.005",
                  "--set", "wrench=[1, 0, 0, 0, 0, 0]", "-o", str(out), "--plot", str(png))
    assert done.returncode == 0, done.stderr
    rows = list(csv.reader(out.open()))
    header, data = rows[0], [[float(v) for v in r] for r in rows[1:]]
    ref = fmpy.simulate_fmu(str(admittance_fmus.fmi2), stop_time=2.0, step_size=0.005,
                            start_values={"wrench[1]": 1.0}, output=["displacement[1]", "velocity[1]"])
    col = header.index("admittance.displacement[1]")
    assert len(data) == len(ref) == 401
    assert max(abs(r[col] - v) for r, v in zip(data, ref["displacement[1]"])) < 1e-12
    assert abs(data[-1][col] - 0.0125 * (2 - 0.1 * (1 - np.exp(-20)))) < 1e-6   # M 8, B 80: x(t) closed form
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert _cosot("simulate", str(tmp_path / "missing.fmu")).returncode == 2


@pytest.mark.parametrize("version", [2, 3])
def test_traces_carry_units_and_descriptions(admittance_fmus, tmp_path, version):
    """Every Parquet column says its unit and what it is, each element its own (a displacement: m, then rad)."""
    import pyarrow.parquet as pq

    fmu = getattr(admittance_fmus, f"fmi{version}")
    graph = tmp_path / "g.toml"
    graph.write_text(f'[system]\nstop_time = 0.05\nstep = 0.01\n\n[[components]]\nname = "adm"\nfmu = "{fmu}"\n')
    load_system(graph).run(out=tmp_path / "run", reports="none")
    schema = pq.read_schema(tmp_path / "run" / "traces.parquet")
    meta = {n: {k.decode(): v.decode() for k, v in (schema.field(n).metadata or {}).items()} for n in schema.names}
    assert meta["time"]["unit"] == "s"
    assert meta["adm.displacement[1]"]["unit"] == "m" and meta["adm.displacement[4]"]["unit"] == "rad"
    assert meta["adm.displacement[4]"]["description"].endswith("[rx]")
    assert meta["adm.velocity[6]"]["unit"] == "rad/s"
