"""`cosot run configs/walk_forward.toml` as a user types it, against the bare physics of the same run.

The baseline is MuJoCo alone: the robot's MJCF as the plant FMU compiles it (resources/talos/talos.xml
of fmus/build/fmi3/robot.fmu, its visual geoms discarded, which changes no number of the physics),
standing on its servos, stepped by raw mj_step for the walk's 18 s at its 1 ms time step (18,000
steps, one call with nstep), in this process. Every figure is printed beside it, with the ratio:

* `cosot run configs/walk_forward.toml` (a subprocess, from the prompt to the prompt back; nothing to
  build, the initialization cache warm; the rerun recording and the scene are written by a detached
  process afterwards, waited for between two timings so they do not overlap) -- target <= 1.5x;
* the same with `--no-build`;
* the whole system run from the Python API (`load_system(...).run(out=...)`: plan, FMUs extracted
  and initialized, the loop, Parquet and rerun recording);
* the step loop alone (summary.json's wall_time_loop: every component's set + doStep + get and the
  master around them) -- target <= 1.2x;
* `cosot build` with nothing to do: absolute, target <= 0.2 s (it is a no-op).

Each figure is the best of a few runs (timing on a shared machine is noisy), the baseline too, timed
between them.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "walk_forward.toml"
COSOT = str(Path(sys.executable).parent / "cosot")
REPEAT = 3


def bare_physics(xml: Path, seconds: float) -> tuple[float, int]:
    """(wall time [s], steps) of raw mj_step over ``seconds`` of simulated time, the plant's model."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(xml))
    spec.compiler.discardvisual = True  # as fmus/plant/plant.c compiles it
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, nstep=2000)  # settled on its servos, as the FMU starts
    n = int(round(seconds / m.opt.timestep))
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=n)
    return time.perf_counter() - t0, n


def command(args: list[str], out: Path | None = None) -> float:
    """Wall time of one command, from start to exit; then its background reports are waited for."""
    from cosot.reports.background import wait_for_reports

    t0 = time.perf_counter()
    proc = subprocess.run([COSOT, *args], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"cosot {' '.join(args)} failed:\n{proc.stdout}{proc.stderr}")
    if out is not None and wait_for_reports(out, timeout=120) is None:
        raise SystemExit(f"the reports of {out} were not written")
    return wall


def main() -> int:
    print(describe())
    from cosot.fmus.entities import COMMAND_PARSERS
    from cosot.orchestrator.api import build_root, load_system

    subprocess.run([COSOT, "build", "robot", "pg", "stabilizer", "sot"], cwd=ROOT, check=True, capture_output=True)
    system = load_system(CONFIG, COMMAND_PARSERS)
    seconds = system.system.stop_time - system.system.start_time
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with zipfile.ZipFile(build_root() / "fmi3" / "robot.fmu") as z:
            z.extractall(tmp / "robot")
        xml = tmp / "robot" / "resources" / "talos" / "talos.xml"
        # warm-up: pyc files, the stepper, the initialization cache, rerun's first import
        r = system.run(out=tmp / "warm")                     # waits for its reports (the API's default)
        assert r.status == "ok", r.error
        command(["run", str(CONFIG), "--out", str(tmp / "warm-cli")], tmp / "warm-cli")

        bare, cli, no_build, api, loop, build = [], [], [], [], [], []
        for k in range(REPEAT):
            bare.append(bare_physics(xml, seconds)[0])
            out = tmp / f"cli{k}"
            cli.append(command(["run", str(CONFIG), "--out", str(out)], out))
            out = tmp / f"nb{k}"
            no_build.append(command(["run", str(CONFIG), "--no-build", "--out", str(out)], out))
            t0 = time.perf_counter()
            r = system.run(out=tmp / f"api{k}", reports="background")   # returns as the command does
            api.append(time.perf_counter() - t0)
            r.reports[0].wait()                                          # then its reports, as for the command
            assert r.status == "ok" and r.summary["init_cache"].get("robot") == "hit", r.summary.get("init_cache")
            loop.append(r.summary["wall_time_loop"])
            build.append(command(["build"]))
            bare.append(bare_physics(xml, seconds)[0])
        steps = bare_physics(xml, seconds)[1]

    base = min(bare)
    print(f"bare physics: {steps} x mj_step of the plant's model ({seconds:g} s simulated): {base:.3f} s "
          f"(best of {len(bare)})")
    rows = [
        ("cosot run configs/walk_forward.toml", min(cli), 1.5),
        ("cosot run --no-build", min(no_build), None),
        ("system run from the API", min(api), None),
        ("step loop", min(loop), 1.2),
    ]
    for label, wall, target in rows:
        ratio = wall / base
        verdict = "" if target is None else f"  target <= {target}x: {'PASS' if ratio <= target else 'MISS'}"
        print(f"  {label:<38} {wall:7.3f} s  vs bare physics {base:.3f} s: {ratio:5.2f}x{verdict}")
    b = min(build)
    print(f"  {'cosot build (nothing to do)':<38} {b:7.3f} s  (absolute) target <= 0.2 s: "
          f"{'PASS' if b <= 0.2 else 'MISS'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
