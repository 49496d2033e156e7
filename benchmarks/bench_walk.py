"""configs/walk_forward.toml: real-time factor (target >= 20x) and where the time goes (target: the
orchestrator itself <= 15 % of the step loop).

Three runs of the whole walk (18 s simulated) in this process, as `cosot run` runs it:

* in memory (no run folder): the step loop alone -- every component's set + doStep + get, and the
  master's own share (the step loop less the components' time: connections, events, recording);
* with the run folder (Parquet traces of every signal; `make demo` writes its rerun recording and report after the run).

The real-time factor is simulated time over the step loop's wall time (and, for the run folder,
over the whole run's, set-up and recording included). The plant's share is set by MuJoCo:
bench_plant.py measures the FMU's doStep against raw mj_step calls.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe  # noqa: E402

from cosot.fmus.entities import COMMAND_PARSERS  # noqa: E402
from cosot.orchestrator.api import load_system  # noqa: E402

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "walk_forward.toml"


def report(label: str, s: dict) -> None:
    loop, master = s["wall_time_loop"], s["wall_time_master"]
    print(f"{label}: {s['simulated_time']:.0f} s simulated, step loop {loop:.3f} s "
          f"(real-time factor {s['simulated_time'] / loop:.1f}), whole run {s['wall_time']:.3f} s "
          f"(real-time factor {s['real_time_factor']:.1f}), set-up {s['wall_time_setup']:.3f} s")
    for name, t in sorted(s["wall_time_per_component"].items(), key=lambda kv: -kv[1]):
        print(f"    {name:12s} {t:7.3f} s  {100 * t / loop:5.1f} % of the loop  "
              f"{1e6 * t / (s['simulated_time'] / 0.005):7.1f} us per macro step")
    print(f"    {'orchestrator':12s} {master:7.3f} s  {100 * master / loop:5.1f} % of the loop (target <= 15 %)")


def main() -> int:
    print(describe())
    system = load_system(CONFIG, COMMAND_PARSERS)
    system.run(stop_time=1.0)                       # warm-up: FMUs extracted, stepper compiled
    runs = [system.run() for _ in range(2)]
    for k, r in enumerate(runs):
        assert r.status == "ok", r.error
        report(f"in memory #{k + 1}", r.summary)
    with tempfile.TemporaryDirectory() as tmp:
        r = system.run(out=Path(tmp) / "run", reports="none")   # the run itself: its reports come after it
        assert r.status == "ok", r.error
        report("run folder (Parquet)", r.summary)
    best = max(runs, key=lambda r: r.summary["simulated_time"] / r.summary["wall_time_loop"])
    rtf = best.summary["simulated_time"] / best.summary["wall_time_loop"]
    share = best.summary["wall_time_master"] / best.summary["wall_time_loop"]
    print(f"walk_forward: real-time factor {rtf:.1f} (target >= 20), orchestrator {100 * share:.1f} % "
          f"of the loop (target <= 15 %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
