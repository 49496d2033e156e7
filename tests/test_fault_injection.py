"""Fault injection: every way a run can end leaves a run folder that reads (issue 15, item 1).

An FMU built here (tests/faults/fault.c, through cosot's own builder) is a clock that can be told, by its
parameters, to segfault, abort, hang or return Error in the doStep from t >= `at`. `cosot run` is then
killed with SIGKILL, SIGTERM and SIGINT at seeded random points of runs that flush every few rows (so a
good share of the kills land inside a block flush). Each time, the traces read with pyarrow and hold
every row, contiguous from t = 0 (the clock output equals the time column row by row): up to the last
flushed block after SIGKILL or a crash, every recorded row after anything the process survives.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosot.fmus.build import build
from cosot.models.entity import CKernel, Entity, Parameter, Port
from cosot.orchestrator.api import load_system
from cosot.orchestrator.recorder import Recorder, RunFolderError, read_summary, read_traces

MODES = {"none": 0, "segfault": 1, "abort": 2, "hang": 3, "error": 4}
H = 0.001
AT = 0.5
COSOT = [sys.executable, "-m", "cosot.orchestrator.cli"]


def fault_entity() -> Entity:
    return Entity(
        name="fault", description="a clock that fails on request (fault injection)", inputs=(),
        outputs=(Port("clock", 1, "s", "the time at the end of the last step"), Port("twice", 1, "s")),
        parameters=(Parameter("mode", 1, "", start=0.0, min=0.0, max=4.0,
                              description="0 none, 1 segfault, 2 abort, 3 hang, 4 Error"),
                    Parameter("at", 1, "s", start=AT, description="from this time on")),
        kernel=CKernel("cs_fault_kernel", sources=(Path(__file__).resolve().parent / "faults" / "fault.c",),
                       n_states=1),
        default_step=H, default_stop=1.0)


@pytest.fixture(scope="module")
def fault_fmu(tmp_path_factory):
    return build(fault_entity(), root=tmp_path_factory.mktemp("fault-build")).fmi3


def write_config(folder: Path, fmu: Path, mode: str = "none", stop: float = 2.0, fmt: str = "parquet",
                 name: str = "faulty") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(f"""
[system]
name = "{name}"
stop_time = {stop}
step = {H}
[[components]]
name = "fault"
fmu = "{fmu}"
[components.parameters]
mode = {MODES[mode]}
at = {AT}
[record]
format = "{fmt}"
rerun = false
""")
    return path


def env(block: int) -> dict:
    return {**os.environ, "COSOT_RECORD_BLOCK": str(block)}


def assert_contiguous(table) -> int:
    """Rows from t = 0, one per step, no gap, no duplicate; the clock output is the time. Returns the count."""
    times = table.column("time").to_numpy()
    n = len(times)
    np.testing.assert_allclose(times, np.arange(n) * H, rtol=0, atol=1e-9)
    np.testing.assert_allclose(table.column("fault.clock").to_numpy(), times, rtol=0, atol=1e-9)
    return n


# ------------------------------------------------------------------ the FMU's own faults


@pytest.mark.parametrize("mode, code, status", [
    ("segfault", -signal.SIGSEGV, "crashed"),
    ("abort", -signal.SIGABRT, "crashed"),
    ("error", 1, "error"),
    ("hang", 124, "timeout"),
])
def test_an_fmu_fault_ends_the_run_with_its_status_and_the_traces(fault_fmu, tmp_path, mode, code, status):
    block = 64
    out = tmp_path / "run"
    config = write_config(tmp_path, fault_fmu, mode)
    start = time.monotonic()
    proc = subprocess.run([*COSOT, "run", str(config), "--out", str(out), "--no-build", "--timeout-step", "0.3"],
                          capture_output=True, text=True, env=env(block), timeout=60)
    assert proc.returncode == code, proc.stdout + proc.stderr
    assert time.monotonic() - start < 10
    assert "Traceback" not in proc.stderr
    summary = read_summary(out)
    assert summary["status"] == status
    assert summary["error"]["component"] == "fault"
    assert summary["error"]["time"] == pytest.approx(AT)
    recorded = int(round(AT / H)) + 1  # rows at t = 0, h, ..., AT
    n = assert_contiguous(read_traces(out))
    if status == "crashed":  # the process died: the blocks flushed before
        assert summary["signal_name"] == {"segfault": "SIGSEGV", "abort": "SIGABRT"}[mode]
        assert f"cosot: killed by {summary['signal_name']} in component \"fault\"" in proc.stderr
        assert n == recorded // block * block
        assert pq.read_table(out / "traces.parts").num_rows == n  # plain pyarrow reads the parts folder
    else:
        assert n == recorded and (out / "traces.parquet").exists() and not (out / "traces.parts").exists()
        assert summary["simulated_time"] == pytest.approx(AT)
    if status == "timeout":
        assert "did not return from doStep within 0.3 s" in proc.stderr


@pytest.mark.parametrize("signum, code, status", [(signal.SIGINT, 130, "interrupted"),
                                                  (signal.SIGTERM, 143, "terminated")])
def test_a_signal_ends_a_run_hanging_in_an_fmu_within_a_second(fault_fmu, tmp_path, signum, code, status):
    out = tmp_path / "run"
    proc = subprocess.Popen([*COSOT, "run", str(write_config(tmp_path, fault_fmu, "hang")), "--out", str(out),
                             "--no-build"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(64))
    deadline = time.monotonic() + 30
    while not (out / "traces.parts" / "part-000006.parquet").exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)  # in the hanging doStep by now
    sent = time.monotonic()
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 3
    assert proc.returncode == code, stdout + stderr
    summary = read_summary(out)
    assert summary["status"] == status and summary["error"]["component"] == "fault"
    assert "did not return from doStep" in summary["error"]["message"]
    assert assert_contiguous(read_traces(out)) == int(round(AT / H)) + 1


@pytest.mark.parametrize("loop", ["c", "python"])
def test_api_timeout_step(fault_fmu, tmp_path, monkeypatch, loop):
    """The API's keyword, with either step loop: the run comes back with status timeout naming the
    component (the hanging call stays behind, asleep)."""
    monkeypatch.setenv("COSOT_MASTER_LOOP", loop)
    start = time.monotonic()
    result = load_system(write_config(tmp_path, fault_fmu, "hang")).run(tmp_path / "run", timeout_step=0.2,
                                                                        reports="none")
    assert time.monotonic() - start < 5
    assert result.status == "timeout" and result.error.component == "fault"
    assert len(result.time) == int(round(AT / H)) + 1
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "timeout"
    assert assert_contiguous(read_traces(tmp_path / "run")) == len(result.time)


# ------------------------------------------------------------------ kills at random points


def test_kills_at_random_points_keep_every_flushed_row(fault_fmu, tmp_path):
    """54 kills (18 each of SIGKILL, SIGTERM, SIGINT), seeded, of runs flushing every 8 rows."""
    rng = random.Random(15)
    block = 8
    config = write_config(tmp_path, fault_fmu, "none", stop=1e6)
    kills = [signal.SIGKILL, signal.SIGTERM, signal.SIGINT] * 18
    rng.shuffle(kills)
    seen = {"flushes": 0, "torn": 0}
    for k, signum in enumerate(kills):
        out = tmp_path / f"run{k}"
        proc = subprocess.Popen([*COSOT, "run", str(config), "--out", str(out), "--no-build"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(block))
        deadline = time.monotonic() + 30
        while not (out / "traces.parts" / "part-000000.parquet").exists() and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.15))
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=30)
        what = f"kill {k} ({signal.Signals(signum).name}): {stdout} {stderr}"
        table = read_traces(out)
        n = assert_contiguous(table)
        summary = read_summary(out)
        if signum == signal.SIGKILL:
            assert proc.returncode == -signal.SIGKILL, what
            assert summary["status"] == "killed", what
            assert n % block == 0, what  # whole blocks only, none torn
            assert pq.read_table(out / "traces.parts").num_rows == n, what
            seen["torn"] += any((out / "traces.parts").glob(".*.tmp"))  # killed inside a block's write
        else:
            assert proc.returncode == {signal.SIGTERM: 143, signal.SIGINT: 130}[signum], what
            assert summary["status"] == {signal.SIGTERM: "terminated", signal.SIGINT: "interrupted"}[signum], what
            assert n == int(round(summary["simulated_time"] / H)) + 1, what  # every recorded row
            assert pq.read_table(out / "traces.parquet").num_rows == n and not (out / "traces.parts").exists()
            assert "Traceback" not in stderr, what
        seen["flushes"] += n // block
    assert seen["flushes"] > 54
    print(f"kills: {len(kills)}, blocks flushed {seen['flushes']}, SIGKILLs inside a block write {seen['torn']}")
    assert seen["torn"] >= 3  # some SIGKILLs landed inside a flush, and the torn part was left out
    # a folder whose run was killed holds a stale lock: refused as not empty, taken with --force
    killed = tmp_path / f"run{kills.index(signal.SIGKILL)}"
    assert (killed / "run.lock").exists()
    refused = subprocess.run([*COSOT, "run", str(config), "--out", str(killed), "--no-build", "--stop-time", "0.01"],
                             capture_output=True, text=True)
    assert refused.returncode == 2 and "not empty" in refused.stderr
    forced = subprocess.run([*COSOT, "run", str(config), "--out", str(killed), "--no-build", "--stop-time", "0.01",
                             "--force"], capture_output=True, text=True)
    assert forced.returncode == 0, forced.stderr
    assert assert_contiguous(read_traces(killed)) == 11 and not (killed / "traces.parts").exists()


# ------------------------------------------------------------------ the run folder


def test_a_used_run_folder_is_refused_unless_forced(fault_fmu, tmp_path):
    config = write_config(tmp_path, fault_fmu, "none", stop=0.2)
    out = tmp_path / "run"
    first = subprocess.run([*COSOT, "run", str(config), "--out", str(out), "--no-build"], capture_output=True,
                           text=True)
    assert first.returncode == 0, first.stderr
    before = (out / "summary.json").read_bytes(), (out / "traces.parquet").read_bytes()
    again = subprocess.run([*COSOT, "run", str(config), "--out", str(out), "--no-build", "--stop-time", "0.1"],
                           capture_output=True, text=True)
    assert again.returncode == 2
    assert again.stderr.count("\n") == 1 and "not empty" in again.stderr and "--force" in again.stderr
    assert ((out / "summary.json").read_bytes(), (out / "traces.parquet").read_bytes()) == before
    forced = subprocess.run([*COSOT, "run", str(config), "--out", str(out), "--no-build", "--stop-time", "0.1",
                             "--force"], capture_output=True, text=True)
    assert forced.returncode == 0, forced.stderr
    assert assert_contiguous(read_traces(out)) == 101 and read_summary(out)["status"] == "ok"
    with pytest.raises(RunFolderError, match="not empty"):  # the API the same
        load_system(config).run(out)
    assert load_system(config).run(out, force=True, reports="none").status == "ok"
    assert not (out / "run.lock").exists()


def test_a_folder_in_use_is_refused_even_forced(fault_fmu, tmp_path):
    config = write_config(tmp_path, fault_fmu, "none", stop=1e6)
    out = tmp_path / "run"
    proc = subprocess.Popen([*COSOT, "run", str(config), "--out", str(out), "--no-build"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while not (out / "traces.parts").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        second = subprocess.run([*COSOT, "run", str(config), "--out", str(out), "--no-build", "--force"],
                                capture_output=True, text=True)
        assert second.returncode == 2 and "in use by another run" in second.stderr, second.stderr
        assert read_summary(out)["status"] == "running"
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    assert proc.returncode == 130 and read_summary(out)["status"] == "interrupted"


def _freeze(path: Path, frozen: bool) -> bool:
    """Make a folder unwritable (chattr +i, which binds root too; else chmod); False when impossible."""
    if os.geteuid() != 0:
        os.chmod(path, 0o500 if frozen else 0o755)
        return True
    return subprocess.run(["chattr", "+i" if frozen else "-i", str(path)], capture_output=True).returncode == 0


def test_a_folder_that_turns_unwritable_keeps_its_traces_and_summary(fault_fmu, tmp_path):
    config = write_config(tmp_path, fault_fmu, "none", stop=1e6)
    out = tmp_path / "run"
    proc = subprocess.Popen([*COSOT, "run", str(config), "--out", str(out), "--no-build"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(64))
    frozen = []
    try:
        deadline = time.monotonic() + 30
        while not (out / "traces.parts" / "part-000002.parquet").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        for path in (out / "traces.parts", out):
            if not _freeze(path, True):
                pytest.skip("cannot make a folder unwritable here")
            frozen.append(path)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        for path in frozen:
            _freeze(path, False)
    assert proc.returncode == 1, stdout + stderr
    assert "cannot write the traces" in stderr and "Traceback" not in stderr
    summary = read_summary(out)
    assert summary["status"] == "error" and "cannot write the traces" in summary["error"]["message"]
    n = assert_contiguous(read_traces(out))
    assert n >= 3 * 64 and n % 64 == 0


def test_a_folder_that_turns_unwritable_after_the_run_skips_the_post_run(fault_fmu, tmp_path):
    """The folder may turn unwritable between the run's end and its post-run steps (the walking figures,
    the reports): those are skipped without a traceback, and summary.json stays the run's own."""
    from cosot.orchestrator.api import load_system
    from cosot.orchestrator.postrun import finish_run_folder

    out = tmp_path / "run"
    result = load_system(write_config(tmp_path, fault_fmu, "none", stop=0.5)).run(out, reports="none")
    assert result.status == "ok", result.error
    before = (out / "summary.json").read_bytes()
    if not _freeze(out, True):
        pytest.skip("cannot make a folder unwritable here")
    try:
        assert finish_run_folder(out, result, mode="background") == (None, [])
    finally:
        _freeze(out, False)
    assert (out / "summary.json").read_bytes() == before
    assert not list(out.glob(".*.tmp"))


# ------------------------------------------------------------------ CSV


def test_csv_header_round_trips_any_name(tmp_path):
    names = ["a.plain", 'b.with,comma', 'c.with\nnewline', 'd.with"quote"', "e.with, \"all\"\r\nof them"]
    V = np.arange(10.0)
    rec = Recorder(tmp_path, names, np.array([1, 2, 3, 4, 5]), "csv")
    for r in range(5):
        rec.record(r * H, V + r)
    rec.close()
    table = read_traces(tmp_path)
    assert table.column_names == ["time", *names]
    np.testing.assert_array_equal(table.column(names[4]).to_numpy(), 5 + np.arange(5.0))
    import csv

    with open(tmp_path / "traces.csv", newline="") as f:
        assert next(csv.reader(f)) == ["time", *names]
    with open(tmp_path / "traces.csv", "a") as f:  # a row torn by a kill is not a row
        f.write("0.005,1,2")
    assert read_traces(tmp_path).num_rows == 5


def test_csv_run_killed_keeps_its_flushed_rows(fault_fmu, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([*COSOT, "run", str(write_config(tmp_path, fault_fmu, "none", stop=1e6, fmt="csv")),
                             "--out", str(out), "--no-build"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env(16))
    deadline = time.monotonic() + 30
    while not (out / "traces.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)
    proc.kill()
    proc.communicate()
    n = assert_contiguous(read_traces(out))
    assert n >= 16
