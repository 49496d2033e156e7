"""The walking kernels as generated C: gcc -O2 -shared -fPIC, casadi.external, same numbers."""

from __future__ import annotations

import shutil

import casadi as ca
import numpy as np
import pytest

from cosot.models.walking import codegen
from cosot.models.walking import footsteps as fs
from cosot.models.walking import pg
from cosot.models.walking.simulate import run_kernel

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    f = pg.build_functions()
    d = fs.build_functions()
    folder = tmp_path_factory.mktemp("walking_c")
    src = codegen.generate([f.init, f.step, f.output, d.init, d.step, d.output], folder, "walking")
    lib = codegen.compile_shared(src)
    ext = {name: ca.external(name, str(lib)) for name in
           ("pg_init", "pg_step", "pg_output", "footsteps_init", "footsteps_step", "footsteps_output")}
    return f, d, ext


def test_generation_refuses_the_source_tree(tmp_path):
    with pytest.raises(ValueError, match="source tree"):
        codegen.generate([fs.build_functions().output], pg.__file__.rsplit("/", 1)[0], "x")


def test_generated_pg_matches_casadi(compiled):
    """The Fig. 2 walk (start, replans, a modification, the stop) through the compiled kernel."""
    f, _, ext = compiled
    p = pg.pg_parameter_vector(initial_footprints=[0.2, -0.17, 0, 0.2, 0.17, 0] * 2, initial_double_support_time=0.6)

    def commands(t, y):
        return {"modify_request": 1.0 if t >= 2.4 else 0.0, "modified_footprint": [0.35, -0.17, 0.0],
                "stop_request": 1.0 if t >= 3.5 else 0.0}
    _, Yc, Xc = run_kernel(ext["pg_init"], ext["pg_step"], ext["pg_output"], p, 8.5, 0.005, pg.U, commands, pg.Y,
                           keep_states=True)
    _, Yp, Xp = run_kernel(f.init, f.step, f.output, p, 8.5, 0.005, pg.U, commands, pg.Y, keep_states=True)
    assert np.abs(Yc - Yp).max() < 1e-9
    assert np.abs(Xc - Xp).max() < 1e-9
    y = pg.Y.view(Yc[-1])
    assert y["walking"][0] == 0 and pg.Y.view(Yc[int(2.4 / 0.005) + 1])["modification_status"][0] == 1


def test_generated_footsteps_matches_casadi(compiled):
    _, d, ext = compiled
    rng = np.random.default_rng(2)
    for k in range(30):
        p = fs.footsteps_parameter_vector(anchor_to_plan=float(k % 2))   # both ways of giving the landing
        q = rng.normal(size=4)
        plan = rng.uniform(-0.03, 0.03, 2)                                # the plan a few cm off
        u = np.concatenate([rng.uniform(-0.5, 0.5, 3), q / np.linalg.norm(q), [0, 0.085, 0, 1, 0, 0, 0],
                            [0, -0.085, 0, 1, 0, 0, 0], [plan[0], 0.085 + plan[1], 0, 1, 0, 0, 0],
                            [plan[0], -0.085 + plan[1], 0, 1, 0, 0, 0], [float(rng.integers(0, 3))], [1.0]])
        a = np.asarray(ext["footsteps_output"](0.0, np.zeros(0), u, p)).ravel()
        b = np.asarray(d.output(0.0, np.zeros(0), u, p)).ravel()
        assert np.abs(a - b).max() < 1e-12
