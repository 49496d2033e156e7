"""cosot's master against FMPy's SSP master on the same .ssp (target: >= 50x faster).

A chain of 20 FMI 2.0 relays, each passing 40 connected reals to the next,
10,000 macro steps, exported once with `write_ssp` and run by both masters
in this process: `fmpy.ssp.simulate_ssp` and cosot in Jacobi mode (FMPy's
master is Jacobi), cosot recording its default (every output).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from chain import build_relay, chain_toml  # noqa: E402
from machine import describe  # noqa: E402

from cosot.orchestrator.api import load_system, read_system  # noqa: E402
from cosot.orchestrator.ssp import write_ssp  # noqa: E402

N, WIDTH, STEPS, H = 20, 40, 10_000, 0.001


def main() -> None:
    import fmpy.ssp.simulation as fmpy_ssp
    from fmpy.ssp.ssd import read_ssv

    print(f"machine: {describe()}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        built = build_relay(WIDTH, tmp / "build")
        toml = chain_toml(tmp / "chain.toml", built.fmi2, N, STEPS, H, WIDTH)
        text = toml.read_text().replace('signals = ["c19.y"]', 'signals = ["*"]')
        toml.write_text(text)
        system = read_system(toml)
        for comp in system.components:
            comp.path = built.fmi2
        ssp = write_ssp(system, tmp / "chain.ssp")

        t0 = time.perf_counter()
        cosot = load_system(ssp).run(master="jacobi", stop_time=STEPS * H, step=H)
        t_cosot = time.perf_counter() - t0
        assert cosot.status == "ok", cosot.error

        t0 = time.perf_counter()
        theirs = fmpy_ssp.simulate_ssp(str(ssp), stop_time=STEPS * H, step_size=H,  # as README's "SSP export"
                                       parameter_set=read_ssv(str(ssp), resource="resources/parameters.ssv"))
        t_fmpy = time.perf_counter() - t0
        print(f"chain of {N} FMI 2.0 components x {WIDTH} connected reals, {STEPS} macro steps "
              f"({len(theirs)} rows from FMPy, {len(cosot.time)} from cosot)")
        print(f"FMPy simulate_ssp {t_fmpy:.2f} s, cosot {t_cosot:.3f} s (loop {cosot.summary['wall_time_loop']:.3f} s)"
              f" -> cosot is {t_fmpy / t_cosot:.0f}x faster (target >= 50x)")


if __name__ == "__main__":
    main()
