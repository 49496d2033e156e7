"""`cosot check FMU`: FMPy's validation plus the project's own checks, through real FMI calls.

The checks are the promises every cosot FMU makes (DESIGN.md §3): a default
experiment runs, the FMU state rolls back bit-identically (copy and
serialization), a NaN input is rejected with a message naming the variable,
and an output cannot be set. For FMUs from other tools the last two are cosot
conventions and are reported as such.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from .fmu import FMUError, check_archive, open_slave, private_extract, read_ports


@dataclass
class Finding:
    name: str
    ok: bool
    detail: str = ""


class Instance:
    """One co-simulation instance of an FMI 2.0 or 3.0 FMU (the master's Slave), with its log captured.

    Values are read and written by port name (a port ``p`` of size n is the
    scalars ``p[1]``..``p[n]`` in FMI 2.0, one array in FMI 3.0) through
    FMPy, which raises on an error status; ``raw`` is FMPy's
    FMU2Slave/FMU3Slave for everything else.
    """

    def __init__(self, fmu: str | Path, unzipdir: str | Path | None = None, name: str = "instance",
                 logging_on: bool = False):
        self.fmu = Path(fmu)
        self.md = read_model_description(str(self.fmu))
        self._own_dir = unzipdir is None
        self.unzipdir = str(unzipdir) if unzipdir else private_extract(self.fmu)
        try:
            self.slave = open_slave(name, self.fmu, self.unzipdir, self.md)
        except BaseException:
            if self._own_dir:
                shutil.rmtree(self.unzipdir, ignore_errors=True)
            raise
        self.version = self.slave.version
        self.log = self.slave.log
        self.port_info = read_ports(self.md)
        self.ports = {p.name: (p.vrs, p.size) for p in self.port_info.values()}  # name -> (value references, size)
        self.slave.instantiate(logging_on)
        self.raw = self.slave.fmu
        self.time = 0.0

    @property
    def last_error(self) -> str:
        errors = [m for s, m in self.log if s >= 3]
        return errors[-1] if errors else ""

    def initialize(self, start: float = 0.0, stop: float | None = None, values: dict | None = None) -> None:
        for name, value in (values or {}).items():
            self.set(name, value)
        self.slave.setup(start, stop)
        self.slave.exit_initialization()
        self.time = start

    def step(self, h: float) -> None:
        self.raw.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def get(self, name: str) -> np.ndarray:
        """The port's values, of its type (floats, ints, bools; strings and bytes in an object array)."""
        port = self.port_info[name]
        values = self.slave.read(port)
        if port.kind.carried:
            return np.array(values, dtype=port.kind.dtype)
        out = np.empty(len(values), dtype=object)
        out[:] = values
        return out

    def set(self, name: str, value) -> None:
        """Every element of the port to ``value`` (one value, or one per element), of its type."""
        port = self.port_info[name]
        values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value] * port.size
        if port.kind.family == "float":
            values = [float(v) for v in values]
        self.slave.write(port, values)

    def get_state(self):
        return self.slave.get_state()

    def set_state(self, state) -> None:
        self.slave.set_state(state)

    def free_state(self, state) -> None:
        self.slave.free_state(state)

    def serialize(self, state) -> bytes:
        return self.slave.serialize_state(state)

    def deserialize(self, data: bytes):
        return self.slave.deserialize_state(data)

    def free(self) -> None:
        if self.raw is not None:
            self.raw.freeInstance()
            self.raw = None
        if self._own_dir:
            shutil.rmtree(self.unzipdir, ignore_errors=True)


def _outputs_and_inputs(inst: Instance):
    outs = sorted(p.name for p in inst.port_info.values() if p.causality == "output")
    ins = sorted(p.name for p in inst.port_info.values() if p.causality == "input")
    return outs, ins


def check_fmu(path: str | Path, steps: int = 20, workdir: str | Path | None = None) -> list[Finding]:
    """Run every check on one FMU; never raises for a bad FMU, it reports. The FMU is extracted into a
    temporary folder inside ``workdir`` (default: the system's temporary folder), removed afterwards."""
    path = Path(path)
    findings: list[Finding] = []
    try:  # what `cosot run` refuses, refused here too, before anything is extracted
        check_archive(path)
    except FMUError as exc:
        findings.append(Finding("a safe archive (what cosot run accepts)", False, str(exc)))
        return findings
    findings.append(Finding("a safe archive (what cosot run accepts)", True))
    try:
        problems = validate_fmu(str(path))
    except Exception as exc:
        problems = [f"{type(exc).__name__}: {exc}"]
    findings.append(Finding("fmpy.validation.validate_fmu", not problems, "; ".join(problems)))
    if problems:
        return findings
    md = read_model_description(str(path))
    if md.coSimulation is None:
        findings.append(Finding("co-simulation interface", False, "the FMU has no CoSimulation element"))
        return findings
    exp = md.defaultExperiment
    h = float(exp.stepSize) if exp is not None and exp.stepSize else 1e-3
    tmp = tempfile.mkdtemp(prefix="cosot-check-", dir=workdir)
    try:
        extract(str(path), tmp)
        findings += _run_checks(path, tmp, h, steps)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return findings


def _run_checks(path: Path, unzipdir: str, h: float, steps: int) -> list[Finding]:
    out: list[Finding] = []
    inst = None
    try:
        inst = Instance(path, unzipdir)
        inst.initialize()
        outs, ins = _outputs_and_inputs(inst)
        for _ in range(steps):
            inst.step(h)
        floats = [o for o in outs if inst.port_info[o].kind.family == "float"]
        ok = all(np.all(np.isfinite(inst.get(o))) for o in floats)
        out.append(Finding(f"simulate {steps} steps of {h:g} s", ok, "" if ok else "non-finite outputs"))

        state = inst.get_state()
        t0 = inst.time
        inst.step(h), inst.step(h)
        first = _snapshot(inst, outs)
        inst.set_state(state)
        inst.time = t0
        inst.step(h), inst.step(h)
        second = _snapshot(inst, outs)
        same = first == second
        out.append(Finding("get/set FMU state: rerun is bit-identical", same))

        data = inst.serialize(state)
        restored = inst.deserialize(data)
        inst.set_state(restored)
        inst.time = t0
        inst.step(h), inst.step(h)
        third = _snapshot(inst, outs)
        out.append(Finding("serialize/deserialize FMU state: rerun is bit-identical", first == third))
        inst.free_state(state)
        inst.free_state(restored)

        ins = [i for i in ins if inst.port_info[i].kind.family == "float"]  # a NaN is a Float's
        if ins:
            name = ins[0]
            try:
                inst.set(name, float("nan"))
                out.append(Finding("NaN input rejected (cosot convention)", False, "a NaN was accepted"))
            except FMICallException:
                named = f"'{name}" in inst.last_error
                out.append(Finding("NaN input rejected, naming the variable (cosot convention)", named,
                                   inst.last_error))
        if outs:
            try:
                inst.set(outs[0], _blank(inst.port_info[outs[0]]))
                out.append(Finding("setting an output is an error", False, "the FMU accepted it"))
            except FMICallException:
                out.append(Finding("setting an output is an error", True))
        inst.raw.reset()
        out.append(Finding("reset after errors", True))
    except Exception as exc:  # the FMU misbehaved: report, do not crash
        detail = f"{type(exc).__name__}: {exc}"
        if inst is not None and inst.last_error:
            detail += f" (FMU log: {inst.last_error})"
        out.append(Finding("FMI calls", False, detail))
    finally:
        if inst is not None:
            try:
                inst.free()
            except Exception as exc:
                out.append(Finding("free instance", False, str(exc)))
    return out


def _snapshot(inst: Instance, outs: list[str]) -> list:
    """Every output's values, bit for bit (a Float's bytes; any other type's values)."""
    return [inst.get(o).tobytes() if inst.port_info[o].kind.family == "float" else tuple(inst.get(o).tolist())
            for o in outs]


def _blank(port):
    """A value of the port's type (what setting an output tries)."""
    return {"float": 0.0, "int": 0, "bool": False, "string": "", "binary": b""}[port.kind.family]


CHECK_TIMEOUT = 120.0
"""Seconds one FMU's checks may take (COSOT_CHECK_TIMEOUT overrides): past that they are stopped and fail."""


def check_timeout() -> float:
    try:
        value = float(os.environ.get("COSOT_CHECK_TIMEOUT", CHECK_TIMEOUT))
    except ValueError:
        return CHECK_TIMEOUT
    return value if value > 0 else CHECK_TIMEOUT


def check_fmu_isolated(path: str | Path, timeout: float | None = None) -> list[Finding]:
    """check_fmu in a child process: an FMU that crashes (a segfault, an abort) or hangs fails its own
    checks, with what happened, and the caller goes on with the next FMU."""
    timeout = check_timeout() if timeout is None else timeout
    work = tempfile.mkdtemp(prefix="cosot-check-")  # the child's extraction: removed here, even if it crashed
    cmd = [sys.executable, "-m", "cosot.orchestrator.check", str(path), work]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)  # killed on a timeout
    except subprocess.TimeoutExpired:
        return [Finding("FMI calls", False, f"the checks did not finish in {timeout:g} s (the FMU hangs?); "
                                            "stopped (COSOT_CHECK_TIMEOUT sets the limit)")]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if proc.returncode < 0:
        try:
            name = signal.Signals(-proc.returncode).name
        except ValueError:
            name = f"signal {-proc.returncode}"
        return [Finding("FMI calls", False, f"the FMU crashed the checking process ({name})")]
    try:
        return [Finding(**f) for f in json.loads(proc.stdout.strip().splitlines()[-1])]
    except (ValueError, IndexError, TypeError):
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return [Finding("FMI calls", False, f"the checking process failed (exit {proc.returncode}): {tail}")]


def report(path: str | Path, findings: list[Finding]) -> tuple[bool, str]:
    ok = all(f.ok for f in findings)
    lines = [f"{'PASS' if f.ok else 'FAIL'}  {f.name}" + (f": {f.detail}" if f.detail and not f.ok else "")
             for f in findings]
    verdict = f"{Path(path).name}: {'OK' if ok else 'NOT OK'} ({sum(f.ok for f in findings)}/{len(findings)} checks passed)"
    return ok, "\n".join(lines + [verdict])


def main(argv: list[str] | None = None) -> int:
    """``python -m cosot.orchestrator.check FMU``: the findings as one JSON line (check_fmu_isolated)."""
    args = sys.argv[1:] if argv is None else argv
    findings = check_fmu(args[0], workdir=args[1] if len(args) > 1 else None)
    sys.stdout.flush()
    print(json.dumps([asdict(f) for f in findings]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
