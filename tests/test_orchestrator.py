"""The orchestrator against FMPy and closed forms: single FMUs, orders, loops, events, failures."""

from __future__ import annotations

import json
import subprocess
import sys

import fmpy
import numpy as np
import pyarrow.parquet as pq
import pytest

from cosot.orchestrator.api import load_system
from cosot.orchestrator.system import ConfigError


def write(tmp_path, text, name="system.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("version", [2, 3])
def test_single_fmu_matches_fmpy_simulate_fmu(admittance_fmus, tmp_path, version):
    """Same FMU, same step, same start values: the same trace as fmpy.simulate_fmu, to 1e-12."""
    fmu = admittance_fmus.fmi2 if version == 2 else admittance_fmus.fmi3
    wrench = [3.0, -1.0, 0.5, 0.2, 0.1, -0.4]
    config = write(tmp_path, f"""
[system]
stop_time = 2.0
step = 0.005
[[components]]
name = "adm"
fmu = "{fmu}"
parameters = {{ wrench = {wrench}, B = [20, 20, 20, 2, 2, 2] }}
""")
    result = load_system(config).run()
    assert result.status == "ok"
    start = {"B": [20, 20, 20, 2, 2, 2], "wrench": wrench} if version == 3 else \
        {**{f"wrench[{i + 1}]": w for i, w in enumerate(wrench)}, **{f"B[{i + 1}]": b for i, b in
                                                                     enumerate([20, 20, 20, 2, 2, 2])}}
    ref = fmpy.simulate_fmu(str(fmu), start_values=start, stop_time=2.0, step_size=0.005, output_interval=0.005)
    assert len(result.time) == len(ref) == 401
    np.testing.assert_allclose(result.time, ref["time"], rtol=0, atol=1e-12)
    for i in range(6):
        name = f"displacement[{i + 1}]"
        theirs = ref[name] if version == 2 else ref["displacement"][:, i]
        np.testing.assert_allclose(result.traces[f"adm.{name}"], theirs, rtol=1e-12, atol=1e-15)


def _loop(toys, master):
    return f"""
[system]
stop_time = 1.0
step = 0.01
master = "{master}"
[[components]]
name = "integ"
fmu = "{toys['integ'].fmi2}"
parameters = {{ x0 = 1.0 }}
[[components]]
name = "gain"
fmu = "{toys['gain'].fmi3}"
parameters = {{ a = 2.0 }}
[[connections]]
from = "integ.y"
to = "gain.u"
[[connections]]
from = "gain.y"
to = "integ.u"
"""


def test_gauss_seidel_loop_has_the_closed_form(toys, tmp_path):
    """integ (no feedthrough) -> gain (feedthrough) -> integ: Gauss-Seidel steps the gain first,
    so x_{n+1} = (1 - h a) x_n: x_n = (1 - h a)^n."""
    result = load_system(write(tmp_path, _loop(toys, "gauss-seidel"))).run()
    assert result.summary["order"] == ["gain", "integ"]
    n = np.arange(len(result.time))
    np.testing.assert_allclose(result["integ.y"], (1 - 0.01 * 2.0) ** n, rtol=1e-13)


def test_jacobi_loop_lags_one_step(toys, tmp_path):
    """Jacobi: every component reads the values of the previous communication point:
    x_1 = (1 - h a) x_0 and x_{n+1} = x_n - h a x_{n-1}."""
    result = load_system(write(tmp_path, _loop(toys, "jacobi"))).run()
    x = [1.0, 1.0 - 0.02]
    while len(x) < len(result.time):
        x.append(x[-1] - 0.02 * x[-2])
    np.testing.assert_allclose(result["integ.y"], x, rtol=1e-13)


def _algebraic(toys, extra=""):
    return f"""
[system]
stop_time = 0.05
step = 0.01
{extra}
[[components]]
name = "a"
fmu = "{toys['affine'].fmi2}"
parameters = {{ k = 0.5, c = 1.0 }}
[[components]]
name = "b"
fmu = "{toys['affine'].fmi3}"
parameters = {{ k = 0.5, c = 0.0 }}
[[connections]]
from = "a.y"
to = "b.u"
[[connections]]
from = "b.y"
to = "a.u"
"""


def test_algebraic_loop_is_reported_with_its_cycle(toys, tmp_path):
    with pytest.raises(ConfigError, match=r"algebraic loop: a\.u -> a\.y -> b\.u -> b\.y -> a\.u"):
        load_system(write(tmp_path, _algebraic(toys))).run()


def test_algebraic_loop_solved_by_fixed_point_iteration(toys, tmp_path):
    """a.y = 0.5 b.y + 1, b.y = 0.5 a.y: the fixed point is a.y = 4/3, b.y = 2/3."""
    result = load_system(write(tmp_path, _algebraic(toys, 'algebraic_loops = "iterate"\ntolerance = 1e-13'))).run()
    assert result.status == "ok", result.error
    assert result["a.y"][-1] == pytest.approx(4 / 3, rel=1e-11)
    assert result["b.y"][-1] == pytest.approx(2 / 3, rel=1e-11)
    assert result.summary["fixed_point_iterations"] > 5


def test_event_unplugs_and_replugs_at_the_right_step(toys, tmp_path):
    """clock -> gain; at t >= 0.3 the connection is unplugged (the input keeps its last value),
    at t >= 0.6 plugged again. The condition is checked after each macro step; actions apply to the next."""
    config = write(tmp_path, f"""
[system]
stop_time = 1.0
step = 0.1
[[components]]
name = "clock"
fmu = "{toys['clock'].fmi2}"
[[components]]
name = "gain"
fmu = "{toys['gain'].fmi2}"
parameters = {{ a = -1.0 }}
[[connections]]
from = "clock.y"
to = "gain.u"
[[events]]
name = "release"
when = "clock.y > 0.25"
unplug = ["clock.y -> gain.u"]
[[events]]
name = "grab"
when = "time > 0.55 and clock.y > 0.55"
plug = [{{ from = "clock.y", to = "gain.u" }}]
""")
    result = load_system(config).run()
    assert result.status == "ok", result.error
    t, y = result.time, result["gain.y"]
    # gain is stepped after the clock (Gauss-Seidel), so it reads the clock's new value: y(t) = t
    expected = np.where((t > 0.35) & (t < 0.65), 0.3, t)
    np.testing.assert_allclose(y, expected, atol=1e-12)
    assert result.summary["events"]["release"] == [pytest.approx(0.3)]
    assert result.summary["events"]["grab"] == [pytest.approx(0.6)]


def test_event_sets_a_parameter(toys, tmp_path):
    config = write(tmp_path, f"""
[system]
stop_time = 0.5
step = 0.1
[[components]]
name = "clock"
fmu = "{toys['clock'].fmi3}"
[[components]]
name = "gain"
fmu = "{toys['gain'].fmi3}"
parameters = {{ a = -1.0 }}
[[connections]]
from = "clock.y"
to = "gain.u"
[[events]]
when = "clock.y > 0.25"
set = {{ "gain.a" = -10.0 }}
""")
    result = load_system(config).run()
    np.testing.assert_allclose(result["gain.y"], [0.0, 0.1, 0.2, 0.3, 4.0, 5.0], atol=1e-12)


def test_multi_rate_component_steps_every_k_macro_steps(toys, tmp_path):
    config = write(tmp_path, f"""
[system]
stop_time = 0.1
step = 0.01
[[components]]
name = "slow"
fmu = "{toys['clock'].fmi2}"
step = 0.03
[[components]]
name = "fast"
fmu = "{toys['clock'].fmi2}"
""")
    result = load_system(config).run()
    np.testing.assert_allclose(result["fast.y"], result.time, atol=1e-12)
    # the slow clock publishes t + 3h at the macro steps where it steps, and holds in between
    np.testing.assert_allclose(result["slow.y"][:7], [0, 0.03, 0.03, 0.03, 0.06, 0.06, 0.06], atol=1e-12)


def test_failure_mid_run_keeps_the_run_folder(toys, tmp_path):
    """An FMU error at t = 0.5 s: the run stops, names the component, the time and the FMU's log,
    and leaves traces up to 0.5 s in a readable folder."""
    config = write(tmp_path, f"""
[system]
stop_time = 1.0
step = 0.01
[[components]]
name = "bad"
fmu = "{toys['fails'].fmi2}"
[[components]]
name = "clock"
fmu = "{toys['clock'].fmi3}"
""")
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(config), "--out", str(out),
                           "--no-build", "--wait"], capture_output=True, text=True)   # --wait: for recording.rrd
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "component 'bad'" in proc.stderr and "t = 0.49" in proc.stderr and "not finite" in proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error"
    assert summary["error"]["component"] == "bad" and summary["error"]["time"] == pytest.approx(0.49)
    assert "not finite" in summary["error"]["fmu_log"]
    table = pq.read_table(out / "traces.parquet")
    times = table.column("time").to_numpy()
    assert times[-1] == pytest.approx(0.49) and len(times) == 50
    np.testing.assert_allclose(table.column("clock.y").to_numpy(), times, atol=1e-12)
    assert (out / "system.toml").exists() and (out / "recording.rrd").stat().st_size > 0


def test_run_folder_contents_and_determinism(toys, tmp_path):
    config = write(tmp_path, _loop(toys, "gauss-seidel"))
    a = load_system(config).run(tmp_path / "a")
    b = load_system(config).run(tmp_path / "b")
    ta, tb = pq.read_table(tmp_path / "a" / "traces.parquet"), pq.read_table(tmp_path / "b" / "traces.parquet")
    assert ta.equals(tb)
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    for key in ("versions", "status", "simulated_time", "wall_time", "wall_time_per_component", "wall_time_master"):
        assert key in summary
    assert set(summary["wall_time_per_component"]) == {"integ", "gain"}
    assert np.array_equal(a["integ.y"], b["integ.y"])


def test_csv_recording_and_signal_selection(toys, tmp_path):
    text = _loop(toys, "gauss-seidel") + '\n[record]\nsignals = ["integ.*"]\nformat = "csv"\ninterval = 0.1\n'
    result = load_system(write(tmp_path, text)).run(tmp_path / "run")
    header = (tmp_path / "run" / "traces.csv").read_text().splitlines()[0]
    assert header == "time,integ.y"
    assert list(result.traces) == ["integ.y"] and len(result.time) == 11


def test_cli_overrides(toys, tmp_path):
    config = write(tmp_path, _loop(toys, "gauss-seidel"))
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(config), "--out",
                           str(tmp_path / "r"), "--set", "gain.a=1.0", "--stop-time", "0.5", "--step", "0.05",
                           "--master", "jacobi", "--no-build"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    table = pq.read_table(tmp_path / "r" / "traces.parquet")
    assert table.num_rows == 11
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["master"] == "jacobi" and summary["step"] == 0.05


def test_graph_command_writes_dot(toys, tmp_path):
    config = write(tmp_path, _loop(toys, "gauss-seidel"))
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "graph", str(config)],
                          capture_output=True, text=True)
    assert proc.returncode == 0
    assert '"integ" -> "gain" [label="y -> u"]' in proc.stdout and proc.stdout.startswith("digraph")


def test_c_and_python_step_loops_give_identical_traces(toys, tmp_path, monkeypatch):
    """The C macro step (orchestrator/native/stepper.c) and the Python loop are the same algorithm."""
    config = write(tmp_path, _loop(toys, "gauss-seidel"))
    jacobi = write(tmp_path, _loop(toys, "jacobi"), "jacobi.toml")
    results = {}
    for loop in ("c", "python"):
        monkeypatch.setenv("COSOT_MASTER_LOOP", loop)
        results[loop] = [load_system(c).run() for c in (config, jacobi)]
        assert all(r.summary["step_loop"] == loop for r in results[loop])
    for a, b in zip(results["c"], results["python"]):
        assert a.traces.keys() == b.traces.keys()
        for name in a.traces:
            assert np.array_equal(a[name], b[name]), name


def test_ctrl_c_stops_the_run_and_keeps_what_was_recorded(toys, tmp_path):
    import signal
    import time

    config = write(tmp_path, f"""
[system]
stop_time = 100000.0
step = 0.001
[[components]]
name = "clock"
fmu = "{toys['clock'].fmi2}"
""")
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(config), "--out", str(out),
                             "--no-build"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out / "traces.parts").exists() and time.time() < deadline:  # the first block is written
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    table = pq.read_table(out / "traces.parquet")
    assert table.num_rows >= 2048
    np.testing.assert_allclose(table.column("clock.y").to_numpy(), table.column("time").to_numpy(), atol=1e-9)


def test_info_and_export_ssp_commands(toys, tmp_path):
    info = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "info", str(toys["gain"].fmi2)],
                          capture_output=True, text=True)
    assert info.returncode == 0 and "gain: FMI 2.0 co-simulation" in info.stdout and "a (-) = 2" in info.stdout
    config = tmp_path / "loop.toml"
    config.write_text(_loop(toys, "jacobi").replace(str(toys["gain"].fmi3), str(toys["gain"].fmi2)))
    out = tmp_path / "loop.ssp"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "export-ssp", str(config), str(out),
                           "--no-build"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    a, b = load_system(config).run(), load_system(out).run()
    np.testing.assert_array_equal(a["integ.y"], b["integ.y"])
