"""The ``sot`` kernel's doStep (step + output) in generated C against the numpy + pinocchio reference.

Measured, for the walking stack of paper 001 VI-A (stacks/walking.toml: feet,
CoM, waist, hands, posture; 62 task rows, Talos 38 DoF) and its two variants
(walking_limits.toml: a 32-joint limit task on top; walking_force.toml: hands
with the inertia-weighted pseudo-inverse of paper 000 eq. 12-14):

* generated C: the kernel's init/step/output through casadi's CodeGenerator,
  compiled with gcc -O2 -shared -fPIC together with a tiny C harness that calls
  ``<name>_step`` then ``<name>_output`` in a loop between two reads of a
  monotonic clock, cycling over 64 seeded random measured states (loaded with
  ctypes: no Python or casadi in the loop). Generation time, C size and compile
  time are printed too.
* baseline, same run: :class:`cosot.models.sot.reference.NumpyStack` -- pinocchio's
  kinematics (computeJointJacobians, frame placements and Jacobians, CoM
  Jacobian, crba for the weighted variant) and the eq. 8-9 recursion with
  explicit projectors in numpy -- on the same states.

Targets (shared/DESIGN.md 8): <= 15 us per doStep, >= 30x the numpy reference.
Paper 000 gives 3 ms for the HRP-2 control law (2009). Every figure is the best
of several repeats (shared machines drift). Run: ``python benchmarks/bench_sot.py``.
"""

from __future__ import annotations

import ctypes
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402

from cosot.models.robot import codegen, talos  # noqa: E402
from cosot.models.sot import STACKS, load_entity  # noqa: E402
from cosot.models.sot.reference import NumpyStack, random_configurations  # noqa: E402

REPEATS = 7
SAMPLES = 64
TARGET_US = 15.0
TARGET_RATIO = 30.0
VARIANTS = ("walking.toml", "walking_limits.toml", "walking_force.toml")

HARNESS = r"""
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "@BASE@.h"

static double now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return 1e9 * (double) t.tv_sec + (double) t.tv_nsec;
}

/* doStep = step then output, `iters` times, cycling over n_samples input vectors u[nu];
   the state carries over. Returns ns per doStep. */
double bench_dostep(const double* x0, int nx, const double* us, int nu, int n_samples, const double* p,
                    double* y, long iters) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, a2, r2, i2, w2;
  @NAME@_step_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  @NAME@_output_work(&a2, &r2, &i2, &w2);
  if (a2 > sz_arg) sz_arg = a2;
  if (r2 > sz_res) sz_res = r2;
  if (i2 > sz_iw) sz_iw = i2;
  if (w2 > sz_w) sz_w = w2;
  const casadi_real** arg = calloc((size_t) sz_arg, sizeof *arg);
  casadi_real** res = calloc((size_t) sz_res, sizeof *res);
  casadi_int* iw = calloc((size_t) sz_iw + 1, sizeof *iw);
  casadi_real* w = calloc((size_t) sz_w + 1, sizeof *w);
  double* xa = malloc(sizeof(double) * (size_t) nx);
  double* xb = malloc(sizeof(double) * (size_t) nx);
  double t = 0.0, h = 0.005, start, stop;
  long k;
  memcpy(xa, x0, sizeof(double) * (size_t) nx);
  start = now_ns();
  for (k = 0; k < iters; ++k) {
    const double* u = us + (k % n_samples) * nu;
    double* tmp;
    arg[0] = &t; arg[1] = &h; arg[2] = xa; arg[3] = u; arg[4] = p; res[0] = xb;
    @NAME@_step(arg, res, iw, w, 0);
    arg[0] = &t; arg[1] = xb; arg[2] = u; arg[3] = p; res[0] = y;
    @NAME@_output(arg, res, iw, w, 0);
    tmp = xa; xa = xb; xb = tmp;
    t += h;
  }
  stop = now_ns();
  free(arg); free(res); free(iw); free(w); free(xa); free(xb);
  return (stop - start) / (double) iters;
}
"""


def ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def samples(entity, n: int):
    """n input vectors: measured states near half-sitting, references at the start values moved a little."""
    rng = np.random.default_rng(40)
    U = entity.extra["input_layout"]
    out = []
    for q in random_configurations(talos.model(), n, seed=41):
        u = entity.vector("inputs")
        view = U.view(u)
        view["base_pose"][:] = talos.base_pose_from_q(q)
        view["q"][:] = q[7:]
        for name in ("com_ref", "left_foot_ref", "right_foot_ref", "left_hand_ref", "right_hand_ref"):
            view[name][0:3] += rng.normal(scale=0.02, size=3)
        out.append(u)
    return np.array(out)


def build(entity, folder: Path):
    name = entity.name
    base = f"{name}_bench"
    t0 = time.perf_counter()
    generated = codegen.generate_c([entity.kernel.init, entity.kernel.step, entity.kernel.output], folder, base)
    gen_s = time.perf_counter() - t0
    harness = folder / "harness.c"
    harness.write_text(HARNESS.replace("@BASE@", base).replace("@NAME@", name))
    lib = folder / f"{base}.so"
    cmd = ["gcc", "-O2", "-shared", "-fPIC", f"-I{folder}", "-o", str(lib), str(generated.source), str(harness), "-lm"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    compile_s = time.perf_counter() - t0
    dll = ctypes.CDLL(str(lib))
    dll.bench_dostep.restype = ctypes.c_double
    dll.bench_dostep.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.c_int, ctypes.POINTER(ctypes.c_double),
                                 ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_double),
                                 ctypes.POINTER(ctypes.c_double), ctypes.c_long]
    return dll, gen_s, generated.source.stat().st_size, compile_s


def time_c(dll, entity, x0, us, p) -> float:
    y = np.zeros(sum(o.size for o in entity.outputs))
    flat = np.ascontiguousarray(us.ravel())

    def run(iters):
        return dll.bench_dostep(ptr(x0), x0.size, ptr(flat), us.shape[1], us.shape[0], ptr(p), ptr(y), iters)

    run(500)
    iters = max(1000, int(0.2e9 / max(run(2000), 1.0)))
    return min(run(iters) for _ in range(REPEATS)) / 1e3


def time_numpy(entity, x0, us, p) -> float:
    ref = NumpyStack(entity.extra["stack"], talos.model())
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for u in us:
            ref.step(entity, x0, u, p, 0.005)
        best = min(best, (time.perf_counter() - start) / len(us))
    return best * 1e6


def check(entity, dll, x0, us, p) -> float:
    """Generated C (through the harness's first step) vs the Python-evaluated Functions."""
    y = np.zeros(sum(o.size for o in entity.outputs))
    flat = np.ascontiguousarray(us[:1].ravel())
    dll.bench_dostep(ptr(x0), x0.size, ptr(flat), us.shape[1], 1, ptr(p), ptr(y), 1)
    x1 = np.array(entity.kernel.step(0.0, 0.005, x0, us[0], p)).ravel()
    y_py = np.array(entity.kernel.output(0.0, x1, us[0], p)).ravel()
    return float(np.abs(y - y_py).max())


def main() -> int:
    print(f"machine : {describe()}")
    cc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"compiler: {cc}, -O2; baseline: numpy + pinocchio reference (cosot.models.sot.reference)\n")
    rows = []
    ok = True
    with tempfile.TemporaryDirectory(prefix="bench_sot_") as tmp:
        for k, stack_file in enumerate(VARIANTS):
            t0 = time.perf_counter()
            entity = load_entity(STACKS / stack_file)
            build_s = time.perf_counter() - t0
            stack = entity.extra["stack"]
            folder = Path(tmp) / str(k)
            dll, gen_s, size, compile_s = build(entity, folder)
            p = entity.vector("parameters")
            x0 = np.array(entity.kernel.init(p)).ravel()
            us = samples(entity, SAMPLES)
            diff = check(entity, dll, x0, us, p)
            c_us = time_c(dll, entity, x0, us, p)
            np_us = time_numpy(entity, x0, us, p)
            rows.append((stack_file, stack.error_size, entity.kernel.step.n_instructions(), build_s, gen_s,
                         size / 1024, compile_s, c_us, np_us, diff))
            if k == 0:
                ok = c_us <= TARGET_US and np_us / c_us >= TARGET_RATIO
    print("stack                rows  SX instr  build  gen   C size  gcc -O2   doStep C   numpy ref   ratio  C vs py")
    for r in rows:
        print(f"{r[0]:20s} {r[1]:4d} {r[2]:9d} {r[3]:5.1f}s {r[4]:4.1f}s {r[5]:6.0f}KiB {r[6]:6.1f}s "
              f"{r[7]:8.2f} us {r[8]:9.0f} us {r[8] / r[7]:6.0f}x  {r[9]:.0e}")
    first = rows[0]
    print(f"\nwalking stack: {first[7]:.2f} us per doStep (target <= {TARGET_US:g} us; paper 000: 3 ms on HRP-2), "
          f"{first[8] / first[7]:.0f}x the numpy reference (target >= {TARGET_RATIO:g}x) -> "
          f"{'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
