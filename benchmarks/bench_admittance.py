"""Cost of the admittance FMU's doStep: from a C harness (target <= 0.5 us) and from FMPy's ctypes layer.

One doStep of 5 ms runs 5 RK4 sub-steps of 1 ms (the default `substep`).
Both figures come from the same run on the same FMU; the ratio says what the
Python importer costs on top of the FMU itself.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe  # noqa: E402

from cosot.fmus import entities  # noqa: E402
from cosot.fmus.build import build  # noqa: E402
from cosot.orchestrator.check import Instance  # noqa: E402
from cosot.fmus.tools.driver import compile_driver, parse_bench, run_driver  # noqa: E402

N_C = 2_000_000
N_PY = 100_000
H = 0.005


def fmpy_step_ns(fmu: Path) -> float:
    inst = Instance(fmu)
    inst.initialize()
    raw, t = inst.raw, 0.0
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(N_PY):
            raw.doStep(currentCommunicationPoint=t, communicationStepSize=H)
            t += H
        best = min(best, (time.perf_counter() - t0) / N_PY * 1e9)
    inst.free()
    return best


def main() -> None:
    print(f"machine: {describe()}")
    result = build(entities.spec("admittance"))
    with tempfile.TemporaryDirectory() as tmp:
        exe = compile_driver(Path(tmp))
        for version, fmu in ((2, result.fmi2), (3, result.fmi3)):
            runs = [parse_bench(run_driver(exe, fmu, "bench", N_C, H, Path(tmp) / f"u{version}").stdout)
                    for _ in range(3)]
            c_step = min(r["doStep_ns"] for r in runs)
            c_full = min(r["set_step_get_ns"] for r in runs)
            py = fmpy_step_ns(fmu)
            print(f"admittance FMI {version}.0: doStep {c_step:.0f} ns in C (target <= 500 ns), "
                  f"set+doStep+get {c_full:.0f} ns in C; doStep through FMPy {py:.0f} ns "
                  f"(FMPy / C = {py / c_step:.1f}x)")


if __name__ == "__main__":
    main()
