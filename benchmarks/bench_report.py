"""The validation report of walk_forward (issue 14): its size and the time to write it, against the budget
(5 MB, 3 s), and what the background process spends after a `cosot run` (recording, scene, report)."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "walk_forward"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(ROOT / "configs/walk_forward.toml"),
                        "--out", str(out), "--no-build", "--wait"], check=True, capture_output=True)
        command = time.perf_counter() - t0
        background = json.loads((out / "reports.json").read_text())["seconds"]
        # the report alone, in a fresh process as the background one runs it (imports included)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cosot.reports.report", str(out), "-o", str(out / "again.html")],
                       check=True, capture_output=True)
        alone = time.perf_counter() - t0
        from cosot.reports.report import write_report

        write_report(out, out / "warm.html")
        t0 = time.perf_counter()
        write_report(out, out / "warm.html")
        warm = time.perf_counter() - t0
        size = (out / "report.html").stat().st_size
    print(f"walk_forward report.html: {size / 1e6:.2f} MB (budget 5 MB, ratio {size / 5e6:.2f})")
    print(f"  written in {alone:.2f} s by a fresh process, imports included (budget 3 s, ratio {alone / 3:.2f}); "
          f"{warm:.2f} s with matplotlib loaded")
    print(f"  cosot run --wait {command:.2f} s in all; the background process (recording, scene, report) {background:.2f} s")
    return 0 if size <= 5e6 and alone <= 3.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
