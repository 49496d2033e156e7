"""cosot sweep (issue 17): variants on Ray with FMUs reused, bit for bit what single runs give; failing and
falling variants as rows; Ctrl-C keeps the finished rows; the parameters and their errors.

One local Ray session (2 CPUs) serves the API tests of this module; the command-line tests start and stop
their own. The --address test (a Ray head started by the test) is tests/test_sweep_cluster.py.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import ray

from cosot.orchestrator.api import load_system
from cosot.orchestrator.sweep import Normal, Uniform, expand, normalize, parse_param, parse_values, sweep
from cosot.orchestrator.system import ConfigError

ROOT = Path(__file__).resolve().parents[1]
WALK = ROOT / "configs" / "safe_area" / "two_steps.toml"
COSOT = [sys.executable, "-m", "cosot.orchestrator.cli"]

TOY = """
[system]
name = "toy_adm"
stop_time = {stop}
step = 0.005

[[components]]
name = "human"
fmu = "human"

[[components]]
name = "coupling"
fmu = "coupling"
parameters = {{ K = [300, 300, 300], D = [30, 30, 30], rest = [0.4, -0.25, 1.0] }}

[[components]]
name = "adm"
fmu = "admittance"
fmi = 2                    # an FMI 2.0 instance reset between variants, beside the FMI 3.0 ones
[components.parameters]
M = [8, 8, 8, 1, 1, 1]
B = [80, 80, 80, 10, 10, 10]

[[connections]]
from = "human.hand_pose"
to = "coupling.leader_pose"
[[connections]]
from = "human.hand_twist"
to = "coupling.leader_twist"
[[connections]]
from = "adm.displacement"
to = "coupling.follower_displacement"
[[connections]]
from = "adm.velocity"
to = "coupling.follower_velocity"
[[connections]]
from = "coupling.wrench"
to = "adm.wrench"
"""


def toy(folder: Path, stop: float = 2.0) -> Path:
    path = folder / "toy_adm.toml"
    path.write_text(TOY.format(stop=stop))
    return path


@pytest.fixture(scope="module")
def ray_session():
    """One local Ray for the module's API sweeps (they use a session that is open and leave it open)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    yield
    ray.shutdown()


def traces(folder: Path) -> dict:
    return pq.read_table(folder / "traces.parquet").to_pydict()


def assert_identical(a: Path, b: Path) -> None:
    ta, tb = traces(a), traces(b)
    assert list(ta) == list(tb)
    for name in ta:
        assert np.array_equal(np.asarray(ta[name]), np.asarray(tb[name])), f"{a} vs {b}: {name}"


# --------------------------------------------------------------------------------- variants and their names


def test_grid_and_range_values():
    assert parse_values("a.b", "1,2.5,-3") == [1.0, 2.5, -3.0]
    assert parse_values("a.b", "0:1:5") == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert parse_values("a.b", "2:9:1") == [2.0]
    assert parse_values("a.b", "uniform:-1:2") == Uniform(-1.0, 2.0)
    assert parse_values("a.b", "normal:0.1:0.02") == Normal(0.1, 0.02)
    assert parse_param("pg.initial_footprints[3]=0,0.1") == ("pg.initial_footprints[3]", [0.0, 0.1])
    for bad, message in (("a.b=1,x", "'x' is not a number"), ("a.b=0:1", "start:stop:n"),
                         ("a.b=0:1:2.5", "whole number"), ("a.b=uniform:2:1", "low < high"),
                         ("a.b=normal:0:0", "std > 0"), ("a.b=nan", "finite"), ("ab=1", "component.parameter"),
                         ("a.b", "write component.parameter=values")):
        with pytest.raises(ConfigError, match=message):
            parse_param(bad)


def test_variants_grid_times_samples_seeded():
    specs = normalize({"a.x": [1, 2], "a.u": "uniform:0:1", "a.n": Normal(5, 1), "a.y": "10:30:3"})
    v = expand(specs, samples=4, seed=7)
    assert len(v) == 4 * 2 * 3 and list(v[0]) == ["a.x", "a.u", "a.n", "a.y"]
    assert [r["a.y"] for r in v[:3]] == [10.0, 20.0, 30.0] and [r["a.x"] for r in v[:6]] == [1.0] * 3 + [2.0] * 3
    draws = [r["a.u"] for r in v[::6]]
    assert len(set(draws)) == 4 and all(0 <= d <= 1 for d in draws)
    assert expand(specs, samples=4, seed=7) == v                    # the same seed, the same variants
    assert [r["a.u"] for r in expand(specs, samples=4, seed=8)[::6]] != draws
    with pytest.raises(ConfigError, match="needs --samples"):
        expand(specs)
    with pytest.raises(ConfigError, match="needs a sampled parameter"):
        expand(normalize({"a.x": [1, 2]}), samples=3)


def test_bad_names_are_refused_before_any_run(tmp_path):
    """Component, parameter and element names checked against the FMUs, with the closest names; no Ray
    started, no folder written."""
    config = toy(tmp_path)
    for params, message in (({"ad.B[1]": [1, 2]}, "no component named 'ad'; did you mean 'adm'"),
                            ({"adm.Bx[1]": [1, 2]}, "--param adm.Bx\\[1\\].*no parameter or input 'Bx\\[1\\]'; did you mean 'B'"),
                            ({"adm.B[7]": [1, 2]}, "out of range: 'B' has 6 elements"),
                            ({"adm.M[1]": [-1, 2]}, "-1 is out of the range")):
        with pytest.raises(ConfigError, match=message):
            sweep(config, params, out=tmp_path / "never")
    assert not (tmp_path / "never").exists() and not ray.is_initialized()
    done = subprocess.run([*COSOT, "sweep", str(config), "--param", "adm.Bx=1,2", "--no-build"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "did you mean 'B'" in done.stderr, done.stderr


# ------------------------------------------------------------------------------------ sweeps on a local Ray


def test_sweep_gives_the_traces_of_single_runs(ray_session, tmp_path):
    """8 variants of the walking loop (pg, stabilizer, sot, robot) on 2 workers: each worker loads the four
    FMUs once, and every variant's traces are those of a single run, bit for bit (the API's, and `cosot run`'s
    for two of them); the robot falls after a 0.6 m step (with the stiffer CoM admittance before 3 s), a row
    like the others."""
    bar = io.StringIO()
    params = {"pg.initial_footprints[1]": [0.0, 0.1, 0.2, 0.6], "stabilizer.com_admittance": "4:5:2"}
    df = sweep(WALK, params, workers=2, out=tmp_path / "sweep", stop_time=3.0, progress=bar)
    assert len(df) == 8 and list(df["variant"]) == list(range(8))
    assert set(df["status"][:6]) == {"ok"} and df["status"].iloc[7] == "fell", df[["status", "error"]]
    assert df["fell_at"].iloc[7] > 1.6 and np.isnan(df["fell_at"].iloc[0])
    assert df["walking.steps_taken"].iloc[2] >= 1 and "8/8" in bar.getvalue()
    assert df.equals(pq.read_table(tmp_path / "sweep" / "sweep.parquet").to_pandas())
    # FMUs reused: each of the 2 workers loaded the 4 FMUs for its first variant, none after
    assert df["worker"].nunique() == 2
    for _, rows in df.groupby("worker"):
        assert list(rows["fmus_loaded"]) == [4] + [0] * (len(rows) - 1)
    system = load_system(WALK)
    for k, row in df.iterrows():
        values = {name: float(row[name]) for name in params}
        single = system.run(tmp_path / f"single{k}", set=values, stop_time=3.0, reports="none")
        assert single.status == row["status"]
        assert_identical(tmp_path / "sweep" / row["run"], tmp_path / f"single{k}")
        assert json.loads((tmp_path / "sweep" / row["run"] / "variant.json").read_text())["parameters"] == values
    for k in (1, 7):
        row = df.iloc[k]
        sets = [f"--set={name}={float(row[name])!r}" for name in params]
        done = subprocess.run([*COSOT, "run", str(WALK), *sets, "--stop-time", "3", "--no-build", "--quiet",
                               "--out", str(tmp_path / f"cli{k}")], capture_output=True, text=True)
        assert done.returncode in (0, 3), done.stderr                 # 3: the robot fell
        assert_identical(tmp_path / "sweep" / row["run"], tmp_path / f"cli{k}")
    spec = json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert spec["status"] == "complete" and spec["finished"] == 8
    assert spec["counts"] == df["status"].value_counts().to_dict()


def test_failing_variants_are_rows_and_the_others_complete(ray_session, tmp_path):
    """M = 1e-6 blows the admittance up (an FMU error mid-run), M = 0 is out of its range (refused before
    it runs): failed rows with their messages; the other variants complete, identical to single runs, the
    ones after a failure on fresh FMUs."""
    config = toy(tmp_path)
    params = {"adm.M[1]": [8, 1e-6, 0, 4], "adm.B[1]": [40, 80]}
    df = sweep(config, params, workers=2, out=tmp_path / "sweep", progress=False)
    by = {(r["adm.M[1]"], r["adm.B[1]"]): r for _, r in df.iterrows()}
    assert len(df) == 8 and df["status"].value_counts().to_dict() == {"ok": 4, "error": 4}
    for b in (40, 80):
        assert "failed in doStep" in by[(1e-6, b)]["error"] and by[(1e-6, b)]["simulated_time"] > 0.5
        assert "0 is out of the range of 'M[1]'" in by[(0, b)]["error"]
    system = load_system(config)
    for _, row in df[df["status"] == "ok"].iterrows():
        out = tmp_path / f"single{row['variant']}"
        system.run(out, set={"adm.M[1]": row["adm.M[1]"], "adm.B[1]": row["adm.B[1]"]}, reports="none")
        assert_identical(tmp_path / "sweep" / row["run"], out)
        assert row["interaction.force_max"] > 0 and row["interaction.displacement_max"] > 0


@pytest.fixture(scope="module")
def fault_fmu(tmp_path_factory):
    """tests/test_fault_injection.py's clock that segfaults or hangs on request."""
    from test_fault_injection import fault_entity

    from cosot.fmus.build import build

    return build(fault_entity(), root=tmp_path_factory.mktemp("fault-build")).fmi3


def test_a_crash_and_a_hang_are_rows_too(ray_session, tmp_path, fault_fmu):
    """An FMU that segfaults kills its worker's process: the row says crashed (what the crash report wrote)
    and a new worker takes the next variants; one that hangs past timeout_step is a timeout row. The
    variants around them complete."""
    from test_fault_injection import write_config

    config = write_config(tmp_path, fault_fmu, stop=1.0)
    df = sweep(config, {"fault.mode": [0, 1, 3, 0, 0, 0]}, workers=2, timeout_step=0.5, out=tmp_path / "sweep",
               progress=False)
    assert list(df["status"]) == ["ok", "crashed", "timeout", "ok", "ok", "ok"], df[["status", "error"]]
    assert "SIGSEGV" in df["error"][1] and "did not return from doStep" in df["error"][2]
    assert df["worker"].dropna().nunique() == 2 and df["worker"].isna()[1]  # the crashed one was replaced
    assert all(df["simulated_time"][k] == pytest.approx(1.0) for k in (0, 3, 4, 5))


# ------------------------------------------------------------------------------------------------- Ctrl-C


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(ppid, []).append(int(entry))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_ctrl_c_keeps_the_finished_rows(tmp_path):
    """`cosot sweep` on its own local Ray, interrupted (SIGINT) once rows are written: exit 130, every
    finished row kept, the Ray processes it started gone."""
    config = toy(tmp_path, stop=19.0)
    out = tmp_path / "sweep"
    proc = subprocess.Popen([*COSOT, "sweep", str(config), "--param", "adm.B[1]=uniform:40:120", "--samples", "40",
                             "--seed", "3", "--workers", "2", "--out", str(out), "--no-build", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    ray_processes: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            ray_processes |= _descendants(proc.pid)
            try:
                if pq.read_metadata(out / "sweep.parquet").num_rows >= 2:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.1)
        else:
            pytest.fail("no rows written in 60 s")
        ray_processes |= _descendants(proc.pid)
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    table = pq.read_table(out / "sweep.parquet").to_pandas()
    spec = json.loads((out / "sweep.json").read_text())
    assert 2 <= len(table) < 40 and set(table["status"]) == {"ok"}
    assert spec["status"] == "interrupted" and spec["finished"] == len(table) and "interrupted" in err
    draws = [v["adm.B[1]"] for v in expand(normalize({"adm.B[1]": "uniform:40:120"}), 40, 3)]
    assert [draws[k] for k in table["variant"]] == list(table["adm.B[1]"])
    assert ray_processes, "the sweep started no Ray processes"
    deadline = time.monotonic() + 20
    while any(_alive(p) for p in ray_processes) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [p for p in ray_processes if _alive(p)], "Ray processes left running"
