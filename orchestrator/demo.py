"""The main job until the orchestrator lands: build every FMU and simulate each one with FMPy."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def run_demo(out: Path) -> int:
    import fmpy
    import fmpy.util

    from ..fmus import entities
    from ..fmus.build import build

    out.mkdir(parents=True, exist_ok=True)
    for name in sorted(entities.ENTITIES):
        result = build(entities.spec(name), log=print)
        for version, fmu in ((2, result.fmi2), (3, result.fmi3)):
            md = fmpy.read_model_description(str(fmu))
            exp = md.defaultExperiment
            res = fmpy.simulate_fmu(str(fmu), stop_time=float(exp.stopTime), step_size=float(exp.stepSize),
                                    output_interval=float(exp.stepSize))
            csv = out / f"{name}_fmi{version}.csv"
            fmpy.util.write_csv(str(csv), res)
            # FMI 3.0 arrays come back as one column of vectors: show their first element
            last = ", ".join(f"{n}={np.ravel(res[n][-1])[0]:.4g}" for n in res.dtype.names[1:4])
            print(f"{name} (FMI {version}.0): {len(res)} steps to t = {res['time'][-1]:g} s, {last} ... -> {csv}")
    print(f"results in {out.resolve()}")
    return 0
