"""FMUs from another exporter (pythonfmu, built at test time) run beside cosot's own."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from cosot.orchestrator.api import load_system

DOUBLER = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real

    class Doubler(Fmi2Slave):
        author = "cosot tests"
        description = "y = 2 u; z integrates u (explicit Euler)"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.u = 0.0
            self.y = 0.0
            self.z = 0.0
            self.register_variable(Real("u", causality=Fmi2Causality.input))
            self.register_variable(Real("y", causality=Fmi2Causality.output))
            self.register_variable(Real("z", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            self.z += step_size * self.u
            self.y = 2.0 * self.u
            return True
''')


@pytest.fixture(scope="module")
def doubler(tmp_path_factory):
    d = tmp_path_factory.mktemp("pythonfmu")
    (d / "Doubler.py").write_text(DOUBLER)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(d / "Doubler.py"), "-d", str(d)],
                   check=True, capture_output=True, cwd=d)
    return d / "Doubler.fmu"


def test_pythonfmu_fmu_runs_between_cosot_fmus(doubler, toys, tmp_path):
    """cosot clock (FMI 3.0) -> pythonfmu doubler (FMI 2.0) -> cosot gain (FMI 2.0), Gauss-Seidel."""
    config = tmp_path / "mixed.toml"
    config.write_text(f"""
[system]
stop_time = 1.0
step = 0.01
[[components]]
name = "clock"
fmu = "{toys['clock'].fmi3}"
[[components]]
name = "twice"
fmu = "{doubler}"
[[components]]
name = "gain"
fmu = "{toys['gain'].fmi2}"
parameters = {{ a = -0.5 }}
[[connections]]
from = "clock.y"
to = "twice.u"
[[connections]]
from = "twice.y"
to = "gain.u"
""")
    result = load_system(config).run(tmp_path / "run")
    assert result.status == "ok", result.error
    assert result.summary["order"] == ["clock", "twice", "gain"]
    t = result.time
    # after each macro step: the clock shows t, the doubler read it before stepping: y = 2 t, z = sum h t_k
    np.testing.assert_allclose(result["twice.y"][1:], 2 * t[1:], atol=1e-12)
    np.testing.assert_allclose(result["gain.y"][1:], t[1:], atol=1e-12)
    z = np.concatenate([[0.0], np.cumsum(0.01 * t[1:])])
    np.testing.assert_allclose(result["twice.z"], z, atol=1e-12)
