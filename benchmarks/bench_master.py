"""Master overhead per component and macro step, with trivial FMUs (target <= 3 us).

A Jacobi chain of 20 relay FMUs (1 and 40 reals wide), 10,000 macro steps.
The FMUs' own cost (set + doStep + get of the same FMU from a C loop) is
measured in the same run and subtracted: what remains is the master's own
price per component-step (numpy gather, three ctypes calls, timing, events,
recording).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from chain import build_relay, chain_toml  # noqa: E402
from machine import describe  # noqa: E402

from cosot.fmus.tools.driver import compile_driver, parse_bench, run_driver  # noqa: E402
from cosot.orchestrator.api import load_system  # noqa: E402

N, STEPS = 20, 10_000


def main() -> None:
    print(f"machine: {describe()}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        exe = compile_driver(tmp)
        for width in (1, 40):
            built = build_relay(width, tmp / "build")
            for version, fmu in ((2, built.fmi2), (3, built.fmi3)):
                c = min(parse_bench(run_driver(exe, fmu, "bench", 200_000, 0.001, tmp / f"u{width}{version}").stdout)
                        ["set_step_get_ns"] for _ in range(3))
                system = load_system(chain_toml(tmp / "chain.toml", fmu, N, STEPS, width=width))
                best = None
                for _ in range(3):
                    s = system.run().summary
                    per = s["wall_time_loop"] / (N * STEPS) * 1e9
                    best = per if best is None else min(best, per)
                overhead = best - c
                print(f"relay{width} FMI {version}.0: {best:.0f} ns per component-step in the master, "
                      f"{c:.0f} ns of it in the FMU (C loop) -> master overhead {overhead:.0f} ns "
                      f"(target <= 3000 ns)")


if __name__ == "__main__":
    main()
