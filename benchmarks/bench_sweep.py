"""Sweeps on Ray (issue 17): variants per second on 1 and 2 workers, and what a variant costs in a sweep
against a warm single run's step loop.

The variants: configs/walk_forward.toml (the 18 s walk: pg, stabilizer, sot, robot), its stabilizer's CoM
admittance swept over N values (`cosot sweep configs/walk_forward.toml --param
stabilizer.com_admittance=4:6:N`). One local Ray session (2 CPUs) serves both sweeps: its start-up (4-5 s,
once per `cosot sweep`) is nobody's variant.

* variants per second: N / the sweep's wall time (actors started, each worker's FMUs loaded once, every
  variant run and written into its run folder, the table written), with 1 and with 2 workers;
  2 workers against 1 -- target >= 1.7x on this 2-core machine;
* cost per variant: in the 1-worker sweep, the time between two consecutive finished variants (the median;
  the first variant, which loads the FMUs, excluded), against the step loop (summary.json's
  wall_time_loop) of a warm single run of the same variant (`load_system(...).run(out)`, after a warm-up:
  FMUs extracted, the initialization cache hit) -- target <= 1.1x. A sweep's variant is that loop plus
  what a run does around it: the plan around the kept instances, their reset and initialization (the
  robot's settled state from the initialization cache), the run folder (traces.parquet, summary.json with
  the walking figures, the config copy).

Each figure is the best of REPEAT sweeps (or runs), 1 and 2 workers alternating (timing on a shared
machine is noisy).
"""

from __future__ import annotations

import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "walk_forward.toml"
N = 16
REPEAT = 2
PARAM = "stabilizer.com_admittance"


def main() -> int:
    print(describe())
    import subprocess

    import ray

    from cosot.orchestrator.api import load_system
    from cosot.orchestrator.sweep import sweep

    subprocess.run([str(Path(sys.executable).parent / "cosot"), "build", "robot", "pg", "stabilizer", "sot"],
                   cwd=ROOT, check=True, capture_output=True)
    values = [4.0 + 2.0 * k / (N - 1) for k in range(N)]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        system = load_system(CONFIG)
        loops = []
        for k in range(REPEAT + 1):                       # the first is the warm-up
            r = system.run(tmp / f"single{k}", set={PARAM: values[1]}, reports="none")
            assert r.status == "ok", r.error
            if k:
                loops.append(r.summary["wall_time_loop"])
            shutil.rmtree(tmp / f"single{k}")
        t0 = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
        print(f"Ray start-up: {time.perf_counter() - t0:.1f} s (once per cosot sweep, not counted below)")
        rate = {1: [], 2: []}
        cost, inside = [], []
        load0 = os.getloadavg()[0]
        try:
            for k in range(REPEAT):
                for workers in (1, 2):
                    out = tmp / f"sweep{workers}-{k}"
                    t0 = time.perf_counter()
                    df = sweep(CONFIG, {PARAM: values}, workers=workers, out=out, progress=False)
                    wall = time.perf_counter() - t0
                    assert list(df["status"]) == ["ok"] * N, df[["status", "error"]]
                    rate[workers].append(N / wall)
                    if workers == 1:
                        done = sorted(df["finished_at"])
                        cost.append(statistics.median(b - a for a, b in zip(done[1:], done[2:])))
                        inside.append(statistics.median(df["wall_time_loop"][1:]))
                    shutil.rmtree(out)
        finally:
            ray.shutdown()
    load1 = os.getloadavg()[0]
    loop = min(loops)
    one, two = max(rate[1]), max(rate[2])
    per = min(cost)
    print(f"{N} variants of {CONFIG.relative_to(ROOT)} ({PARAM} = 4..6), each 18 s simulated; load average "
          f"{load0:.1f} before, {load1:.1f} after (2 cores shared with other work: every figure moves with it):")
    print(f"  1 worker:  {one:.2f} variants/s")
    print(f"  2 workers: {two:.2f} variants/s   2 vs 1: {two / one:.2f}x  target >= 1.7x: "
          f"{'PASS' if two / one >= 1.7 else 'MISS'}")
    print(f"  a variant in the sweep (1 worker, median interval): {per:.3f} s against a warm single run's step loop "
          f"{loop:.3f} s: {per / loop:.2f}x  target <= 1.1x: {'PASS' if per / loop <= 1.1 else 'MISS'}")
    step = inside[cost.index(per)]
    print(f"  (the same sweep's own step loops, measured beside it: {step:.3f} s a variant, {per / step:.2f}x: "
          f"what a variant adds to its loop -- plan, reset and initialization, run folder, walking figures)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
