"""The generated C of the walking ``sot`` kernel against the Python-evaluated casadi Functions.

One build (casadi CodeGenerator into a temporary folder, gcc -O2 -shared -fPIC),
loaded back with casadi.external, evaluated at seeded random states, inputs and
parameters, and over a short closed kinematic loop.
"""

from __future__ import annotations

import shutil

import casadi as cs
import numpy as np
import pytest

from cosot.models.robot import codegen, talos
from cosot.models.sot import walking_entity
from cosot.models.sot.reference import random_configurations

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    entity = walking_entity()
    folder = tmp_path_factory.mktemp("sot_c")
    funcs = [entity.kernel.init, entity.kernel.step, entity.kernel.output]
    generated = codegen.generate_c(funcs, folder, "sot_walking")
    lib = codegen.compile_shared(generated, folder / "sot_walking.so")
    external = {f.name(): cs.external(f.name(), str(lib.path)) for f in funcs}
    return entity, external, lib


def test_generated_c_names_and_sizes(built):
    entity, external, lib = built
    assert set(external) == {"sot_init", "sot_step", "sot_output"}
    assert external["sot_step"].size1_out(0) == entity.nx
    assert external["sot_output"].size1_out(0) == sum(p.size for p in entity.outputs)
    print(f"\ngenerated C compiled in {lib.seconds:.1f} s")


def test_generated_c_equals_the_python_functions(built):
    entity, external, _ = built
    rng = np.random.default_rng(30)
    U, X = entity.extra["input_layout"], entity.extra["state_layout"]
    worst = 0.0
    for q in random_configurations(talos.model(), 10, seed=31, spread=0.3):
        p = entity.vector("parameters", damping=rng.uniform(1e-3, 0.1), close_loop=float(rng.uniform() < 0.5),
                              base_open_loop=float(rng.uniform() < 0.5))
        x = np.array(entity.kernel.init(p)).ravel()
        np.testing.assert_array_equal(np.array(external["sot_init"](p)).ravel(), x)
        x = x + rng.normal(scale=0.01, size=x.size) * (np.arange(x.size) >= 7)
        X.view(x)["started"][:] = float(rng.uniform() < 0.5)
        u = entity.vector("inputs")
        view = U.view(u)
        view["base_pose"][:] = talos.base_pose_from_q(q)
        view["q"][:] = q[7:]
        for name in ("com_ref", "left_foot_ref", "right_hand_ref"):
            view[name][0:3] += rng.normal(scale=0.05, size=3)
        view["right_hand_vel"][:] = rng.normal(scale=0.1, size=6)
        view["waist_active"][:] = float(rng.uniform() < 0.7)
        py = np.array(entity.kernel.step(0.1, 0.005, x, u, p)).ravel()
        c = np.array(external["sot_step"](0.1, 0.005, x, u, p)).ravel()
        worst = max(worst, np.abs(py - c).max() / max(1.0, np.abs(py).max()))
        y_py = np.array(entity.kernel.output(0.1, py, u, p)).ravel()
        y_c = np.array(external["sot_output"](0.1, c, u, p)).ravel()
        worst = max(worst, np.abs(y_py - y_c).max() / max(1.0, np.abs(y_py).max()))
    assert worst < 1e-12, worst


def test_generated_c_runs_a_kinematic_loop_like_python(built):
    entity, external, _ = built
    U, X = entity.extra["input_layout"], entity.extra["state_layout"]
    p = entity.vector("parameters")
    u = entity.vector("inputs")
    U.view(u)["com_ref"][:] += [0.02, -0.01, 0.0]
    xs = {"py": np.array(entity.kernel.init(p)).ravel()}
    xs["c"] = xs["py"].copy()
    us = {"py": u.copy(), "c": u.copy()}
    step = {"py": entity.kernel.step, "c": external["sot_step"]}
    for k in range(100):
        for side in ("py", "c"):
            xs[side] = np.array(step[side](k * 0.005, 0.005, xs[side], us[side], p)).ravel()
            U.view(us[side])["q"][:] = X.view(xs[side])["q_cmd"]
            U.view(us[side])["base_pose"][:] = X.view(xs[side])["base_cmd"]
    np.testing.assert_allclose(xs["c"], xs["py"], atol=1e-11)
    assert X.view(xs["c"])["task_errors"][2] < 0.01 * 0.0224
