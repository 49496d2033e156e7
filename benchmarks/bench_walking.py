"""Benchmark: the walking kernels' generated C per tick, per replan/modification, per footstep decision.

The C is timed by a small harness compiled at run time together with the
generated code (no Python in the loop); the plain numpy references of
cosot.models.walking.reference are timed in the same run for the ratios
(DESIGN.md §8: pattern generator <= 1 us per tick, <= 20 us per replan; paper
001: 30 us per tick, 1 ms per replan on HRP-2 in 2009).

    .venv/bin/python benchmarks/bench_walking.py [--quick]

Ends in well under two minutes; writes only under a temporary folder.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from cosot.models.walking import codegen, reference
from cosot.models.walking import footsteps as fs
from cosot.models.walking import pg
from cosot.models.walking.simulate import run_kernel
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe as machine  # noqa: E402

HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "walking.h"

typedef int (*kernel_fn)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_fn)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* best time per call [s] over `rounds` rounds of `reps` calls; casadi may use arg/res beyond the
   function's own inputs as scratch, so both arrays get the lengths its _work function asks for */
static double bench(kernel_fn f, work_fn wf, const casadi_real **args, int n_in, casadi_real *out,
                    long reps, int rounds) {
    casadi_int n_arg, n_res, n_iw, n_w;
    wf(&n_arg, &n_res, &n_iw, &n_w);
    const casadi_real **arg = calloc(n_arg + 1, sizeof(casadi_real *));
    casadi_real **res = calloc(n_res + 1, sizeof(casadi_real *));
    for (int i = 0; i < n_in; ++i) arg[i] = args[i];
    res[0] = out;
    casadi_int *iw = malloc(sizeof(casadi_int) * (n_iw + 1));
    casadi_real *w = malloc(sizeof(casadi_real) * (n_w + 1));
    double best = 1e9;
    for (int r = 0; r < rounds; ++r) {
        double t0 = now();
        for (long i = 0; i < reps; ++i) f(arg, res, iw, w, 0);
        double dt = (now() - t0) / reps;
        if (dt < best) best = dt;
    }
    free(iw); free(w); free(arg); free(res);
    return best;
}

static double *load(const char *path, long n) {
    double *v = malloc(sizeof(double) * n);
    FILE *fp = fopen(path, "rb");
    if (!fp || fread(v, sizeof(double), n, fp) != (size_t)n) { fprintf(stderr, "cannot read %s\n", path); exit(2); }
    fclose(fp);
    return v;
}

int main(int argc, char **argv) {
    long reps = argc > 1 ? atol(argv[1]) : 20000;
    double *out = malloc(sizeof(double) * 4096);
    const char *cases[] = {"tick", "boundary", "modify", "start"};
    for (int c = 0; c < 4; ++c) {
        char path[256];
        snprintf(path, sizeof path, "%s.bin", cases[c]);
        double *v = load(path, 2 + NX + NU + NP);
        const casadi_real *step_arg[5] = {v, v + 1, v + 2, v + 2 + NX, v + 2 + NX + NU};
        const casadi_real *out_arg[4] = {v, v + 2, v + 2 + NX, v + 2 + NX + NU};
        long r = c == 0 ? reps : reps / 10;
        double ts = bench(pg_step, pg_step_work, step_arg, 5, out, r, 5);
        double to = bench(pg_output, pg_output_work, out_arg, 4, out, r, 5);
        printf("%s %.9e %.9e\n", cases[c], ts, to);
        free(v);
    }
    {
        double *v = load("solve.bin", 6 + 7 + 7 + 8 + 1);
        const casadi_real *arg[5] = {v, v + 6, v + 13, v + 20, v + 28};
        double best = bench(pg_window6, pg_window6_work, arg, 5, out, reps / 10, 5);
        printf("solve %.9e 0\n", best);
    }
    {
        double *v = load("decide.bin", NUF + NPF);
        const casadi_real *arg[4] = {v, v, v, v + NUF};
        double td = bench(footsteps_output, footsteps_output_work, arg, 4, out, reps, 5);
        printf("decide %.9e 0\n", td);
    }
    return 0;
}
"""


def scenario_states(f, p):
    """(t, x, u) of an ordinary tick, a step boundary, a modification and a start."""
    steps = [0.2, -0.17, 0.0, 0.2, 0.17, 0.0] * 3
    p = pg.pg_parameter_vector(initial_footprints=steps, initial_double_support_time=0.6)
    times, _, X = run_kernel(f.init, f.step, f.output, p, 2.6, 0.005, pg.U, None, pg.Y, keep_states=True)
    u0 = np.zeros(pg.U.size)
    tb = X[:, pg.STATE.slices["tb"]]
    # the boundary tick: where slot 3 begins (the window slides on that tick)
    n_b = next(n for n in range(1, len(times)) if tb[n][3] != tb[n - 1][3] and tb[n - 1][3] > 0) - 1
    n_m = n_b + 8                                     # early in the new single support
    u_mod = u0.copy()
    u_mod[pg.U.slices["modify_request"]] = 1.0
    u_mod[pg.U.slices["modified_footprint"]] = [0.35, 0.17, 0.0]
    n_t = n_b + 40
    x_stand = np.asarray(f.init(p), float).ravel()
    return p, {
        "tick": (times[n_t], X[n_t], u0),
        "boundary": (times[n_b], X[n_b], u0),
        "modify": (times[n_m], X[n_m], u_mod),
        "start": (0.0, x_stand, u0),
    }


def time_python(fn, reps: int, rounds: int = 3) -> float:
    best = 1e9
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (CI smoke run)")
    args = ap.parse_args(argv)
    reps = 2000 if args.quick else 20000
    print("machine:", machine())
    f = pg.build_functions()
    d = fs.build_functions()
    p, cases = scenario_states(f, None)
    pf = fs.footsteps_parameter_vector()
    with tempfile.TemporaryDirectory(prefix="cosot_bench_walking_") as tmp:
        tmp = Path(tmp)
        src = codegen.generate([f.init, f.step, f.output, f.solve6, d.init, d.step, d.output], tmp, "walking")
        (tmp / "harness.c").write_text(HARNESS)
        for name, (t, x, u) in cases.items():
            np.concatenate([[t, 0.005], x, u, p]).astype(np.float64).tofile(tmp / f"{name}.bin")
        # the window system of the boundary case, for the solve alone
        t, x, _ = cases["boundary"]
        T6 = [0.78, 0.1, 0.78, 0.1, 0.78, 1.2]
        Kx = [0.4, 0.4, 0.6, 0.6, 0.8, 0.8, 0.9]
        Ky = [0.085, 0.085, -0.085, -0.085, 0.085, 0.085, 0.0]
        s0 = [0.33, 0.29, 0.4, 0.0, 0.02, 0.18, 0.085, 0.0]
        w = float(np.sqrt(9.81 / pg.TALOS_COM_HEIGHT))
        np.concatenate([T6, Kx, Ky, s0, [w]]).tofile(tmp / "solve.bin")
        hand = np.array([0.25, -0.40, 0.80, *fs.TALOS_HAND_REST_IN_LEFT[3:]])
        uf = np.concatenate([hand, [0, 0.085, 0, 1, 0, 0, 0], [0, -0.085, 0, 1, 0, 0, 0], [1.0], [1.0]])
        np.concatenate([uf, pf]).tofile(tmp / "decide.bin")
        exe = tmp / "bench"
        cmd = ["gcc", "-O2", f"-DNX={pg.STATE.size}", f"-DNU={pg.U.size}", f"-DNP={pg.PARAM.size}",
               f"-DNUF={fs.U.size}", f"-DNPF={fs.PARAM.size}", "-I", str(tmp), "-o", str(exe),
               str(tmp / "harness.c"), str(src), "-lm"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        print(f"generated C: {src.stat().st_size / 1e3:.0f} kB, gcc -O2 in {time.perf_counter() - t0:.1f} s")
        out = subprocess.run([str(exe), str(reps)], cwd=tmp, check=True, capture_output=True, text=True).stdout
    c = {}
    for line in out.splitlines():
        name, a, b = line.split()
        c[name] = (float(a), float(b))

    # numpy references, same run
    values = pg.pg_parameter_values()
    tick_ref = reference.TickReference(pg.STATE, values)
    t, x, _ = cases["tick"]
    np_tick = time_python(lambda: tick_ref(t, x), reps // 10)
    np_solve = time_python(lambda: reference.solve_window(T6, Kx, Ky, s0, w), reps // 40)
    pr = fs.PARAM.view(pf)
    poly = np.asarray(pr["safe_area"]).reshape(-1, 2)
    np_decide = time_python(lambda: reference.decide_footstep(
        hand, uf[7:14], uf[14:21], 1.0, 1.0, pr["hand_rest_in_left"], pr["hand_rest_in_right"], poly,
        pr["theta_limits"]), reps // 20)

    us = 1e6
    rows = [
        ("pg ordinary tick: step + output", c["tick"][0] + c["tick"][1], np_tick,
         "numpy closed-form CoM/ZMP of the tick", 1.0),
        ("pg step boundary (replan): step", c["boundary"][0], np_solve, "numpy window solve (V, W system)", 20.0),
        ("pg modification (time shift + replan): step", c["modify"][0], np_solve, "numpy window solve", 20.0),
        ("pg start from rest: step", c["start"][0], np_solve, "numpy window solve", 20.0),
        ("pg window solve alone (14x14, two axes)", c["solve"][0], np_solve, "numpy window solve", None),
        ("footsteps decision: output", c["decide"][0], np_decide, "numpy eq. 6 + SafeArea clip", 2.0),
    ]
    print(f"\n{'what':48s} {'C [us]':>9s} {'numpy [us]':>11s} {'numpy/C':>8s} {'target':>8s}  baseline")
    for name, tc, tn, base, target in rows:
        tgt = f"<= {target:g}" if target else ""
        flag = "" if target is None or tc * us <= target else "  (over target)"
        print(f"{name:48s} {tc * us:9.3f} {tn * us:11.2f} {tn / tc:8.0f} {tgt:>8s}  {base}{flag}")
    print(f"\npg output alone on an ordinary tick: {c['tick'][1] * us:.3f} us; step alone: {c['tick'][0] * us:.3f} us")
    print("paper 001 (HRP-2, 2009): 30 us per tick, 1 ms per replan")
    return 0


if __name__ == "__main__":
    sys.exit(main())
