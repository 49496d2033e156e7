"""cosot sweep --address (issue 17): a sweep joins a Ray cluster it did not start and leaves it running.

The cluster is a Ray head started here on loopback (`ray start --head`), stopped by `ray stop` at the end.
`ray stop` ends every Ray process of this machine's user, so this module runs no Ray of its own beside it
(tests/test_sweep.py's session is closed by then).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from cosot.orchestrator.api import load_system

from test_sweep import COSOT, assert_identical, toy

RAY = str(Path(sys.executable).parent / "ray")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_address_reaches_a_ray_head_started_here(tmp_path):
    config = toy(tmp_path)
    port = _free_port()
    start = subprocess.run([RAY, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
                            "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats"],
                           capture_output=True, text=True, timeout=120)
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
    finally:
        subprocess.run([RAY, "stop"], capture_output=True, timeout=120)
