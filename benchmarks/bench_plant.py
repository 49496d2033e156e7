"""The robot plant FMU's doStep(5 ms) against a raw C loop of mj_step on the same model (target ratio <= 1.1).

Both loops run in C, in this process's run, on the model the FMU ships
(resources/talos/talos.xml): the FMU through its FMI doStep (5 physics steps
of 1 ms plus reading the outputs), the baseline as 5 calls of mj_step.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe  # noqa: E402

from cosot.fmus import entities  # noqa: E402
from cosot.fmus.build import build  # noqa: E402
from cosot.fmus.plant import mujoco_paths  # noqa: E402
from cosot.fmus.tools.driver import compile_driver, parse_bench, run_driver  # noqa: E402

RAW = r"""
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <mujoco/mujoco.h>
int main(int argc, char **argv) {
    char error[1000];
    mjModel *m = mj_loadXML(argv[1], NULL, error, sizeof error);
    if (!m) { fprintf(stderr, "%s\n", error); return 1; }
    mjData *d = mj_makeData(m);
    mj_resetDataKeyframe(m, d, 0);
    mj_forward(m, d);
    long n = strtol(argv[2], NULL, 10);
    for (long i = 0; i < 2000; i++) mj_step(m, d); /* settle, as the FMU does at initialization */
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long i = 0; i < n; i++) mj_step(m, d);
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("mj_step_ns %.1f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n);
    return 0;
}
"""


def main() -> None:
    print(f"machine: {describe()}")
    result = build(entities.spec("robot"))
    include, lib = mujoco_paths()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "raw.c").write_text(RAW)
        subprocess.run(["gcc", "-O2", "-std=c11", f"-I{include}", str(tmp / "raw.c"), "-o", str(tmp / "raw"), str(lib),
                        f"-Wl,-rpath,{lib.parent}"], check=True)
        with zipfile.ZipFile(result.fmi2) as z:
            z.extractall(tmp / "model")
        xml = tmp / "model" / "resources" / "talos" / "talos.xml"
        driver = compile_driver(tmp)
        for round_ in range(2):
            raw = parse_bench(subprocess.run([str(tmp / "raw"), str(xml), "20000"], capture_output=True, text=True,
                                             check=True).stdout)["mj_step_ns"]
            for version, fmu in ((2, result.fmi2), (3, result.fmi3)):
                proc = run_driver(driver, fmu, "bench", 4000, 0.005, tmp / f"u{version}")
                if proc.returncode:
                    raise SystemExit(proc.stderr)
                fig = parse_bench(proc.stdout)
                print(f"round {round_ + 1}, FMI {version}.0: doStep(5 ms) {fig['doStep_ns'] / 1e3:.1f} us, "
                      f"set+doStep+get {fig['set_step_get_ns'] / 1e3:.1f} us; raw 5 x mj_step {5 * raw / 1e3:.1f} us "
                      f"-> ratio {fig['doStep_ns'] / (5 * raw):.3f} (target <= 1.1), "
                      f"with I/O {fig['set_step_get_ns'] / (5 * raw):.3f}")


if __name__ == "__main__":
    main()
