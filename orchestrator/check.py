"""`cosot check FMU`: FMPy's validation plus the project's own checks, through real FMI calls.

The checks are the promises every cosot FMU makes (DESIGN.md §3): a default
experiment runs, the FMU state rolls back bit-identically (copy and
serialization), a NaN input is rejected with a message naming the variable,
and an output cannot be set. For FMUs from other tools the last two are cosot
conventions and are reported as such.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from .fmu import open_slave, read_ports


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
        self.unzipdir = str(unzipdir) if unzipdir else extract(str(self.fmu))
        self.slave = open_slave(name, self.fmu, self.unzipdir, self.md)
        self.version = self.slave.version
        self.log = self.slave.log
        self.port_info = read_ports(self.md)
        self.ports = {p.name: (p.vrs, p.size) for p in self.port_info.values()}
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
        vrs, size = self.ports[name]
        return np.array(self.slave.read(vrs, size))

    def set(self, name: str, value) -> None:
        vrs, size = self.ports[name]
        self.slave.write(vrs, np.broadcast_to(np.asarray(value, dtype=float), (size,)).tolist())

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


def check_fmu(path: str | Path, steps: int = 20) -> list[Finding]:
    """Run every check on one FMU; never raises for a bad FMU, it reports."""
    path = Path(path)
    findings: list[Finding] = []
    problems = validate_fmu(str(path))
    findings.append(Finding("fmpy.validation.validate_fmu", not problems, "; ".join(problems)))
    if problems:
        return findings
    md = read_model_description(str(path))
    if md.coSimulation is None:
        findings.append(Finding("co-simulation interface", False, "the FMU has no CoSimulation element"))
        return findings
    exp = md.defaultExperiment
    h = float(exp.stepSize) if exp is not None and exp.stepSize else 1e-3
    tmp = tempfile.mkdtemp(prefix="cosot-check-")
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
        ok = all(np.all(np.isfinite(inst.get(o))) for o in outs)
        out.append(Finding(f"simulate {steps} steps of {h:g} s", ok, "" if ok else "non-finite outputs"))

        state = inst.get_state()
        t0 = inst.time
        inst.step(h), inst.step(h)
        first = np.concatenate([inst.get(o) for o in outs]) if outs else np.zeros(0)
        inst.set_state(state)
        inst.time = t0
        inst.step(h), inst.step(h)
        second = np.concatenate([inst.get(o) for o in outs]) if outs else np.zeros(0)
        same = first.tobytes() == second.tobytes()
        out.append(Finding("get/set FMU state: rerun is bit-identical", same))

        data = inst.serialize(state)
        restored = inst.deserialize(data)
        inst.set_state(restored)
        inst.time = t0
        inst.step(h), inst.step(h)
        third = np.concatenate([inst.get(o) for o in outs]) if outs else np.zeros(0)
        out.append(Finding("serialize/deserialize FMU state: rerun is bit-identical",
                           first.tobytes() == third.tobytes()))
        inst.free_state(state)
        inst.free_state(restored)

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
                inst.set(outs[0], 0.0)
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


def report(path: str | Path, findings: list[Finding]) -> tuple[bool, str]:
    ok = all(f.ok for f in findings)
    lines = [f"{'PASS' if f.ok else 'FAIL'}  {f.name}" + (f": {f.detail}" if f.detail and not f.ok else "")
             for f in findings]
    verdict = f"{Path(path).name}: {'OK' if ok else 'NOT OK'} ({sum(f.ok for f in findings)}/{len(findings)} checks passed)"
    return ok, "\n".join(lines + [verdict])
