"""Modelica -> casadi translation (models/modelica/translate.py) and its two models.

References: closed-form solutions (mass-damper step response, the human
operator's segment displacements), rumoca's own simulator run with tight
tolerances, and plain numpy for the expression coverage model.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import rumoca

from cosot.models.modelica import translate
from cosot.models.modelica._ir import Ir
from cosot.models.modelica.translate import ModelicaSubsetError, OdeModel, load

MODELS = Path(translate.__file__).parent
TIGHT = rumoca.SimConfig(rtol=1e-10, atol=1e-12)


def rk4_trajectory(model: OdeModel, p, u, t_end: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Times 0, h, ..., t_end and the states there, by classical RK4 with a fixed step."""
    nx, nu, np_ = (model.ode.size1_in(i) for i in (1, 2, 3))
    x, t = ca.SX.sym("x", nx), ca.SX.sym("t")
    us, ps = ca.SX.sym("u", nu), ca.SX.sym("p", np_)

    def f(tt, xx):
        return model.ode(tt, xx, us, ps)

    k1 = f(t, x)
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    step = ca.Function("rk4", [x, t, us, ps], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    n = int(round(t_end / h))
    times = np.arange(n + 1) * h
    x0 = np.asarray(model.init(p)).ravel()
    run = step.mapaccum("run", n)
    xs = run(x0, times[:-1].reshape(1, -1), np.tile(np.reshape(u, (-1, 1)), (1, n)),
             np.tile(np.reshape(p, (-1, 1)), (1, n)))
    return times, np.hstack([x0.reshape(-1, 1), np.asarray(xs)])


def outputs_along(model: OdeModel, times, xs, u, p) -> np.ndarray:
    n = len(times)
    ys = model.output.map(n)(times.reshape(1, -1), xs, np.tile(np.reshape(u, (-1, 1)), (1, n)),
                             np.tile(np.reshape(p, (-1, 1)), (1, n)))
    return np.asarray(ys)


def defaults(model: OdeModel) -> dict[str, np.ndarray]:
    return {v.name: np.array(v.start) for v in model.parameters}


def pack(model: OdeModel, values: dict[str, np.ndarray]) -> np.ndarray:
    return np.concatenate([np.atleast_1d(values[v.name]).astype(float) for v in model.parameters])


# -- Admittance: eq. 11, paper 000 -----------------------------------------------------

@pytest.fixture(scope="module")
def admittance() -> OdeModel:
    return load(MODELS / "Admittance.mo")


def mass_damper_step(t, M, B, f):
    """Closed-form response of M r'' + B r' = f from rest: (r, r')."""
    decay = 1.0 - np.exp(-np.outer(t, B / M))
    return (f / B) * (t[:, None] - (M / B) * decay), (f / B) * decay


def test_admittance_interface(admittance):
    assert [v.name for v in admittance.states] == ["displacement", "velocity"]
    assert [v.name for v in admittance.inputs] == ["wrench"]
    assert [v.name for v in admittance.outputs] == ["displacement", "velocity"]
    assert [(v.name, v.size) for v in admittance.parameters] == [("M", 6), ("B", 6)]
    M, B = admittance.parameters
    assert M.min == 1e-6 and B.min == 0.0
    assert M.start == (8.0,) * 3 + (1.0,) * 3 and B.start == (80.0,) * 3 + (10.0,) * 3
    assert all(v.unit == "" and v.description for v in admittance.parameters + admittance.inputs)
    assert admittance.ode.name_in() == ["t", "x", "u", "p"]
    assert admittance.ode.name_out() == ["xdot"]
    assert admittance.output.name_out() == ["y"] and admittance.init.name_in() == ["p"]
    assert np.all(np.asarray(admittance.init(pack(admittance, defaults(admittance)))) == 0)


@pytest.mark.parametrize("M, B", [
    (np.array([8.0, 8.0, 8.0, 1.0, 1.0, 1.0]), np.array([80.0, 80.0, 80.0, 10.0, 10.0, 10.0])),
    (np.array([2.0, 4.0, 8.0, 0.5, 0.25, 1.5]), np.array([10.0, 40.0, 20.0, 3.0, 1.0, 5.0])),
])
def test_admittance_step_response_matches_closed_form(admittance, M, B):
    wrench = np.array([10.0, -5.0, 2.0, 1.0, -0.5, 0.2])
    times, xs = rk4_trajectory(admittance, np.concatenate([M, B]), wrench, 1.0, 1e-3)
    r, v = mass_damper_step(times, M, B, wrench)
    for numeric, exact in ((xs[:6].T, r), (xs[6:].T, v)):
        scale = np.max(np.abs(exact), axis=0)
        assert np.all(np.abs(numeric - exact) <= 1e-6 * scale)
    ys = outputs_along(admittance, times, xs, wrench, np.concatenate([M, B]))
    np.testing.assert_array_equal(ys, xs)


def test_admittance_matches_rumoca_simulator(admittance, tmp_path):
    # rumoca 0.10.2's simulator takes no time-varying (nor constant) inputs=, so the
    # reference drives the model from a wrapper that binds the wrench in an equation.
    shutil.copy(MODELS / "Admittance.mo", tmp_path)
    (tmp_path / "AdmittanceStep.mo").write_text(
        "model AdmittanceStep\n"
        "  Admittance adm(M = {2, 4, 8, 0.5, 0.25, 1.5}, B = {10, 40, 20, 3, 1, 5});\n"
        "equation\n"
        "  adm.wrench = {10, -5, 2, 1, -0.5, 0.2};\n"
        "end AdmittanceStep;\n")
    ref = rumoca.Session().load(str(tmp_path / "AdmittanceStep.mo"), model="AdmittanceStep")
    result = ref.simulate(t=(0.0, 1.0), dt=0.01, config=TIGHT)
    M = np.array([2, 4, 8, 0.5, 0.25, 1.5])
    B = np.array([10, 40, 20, 3, 1, 5.0])
    times, xs = rk4_trajectory(admittance, np.concatenate([M, B]),
                               [10, -5, 2, 1, -0.5, 0.2], 1.0, 1e-3)
    np.testing.assert_allclose(np.asarray(result.time), times[::10], atol=1e-12)
    for k, name in enumerate([f"adm.displacement[{i}]" for i in range(1, 7)]
                             + [f"adm.velocity[{i}]" for i in range(1, 7)]):
        reference = np.asarray(result[name])
        assert np.max(np.abs(xs[k, ::10] - reference)) <= 1e-6 * np.max(np.abs(reference))


# -- HumanOperator ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def human() -> OdeModel:
    return load(MODELS / "HumanOperator.mo")


SEGMENTS = ["T_stand_begin", "T_forward", "T_sideways", "T_turn", "T_backward", "T_stand_end"]


def analytic_segment_ends(par: dict) -> list[tuple[float, float, float, float]]:
    """(t, px, py, yaw) at the end of each segment: a segment of duration D at
    speed v moves exactly v (D - ramp) along its direction."""
    px, py, yaw = float(par["x0"][0]), float(par["y0"][0]), float(par["yaw0"][0])
    ramp = float(par["ramp"][0])
    t = 0.0
    ends = []
    for name in SEGMENTS:
        D = float(par[name][0])
        travel = D - ramp
        if name == "T_forward":
            px += par["v_forward"][0] * travel * np.cos(yaw)
            py += par["v_forward"][0] * travel * np.sin(yaw)
        elif name == "T_sideways":
            px -= par["v_sideways"][0] * travel * np.sin(yaw)
            py += par["v_sideways"][0] * travel * np.cos(yaw)
        elif name == "T_turn":
            yaw += par["turn_rate"][0] * travel
        elif name == "T_backward":
            px -= par["v_backward"][0] * travel * np.cos(yaw)
            py -= par["v_backward"][0] * travel * np.sin(yaw)
        t += D
        ends.append((t, px, py, yaw))
    return ends


def test_human_interface(human):
    assert [v.name for v in human.states] == ["px", "py", "yaw"]
    assert human.inputs == ()
    assert [(v.name, v.size) for v in human.outputs] == [("hand_pose", 7), ("hand_twist", 6)]
    par = defaults(human)
    assert sum(par[name][0] for name in SEGMENTS) == pytest.approx(19.0)
    assert {v.name: v.unit for v in human.parameters}["turn_rate"] == "rad/s"


CUSTOM = {"T_stand_begin": 0.5, "T_forward": 3.0, "T_sideways": 2.5, "T_turn": 3.5,
          "T_backward": 2.0, "T_stand_end": 1.0, "v_forward": 0.2, "v_sideways": -0.08,
          "turn_rate": -0.3, "v_backward": 0.1, "ramp": 0.75, "x0": -0.1, "y0": 0.3,
          "z0": 0.9, "yaw0": 0.4}


@pytest.mark.parametrize("overrides", [{}, CUSTOM], ids=["defaults", "custom"])
def test_human_segment_ends_match_closed_form(human, overrides):
    par = defaults(human)
    par.update({k: np.array([v]) for k, v in overrides.items()})
    p = pack(human, par)
    h = 1e-3  # every segment boundary and ramp end falls on a step
    ends = analytic_segment_ends(par)
    times, xs = rk4_trajectory(human, p, [], ends[-1][0], h)
    for t_end, px, py, yaw in ends:
        k = int(round(t_end / h))
        assert abs(xs[0, k] - px) <= 1e-6 and abs(xs[1, k] - py) <= 1e-6
        assert abs(xs[2, k] - yaw) <= 1e-6
    ys = outputs_along(human, times, xs, [], p)
    pose, twist = ys[:7], ys[7:]
    np.testing.assert_allclose(np.linalg.norm(pose[3:], axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(pose[:2], xs[:2], atol=1e-15)
    np.testing.assert_allclose(pose[2], par["z0"][0])
    np.testing.assert_allclose(pose[3], np.cos(xs[2] / 2), atol=1e-15)
    np.testing.assert_allclose(pose[6], np.sin(xs[2] / 2), atol=1e-15)
    np.testing.assert_array_equal(pose[4:6], 0.0)
    xdot = np.asarray(human.ode.map(len(times))(times.reshape(1, -1), xs, np.zeros((0, len(times))),
                                                np.tile(p.reshape(-1, 1), (1, len(times)))))
    np.testing.assert_allclose(twist[[0, 1, 5]], xdot, atol=1e-15)
    np.testing.assert_array_equal(twist[2:5], 0.0)
    standing = (times <= ends[0][0]) | (times >= ends[4][0])
    assert np.all(np.abs(twist[:, standing]) < 1e-15)
    # mid-forward segment, past the ramp: full speed along the heading
    k = int(round((ends[0][0] + par["T_forward"][0] / 2) / h))
    heading = par["yaw0"][0]
    np.testing.assert_allclose(twist[:2, k], par["v_forward"][0] * np.array(
        [np.cos(heading), np.sin(heading)]), atol=1e-12)


def test_human_matches_rumoca_simulator(human):
    ref = rumoca.Session().load(str(MODELS / "HumanOperator.mo"), model="HumanOperator")
    result = ref.simulate(t=(0.0, 19.0), dt=0.01, config=TIGHT)
    p = pack(human, defaults(human))
    times, xs = rk4_trajectory(human, p, [], 19.0, 1e-3)
    np.testing.assert_allclose(np.asarray(result.time), times[::10], atol=1e-9)
    ys = outputs_along(human, times[::10], xs[:, ::10], [], p)
    for k, name in enumerate(["px", "py", "yaw"]):
        np.testing.assert_allclose(xs[k, ::10], np.asarray(result[name]), atol=1e-6)
    for k, name in enumerate([f"hand_pose[{i}]" for i in range(1, 8)]
                             + [f"hand_twist[{i}]" for i in range(1, 7)]):
        np.testing.assert_allclose(ys[k], np.asarray(result[name]), atol=1e-6)


# -- coverage of the accepted subset ---------------------------------------------------

FEATURES = """\
model Features "every construct of the accepted subset"
  parameter Integer n = 3;
  parameter Real a = 2 "free";
  parameter Real b = 3 * a + 1 "calculated from a";
  parameter Real K[2, 2] = [1, 2; 3, 4];
  parameter Real w[n](each min = -1, each max = 5, each unit = "m") = linspace(0, 1, n);
  constant Real c = 0.5;
  input Real u[2](each start = 0.1);
  Real x[n](start = w * a);
  Real q[2](each start = b);
  output Real y[5];
  output Real s;
  Real M[2, 2];
equation
  for i in 1:2:n loop
    der(x[i]) = -x[i] + u[1];
  end for;
  der(x[2]) = if time < 1 then 1 elseif time < 2 then 2 else 3;
  der(q) = transpose(K) * q + cross({u[1], u[2], 0.0}, {0.0, 0.0, 1.0})[1:2];
  M = K ^ 2 + identity(2) * c + diagonal({1.0, 2.0}) .* outerProduct(q, q) - fill(1.0, 2, 2);
  y[1] = sum(M) + product({a, b});
  y[2] = min(x) + max(x[1], x[end]) + abs(-x[2]) + sqrt(a) + sign(-3.0);
  y[3] = sin(x[1]) + cos(x[2]) + tan(0.1) + asin(0.5) + acos(0.5) + atan(x[3]) + atan2(x[2], x[3]);
  y[4] = exp(x[1]) + log(a) + log10(b) + sinh(0.2) + cosh(0.2) + tanh(x[3]) + a ^ 0.5
    + (skew({1.0, 2.0, 3.0}) * x) * ones(3);
  y[5] = {1, 2} * u + x[2:3] * {1, -1} + (x .* w) * {1, 1, 1} + noEvent(if u[1] > 0 then 1 else 0)
    + smooth(1, u[2]) + (x ./ {1, 2, 4}) * (x .^ 2) + size(K, 1);
  s = time + c;
end Features;
"""


def features_reference(t, x, q, u, a, K, w):
    b, c = 3 * a + 1, 0.5
    xdot = [-x[0] + u[0], 1.0 if t < 1 else 2.0 if t < 2 else 3.0, -x[2] + u[0]]
    qdot = K.T @ q + np.array([u[1], -u[0]])
    M = K @ K + np.eye(2) * c + np.diag([1.0, 2.0]) * np.outer(q, q) - 1.0
    skew = np.array([[0, -3, 2], [3, 0, -1], [-2, 1, 0.0]])
    y = [M.sum() + a * b,
         x.min() + max(x[0], x[2]) + abs(x[1]) + np.sqrt(a) - 1,
         np.sin(x[0]) + np.cos(x[1]) + np.tan(0.1) + np.arcsin(0.5) + np.arccos(0.5)
         + np.arctan(x[2]) + np.arctan2(x[1], x[2]),
         np.exp(x[0]) + np.log(a) + np.log10(b) + np.sinh(0.2) + np.cosh(0.2) + np.tanh(x[2])
         + a ** 0.5 + (skew @ x).sum(),
         u @ [1, 2] + x[1] - x[2] + x @ w + (u[0] > 0) + u[1] + (x / [1, 2, 4]) @ x ** 2 + 2,
         t + c]
    return np.concatenate([xdot, qdot]), np.array(y)


@pytest.fixture(scope="module")
def features(tmp_path_factory) -> OdeModel:
    path = tmp_path_factory.mktemp("features") / "Features.mo"
    path.write_text(FEATURES)
    return load(path)


def test_features_interface(features):
    assert features.description == "every construct of the accepted subset"
    assert [(v.name, v.size) for v in features.parameters] == [("a", 1), ("K", 4), ("w", 3)]
    a, K, w = features.parameters
    assert (w.start, w.min, w.max, w.unit) == ((0.0, 0.5, 1.0), -1.0, 5.0, "m")
    assert a.description == "free" and K.start == (1.0, 2.0, 3.0, 4.0)
    assert [v.start for v in features.states] == [(0.0, 1.0, 2.0), (7.0, 7.0)]
    assert features.inputs[0].start == (0.1, 0.1)
    np.testing.assert_allclose(np.asarray(features.init([1.5, 1, 2, 3, 4, 0, 0.5, 1])).ravel(),
                               [0, 0.75, 1.5, 5.5, 5.5])


@pytest.mark.parametrize("t", [0.5, 1.5, 2.5])
@pytest.mark.parametrize("a", [2.0, 1.5])
def test_features_match_numpy(features, t, a):
    rng = np.random.default_rng(7)
    x, q, u = rng.uniform(-0.9, 0.9, 3), rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
    K, w = np.array([[1.0, -2.0], [0.5, 3.0]]), np.array([0.2, -0.4, 0.9])
    p = np.concatenate([[a], K.ravel(), w])
    xdot, y = features_reference(t, x, q, u, a, K, w)
    xs = np.concatenate([x, q])
    np.testing.assert_allclose(np.asarray(features.ode(t, xs, u, p)).ravel(), xdot, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(features.output(t, xs, u, p)).ravel(), y, rtol=1e-12)


def test_sorted_explicit_and_linear_implicit_systems(tmp_path):
    path = tmp_path / "Blocks.mo"
    path.write_text("""\
model Blocks
  Real x(start = 0.5);
  Real v(start = 1);
  Real a;
  Real b;
  output Real z1;
  output Real z2;
equation
  z2 = z1^2;
  z1 = sin(x);
  (1 + x^2) * der(x) = z2;
  der(v) + a = 1;
  der(v) - a = b * x;
  b = 2 * v;
end Blocks;
""")
    model = load(path)
    x, v = 0.3, -0.7
    z2 = np.sin(x) ** 2
    b = 2 * v
    expected = [z2 / (1 + x ** 2), (1 + b * x) / 2]
    np.testing.assert_allclose(np.asarray(model.ode(0, [x, v], [], [])).ravel(), expected)
    np.testing.assert_allclose(np.asarray(model.output(0, [x, v], [], [])).ravel(),
                               [np.sin(x), z2])


# -- the error path --------------------------------------------------------------------

UNSUPPORTED = [
    ("WhenClause", 5, "when-clause", """\
model WhenClause
  Real x(start = 1);
equation
  der(x) = -x;
  when x < 0.5 then
    reinit(x, 1);
  end when;
end WhenClause;
"""),
    ("Implicit", 6, "nonlinear in y", """\
model Implicit
  Real x(start = 1);
  Real y;
equation
  der(x) = -y;
  y^3 + y = x;
end Implicit;
"""),
    ("ImplicitLoop", 7, "nonlinear in y[1]", """\
model ImplicitLoop
  Real x[3](each start = 1);
  Real y[3];
equation
  for i in 1:3 loop
    der(x[i]) = -y[i];
    y[i] * y[i] = x[i];
  end for;
end ImplicitLoop;
"""),
    ("SwitchOnUnknown", 6, "nonlinear in y", """\
model SwitchOnUnknown
  Real x(start = 1);
  Real y;
equation
  der(x) = -x;
  y = if y > 0 then x else 1;
end SwitchOnUnknown;
"""),
    ("Algorithm", 7, "algorithm section", """\
model Algorithm
  Real x(start = 1);
  Real y;
equation
  der(x) = -y;
algorithm
  y := 2 * x;
end Algorithm;
"""),
    ("DiscreteVariable", 3, "discrete variable 'd'", """\
model DiscreteVariable
  Real x(start = 1);
  discrete Real d(start = 0);
equation
  der(x) = -x + d;
  when time > 1 then
    d = 1;
  end when;
end DiscreteVariable;
"""),
    ("IntegerVariable", 3, "Integer variable 'n'", """\
model IntegerVariable
  Real x(start = 1);
  Integer n;
equation
  n = if x > 0.5 then 1 else 2;
  der(x) = -x * n;
end IntegerVariable;
"""),
    ("UnknownFunction", 4, "unknown function 'foo'", """\
model UnknownFunction
  Real x(start = 1);
equation
  der(x) = -foo(x);
end UnknownFunction;
"""),
    ("UserFunction", 10, "call to function 'twice'", """\
model UserFunction
  function twice
    input Real a;
    output Real b;
  algorithm
    b := 2 * a;
  end twice;
  Real x(start = 1);
equation
  der(x) = -twice(x);
end UserFunction;
"""),
    ("ExternalFunction", 9, "external function 'ccos'", """\
model ExternalFunction
  function ccos
    input Real a;
    output Real b;
  external "C" b = cos(a);
  end ccos;
  Real x(start = 1);
equation
  der(x) = -ccos(x);
end ExternalFunction;
"""),
    ("EventFunction", 4, "floor()", """\
model EventFunction
  Real x(start = 1);
equation
  der(x) = -floor(x);
end EventFunction;
"""),
    ("InitialEquation", 4, "initial equation", """\
model InitialEquation
  Real x;
initial equation
  x = 2;
equation
  der(x) = -x;
end InitialEquation;
"""),
    ("Delay", 6, "delay()", """\
model Delay
  Real x(start = 1);
  Real y;
equation
  der(x) = -x;
  y = delay(x, 0.1);
end Delay;
"""),
    ("SyntaxError", 3, "rumoca cannot compile", """\
model SyntaxError
  Real x(start = 1)
equation
  der(x) = -x;
end SyntaxError;
"""),
]


@pytest.mark.parametrize("name, line, what, source", UNSUPPORTED,
                         ids=[case[0] for case in UNSUPPORTED])
def test_unsupported_models_name_file_and_line(tmp_path, name, line, what, source):
    path = tmp_path / f"{name}.mo"
    path.write_text(source)
    with pytest.raises(ModelicaSubsetError) as caught:
        load(path)
    message = str(caught.value)
    assert f"{path}:{line}: " in message, message
    assert what in message, message
    assert message.count("(") >= 1 and message.rstrip().endswith(")"), message
    assert caught.value.file == str(path)


def test_schema_version_is_checked(admittance):
    dae = rumoca.Session().load(str(MODELS / "Admittance.mo")).to_dict("dae")
    Ir(dae, "Admittance.mo")
    dae["schema_version"] = 44
    with pytest.raises(RuntimeError, match="schema version 44"):
        Ir(dae, "Admittance.mo")


def test_missing_file_is_a_file_not_found_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "Nope.mo")
