"""configs/follow_human.toml (the walk led by the hand): its step loop against the bare physics of the
same run (issue 13's target for the led walk: <= 1.3x).

The baseline is bench_command.py's: the plant's MJCF (resources/talos/talos.xml of the robot FMU, visual
geoms discarded) stepped by raw mj_step over the led walk's simulated time at its 1 ms time step, in this
process, timed between the runs. The step loop is summary.json's wall_time_loop of an in-memory run
(every component's set + doStep + get and the master around them; the weld of the person's hand is on
in the run, off in the baseline: the baseline is the robot alone). Best of REPEAT, each side.
"""

from __future__ import annotations

import sys
import tempfile
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_command import bare_physics  # noqa: E402
from machine import describe  # noqa: E402

from cosot.orchestrator.api import build_root, load_system  # noqa: E402

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "follow_human.toml"
REPEAT = 3


def main() -> int:
    print(describe())
    system = load_system(CONFIG)
    seconds = system.system.stop_time - system.system.start_time
    system.run(stop_time=1.0)                                   # warm-up: FMUs extracted, stepper built
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(build_root() / "fmi3" / "robot.fmu") as z:
            z.extractall(Path(tmp) / "robot")
        xml = Path(tmp) / "robot" / "resources" / "talos" / "talos.xml"
        bare, loops = [], []
        for _ in range(REPEAT):
            bare.append(bare_physics(xml, seconds)[0])
            r = system.run()
            assert r.status == "ok", r.error
            loops.append(r.summary)
    base = min(bare)
    best = min(loops, key=lambda s: s["wall_time_loop"])
    loop = best["wall_time_loop"]
    print(f"bare physics: raw mj_step over {seconds:g} s simulated: {base:.3f} s")
    print(f"follow_human step loop: {loop:.3f} s = {loop / base:.2f}x the bare physics (target <= 1.3x)")
    for name, t in sorted(best["wall_time_per_component"].items(), key=lambda kv: -kv[1]):
        print(f"    {name:12s} {t:7.3f} s  {t / base:5.2f}x")
    print(f"    {'master':12s} {best['wall_time_master']:7.3f} s  {best['wall_time_master'] / base:5.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
