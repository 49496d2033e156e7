"""A chain of trivial FMUs, the workload of the master benchmarks: relay_k delays k reals by one step."""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from cosot.fmus.build import build
from cosot.models.entity import CasadiKernel, Entity, Parameter, Port


def relay_spec(width: int) -> Entity:
    """x_next = u, y = x: no direct feedthrough, almost no arithmetic."""
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, u, p = ca.SX.sym("x", width), ca.SX.sym("u", width), ca.SX.sym("p", 1)
    return Entity(
        name=f"relay{width}", description=f"delays {width} reals by one communication step",
        inputs=(Port("u", width, "", "input"),), outputs=(Port("y", width, "", "output"),),
        parameters=(Parameter("x0", 1, "", start=1.0),),
        kernel=CasadiKernel(ca.Function("init", [p], [ca.repmat(p, width, 1)]),
                            ca.Function("step", [t, h, x, u, p], [u]),
                            ca.Function("output", [t, x, u, p], [x])),
        default_step=0.001, default_stop=1.0,
    )


def chain_toml(path: Path, fmu: Path, n: int, steps: int, h: float = 0.001, width: int = 1) -> Path:
    lines = ["[system]", 'name = "chain"', f"stop_time = {steps * h!r}", f"step = {h!r}", 'master = "jacobi"', ""]
    for i in range(n):
        lines += ["[[components]]", f'name = "c{i}"', f'fmu = "{fmu}"', ""]
    for i in range(n - 1):
        lines += ["[[connections]]", f'from = "c{i}.y"', f'to = "c{i + 1}.u"', ""]
    lines += ["[record]", f'signals = ["c{n - 1}.y"]', "rerun = false", ""]
    path.write_text("\n".join(lines))
    return path


def build_relay(width: int, root: Path):
    return build(relay_spec(width), root=root)
