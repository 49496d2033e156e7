"""cosot sweep --address (issue 17): a sweep joins a Ray cluster it did not start and leaves it running.

The cluster is a Ray head started here on loopback (`ray start --head`, in a temporary folder of its own),
stopped at the end by ending the processes of that folder's session. Not by `ray stop`: that ends every Ray
process of this machine's user, any other sweep running beside the tests included (a study running while the
suite ran was lost that way).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from cosot.orchestrator.api import load_system

from test_sweep import COSOT, _alive, assert_identical, toy

RAY = str(Path(sys.executable).parent / "ray")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes_of(folder: str) -> list[int]:
    """The processes of the Ray session in ``folder``: those whose command line names it (raylet, GCS, workers,
    monitors) and those whose environment names that raylet (its agents, which rename their command line)."""
    found, raylets = [], set()
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
            except OSError:
                continue
            if folder.encode() in cmdline:
                found.append(int(entry))
                if b"raylet" in cmdline.split(b"\0")[0]:
                    raylets.add(entry)
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) not in found:
            try:
                environ = Path(f"/proc/{entry}/environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if any(f"RAY_RAYLET_PID={pid}".encode() in environ for pid in raylets):
                found.append(int(entry))
    return found


def _stop_head(folder: str) -> None:
    """`ray stop` for the one head started in ``folder``: SIGTERM, then SIGKILL what is left after 10 s."""
    pids = set(_processes_of(folder))
    for sig, wait in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        for pid in pids:
            try:
                os.kill(pid, sig)
            except OSError:
                pass
        deadline = time.monotonic() + wait
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.2)
    assert not [p for p in pids if _alive(p)], f"Ray processes of {folder} left running"


def test_address_reaches_a_ray_head_started_here(tmp_path):
    config = toy(tmp_path)
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="rayh", dir="/tmp")   # short: Ray's socket paths live below it
    start = subprocess.run([RAY, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
                            "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats",
                            "--temp-dir", temp], capture_output=True, text=True, timeout=120)
    try:
        assert start.returncode == 0, start.stdout + start.stderr
        out = tmp_path / "sweep"
        done = subprocess.run([*COSOT, "sweep", str(config), "--param", "adm.B[1]=40,80,120",
                               "--address", f"127.0.0.1:{port}", "--out", str(out), "--no-build"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
        assert "3/3 variants" in done.stdout and "on 2 workers" in done.stdout, done.stdout
        table = pq.read_table(out / "sweep.parquet").to_pandas()
        spec = json.loads((out / "sweep.json").read_text())
        assert list(table["status"]) == ["ok"] * 3 and spec["address"] == f"127.0.0.1:{port}"
        assert np.allclose(table["adm.B[1]"], [40, 80, 120])
        for _, row in table.iterrows():
            single = tmp_path / f"single{row['variant']}"
            load_system(config).run(single, set={"adm.B[1]": row["adm.B[1]"]}, reports="none")
            assert_identical(out / row["run"], single)
        # the cluster is still there after the sweep: it was not the sweep's to stop
        status = subprocess.run([RAY, "status", "--address", f"127.0.0.1:{port}"], capture_output=True, text=True,
                                timeout=60)
        assert status.returncode == 0, status.stdout + status.stderr
        assert len(_processes_of(temp)) >= 3, "the head's processes are not where the test looks for them"
    finally:
        _stop_head(temp)
        shutil.rmtree(temp, ignore_errors=True)
