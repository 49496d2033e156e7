"""The ``wbc`` FMU's doStep (paper 003's prioritized whole-body torque control, Talos 38 DoF) from C against
the numpy + pinocchio reference of the same tick.

Measured, per variant (each built as its own FMU, FMI 3.0, into a temporary build folder):

* doStep from C: fmus/tools/fmi_driver.c in bench mode (no Python in the loop), N doSteps of 1 ms with the
  inputs at their start values (half-sitting at rest; the kernel is branch-free, so the cost does not
  depend on the values), best of several repeats;
* baseline, same run: :class:`cosot.models.wbc.reference.NumpyWbc` -- pinocchio's crba, nle, frame and CoM
  Jacobians and classical accelerations, then the hierarchy with explicit matrices and projectors in numpy
  -- on the same inputs, best of several repeats.

Variants: the free-floating Fig. 2-3 stack with a second hand (JLC, left hand, right hand, FRIC: 4 levels),
the standing stack (the soles' support, JLC, CoM, left hand, FRIC: 4 levels), and the registered entity
(support, JLC, CoM, both hands, FRIC: 5 levels).

Targets (shared/DESIGN.md 8, issue 16): <= 40 us per doStep for Talos with 4 levels, >= 20x the numpy
reference. This machine's speed varies (shared cores): the ratio is the yardstick.
Run: ``python benchmarks/bench_wbc.py``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402

from cosot.fmus.build import build  # noqa: E402
from cosot.fmus.tools.driver import compile_driver, parse_bench, run_driver  # noqa: E402
from cosot.models.wbc import kernel as K  # noqa: E402
from cosot.models.wbc.reference import NumpyWbc  # noqa: E402

TARGET_US = 40.0
TARGET_RATIO = 20.0
REPEATS = 5
STEPS = 3000
VARIANTS = {
    "free floating, 4 levels": dict(tasks=("left_hand", "right_hand"), soles=()),
    "standing, 4 levels": dict(tasks=("com", "left_hand")),
    "registered wbc, 5 levels": {},
}


def time_numpy(entity) -> float:
    data = entity.extra["robot_data"]
    ref = NumpyWbc(data.model, data.frames, entity.extra["spec"])
    p, u = entity.vector("parameters"), entity.vector("inputs")
    x = np.array(entity.kernel.init(p)).ravel()
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(50):
            x = ref.step(entity, x, u, p)
        best = min(best, (time.perf_counter() - start) / 50)
    return best * 1e6


def time_fmu(fmu: Path, folder: Path) -> float:
    driver = compile_driver(folder / "driver")
    best = float("inf")
    for k in range(REPEATS):
        proc = run_driver(driver, fmu, "bench", STEPS, 0.001, folder / f"unzip{k}")
        if proc.returncode != 0:
            raise RuntimeError(proc.stderr)
        best = min(best, parse_bench(proc.stdout)["doStep_ns"])
    return best / 1e3


def check(entity, fmu: Path) -> float:
    """The FMU's tau after one doStep at the start values against the kernel in Python."""
    from cosot.orchestrator.check import Instance

    p, u = entity.vector("parameters"), entity.vector("inputs")
    x = np.array(entity.kernel.step(0.0, 0.001, np.array(entity.kernel.init(p)).ravel(), u, p)).ravel()
    y = entity.split("outputs", np.array(entity.kernel.output(0.001, x, u, p)).ravel())
    inst = Instance(fmu)
    try:
        inst.initialize()
        inst.step(0.001)
        return float(np.abs(inst.get("tau") - y["tau"]).max())
    finally:
        inst.free()


def main() -> int:
    print(f"machine : {describe()}")
    cc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"compiler: {cc} (the FMU builder's -O2); baseline: numpy + pinocchio (cosot.models.wbc.reference)\n")
    data = K.talos_data()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_wbc_") as tmp:
        tmp = Path(tmp)
        for k, (label, changes) in enumerate(VARIANTS.items()):
            t0 = time.perf_counter()
            entity = K.build_entity(data, K.talos_spec(data, **changes), prefix=f"wbc_bench{k}")
            made = time.perf_counter() - t0
            t0 = time.perf_counter()
            result = build(entity, root=tmp / "build")
            built = time.perf_counter() - t0
            levels = int(entity.extra["spec"].jlc) + len(entity.extra["spec"].tasks) + 1
            diff = check(entity, result.fmi3)
            c_us = time_fmu(result.fmi3, tmp / str(k))
            np_us = time_numpy(entity)
            rows.append((label, levels, entity.kernel.step.n_instructions(), made, built, c_us, np_us, diff))
    print("variant                    levels  SX instr  casadi  build     doStep C   numpy ref   ratio  FMU vs py")
    for r in rows:
        print(f"{r[0]:26s} {r[1]:6d} {r[2]:9d} {r[3]:6.1f}s {r[4]:5.0f}s {r[5]:9.1f} us {r[6]:8.0f} us "
              f"{r[6] / r[5]:6.0f}x  {r[7]:.0e}")
    print()
    for r in rows[:2]:
        met = r[5] <= TARGET_US and r[6] / r[5] >= TARGET_RATIO
        print(f"{r[0]}: {r[5]:.1f} us per doStep (target <= {TARGET_US:g} us), {r[6] / r[5]:.0f}x the numpy "
              f"reference (target >= {TARGET_RATIO:g}x) -> {'met' if met else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
