"""1,000 instantiate/initialize/step/rollback/serialize/free cycles under valgrind: nothing leaks."""

from __future__ import annotations

import shutil

import pytest

from cosot.fmus.tools.driver import compile_driver, run_driver

VALGRIND = ("valgrind", "--leak-check=full", "--show-leak-kinds=definite,indirect",
            "--errors-for-leak-kinds=definite,indirect", "--error-exitcode=99", "-q")


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    return compile_driver(tmp_path_factory.mktemp("driver"))


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is installed by .ci/run")
@pytest.mark.parametrize("version", [2, 3])
def test_thousand_cycles_leak_nothing(toy, driver, tmp_path, version):
    fmu = toy.fmi2 if version == 2 else toy.fmi3
    proc = run_driver(driver, fmu, "cycles", 1000, 0.01, tmp_path / "unzip", prefix=VALGRIND)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "cycles 1000 ok" in proc.stdout
    assert "definitely lost" not in proc.stderr and "Invalid" not in proc.stderr, proc.stderr
