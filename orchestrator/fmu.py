"""FMUs as the master sees them: ports from modelDescription.xml, and an instance with a fast path.

Any FMI 2.0 or 3.0 co-simulation FMU works, not only cosot's. FMPy's
low-level classes do the life cycle (instantiate, initialize, terminate) with
their status checks; the hot loop calls the binary's SetReal/DoStep/GetReal
(SetFloat64/GetFloat64) through plain ctypes prototypes on preallocated
buffers, so a macro step allocates nothing.
"""

from __future__ import annotations

import ctypes
import math
import re
import zipfile
from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_void_p
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description

_ELEMENT = re.compile(r"^(.*)\[(\d+(?:,\d+)*)\]$")
REAL_TYPES = ("Real", "Float64", "Float32")


class FMUError(RuntimeError):
    """An FMU that cannot be loaded or that failed an FMI call."""


@dataclass
class Port:
    """One port: a scalar, an FMI 2.0 structured-scalar vector name[1..n], or an FMI 3.0 array."""

    name: str
    causality: str
    variability: str
    type: str
    unit: str
    description: str
    vrs: list[int] = field(default_factory=list)  # FMI 2.0: one per scalar; FMI 3.0: one per variable
    start: list[float | None] = field(default_factory=list)
    size: int = 0


def safe_extract(path: Path) -> str:
    """Extract an FMU, refusing archives whose entries would land outside the target folder."""
    try:
        with zipfile.ZipFile(path) as z:
            for name in z.namelist():
                if name.startswith("/") or ".." in Path(name).parts or "\\" in name:
                    raise FMUError(f"{path}: the archive entry '{name}' points outside the FMU; refusing to extract")
    except zipfile.BadZipFile:
        raise FMUError(f"{path}: not a zip archive (an FMU is a zip file)") from None
    return extract(str(path))


def read_ports(md) -> dict[str, Port]:
    version = int(md.fmiVersion[0])
    ports: dict[str, Port] = {}
    for v in md.modelVariables:
        if v.causality not in ("input", "output", "parameter", "calculatedParameter", "local", "independent"):
            continue
        m = _ELEMENT.match(v.name) if version == 2 else None
        base = m.group(1) if m else v.name
        unit = v.unit or (v.declaredType.unit if getattr(v, "declaredType", None) is not None else None) or ""
        port = ports.get(base)
        if port is None:
            port = ports[base] = Port(base, v.causality, v.variability, v.type, unit, v.description or "")
        if version == 3:
            size = math.prod(int(d.start) if d.start is not None else 1 for d in (v.dimensions or ()))
            starts = _starts(v.start, size)
        else:
            size, starts = 1, [_float(v.start)]
        port.vrs.append(v.valueReference)
        port.start += starts
        port.size += size
    return ports


def _float(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _starts(start, size: int) -> list[float | None]:
    if start is None:
        return [None] * size
    parts = str(start).split()
    values = [_float(p) for p in parts]
    return values if len(values) == size else [values[0] if values else None] * size


class Slave:
    """A running co-simulation instance with preallocated buffers.

    ``in_vrs``/``out_vrs`` are the value references moved every step; the
    master points ``in_values``/``out_values`` at its own numpy buffers.
    """

    def __init__(self, name: str, path: Path, unzipdir: str, md):
        self.name = name
        self.path = path
        self.md = md
        self.version = int(md.fmiVersion[0])
        self.log: list[tuple[int, str]] = []
        ident = md.coSimulation.modelIdentifier
        if self.version == 2:
            from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                                   fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
            from fmpy.logging import addLoggerProxy

            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=ident, instanceName=name)
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(cb))
            self._callbacks = cb
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=ident, instanceName=name)
        self._bind_fast_path()
        self.instantiated = False

    # -- logging
    def _log2(self, env, instance_name, status, category, message):
        self.log.append((status, message.decode(errors="replace")))

    def _log3(self, env, status, category, message):
        self.log.append((status, message.decode(errors="replace")))

    def last_messages(self, n: int = 5) -> str:
        return " | ".join(m for _, m in self.log[-n:])

    # -- the fast path
    def _bind_fast_path(self) -> None:
        dll = self.fmu.dll

        def proto(fname, restype, *argtypes):
            address = ctypes.cast(getattr(dll, fname), c_void_p).value
            return ctypes.CFUNCTYPE(restype, *argtypes)(address)

        if self.version == 2:
            self._set = proto("fmi2SetReal", c_int, c_void_p, c_void_p, c_size_t, c_void_p)
            self._get = proto("fmi2GetReal", c_int, c_void_p, c_void_p, c_size_t, c_void_p)
            self._step = proto("fmi2DoStep", c_int, c_void_p, c_double, c_double, c_int)
        else:
            self._set = proto("fmi3SetFloat64", c_int, c_void_p, c_void_p, c_size_t, c_void_p, c_size_t)
            self._get = proto("fmi3GetFloat64", c_int, c_void_p, c_void_p, c_size_t, c_void_p, c_size_t)
            self._step = proto("fmi3DoStep", c_int, c_void_p, c_double, c_double, c_bool, c_void_p, c_void_p,
                               c_void_p, c_void_p)
            self._flags = (c_bool * 3)()
            self._last = c_double()
            self._flag_ptrs = [ctypes.addressof(self._flags) + i * ctypes.sizeof(c_bool) for i in range(3)]
            self._last_ptr = ctypes.addressof(self._last)

    # -- life cycle (through FMPy, which checks every status)
    def instantiate(self, logging_on: bool = False) -> None:
        if self.version == 2:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        else:
            self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log3)
        self.component = self.fmu.component
        self.instantiated = True

    def setup(self, start: float, stop: float) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start, stopTime=stop)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start, stopTime=stop)

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()

    def terminate_and_free(self) -> None:
        if not self.instantiated:
            return
        try:
            self.fmu.terminate()
        except Exception:
            pass  # an FMU in its error state may refuse; freeing is what matters
        try:
            self.fmu.freeInstance()
        finally:
            self.instantiated = False

    # -- values
    def set_values(self, vrs: np.ndarray, values: np.ndarray) -> int:
        """vrs: uint32 array; values: float64 array (FMI 3.0: the values of all elements)."""
        if self.version == 2:
            return self._set(self.component, vrs.ctypes.data, len(vrs), values.ctypes.data)
        return self._set(self.component, vrs.ctypes.data, len(vrs), values.ctypes.data, len(values))

    def get_values(self, vrs: np.ndarray, values: np.ndarray) -> int:
        if self.version == 2:
            return self._get(self.component, vrs.ctypes.data, len(vrs), values.ctypes.data)
        return self._get(self.component, vrs.ctypes.data, len(vrs), values.ctypes.data, len(values))

    def fast_calls(self, in_vrs: np.ndarray, ubuf: np.ndarray, out_vrs: np.ndarray, out_address: int,
                   n_out: int):
        """(set, set_args, step, step_tail, get, get_args): the hot loop calls
        ``set(*set_args)``, ``step(component, t, h, *step_tail)``, ``get(*get_args)`` on raw addresses,
        so no ctypes or numpy object is made per call."""
        c = self.component
        if self.version == 2:
            set_args = (c, in_vrs.ctypes.data, len(in_vrs), ubuf.ctypes.data)
            get_args = (c, out_vrs.ctypes.data, len(out_vrs), out_address)
            tail = (1,)
        else:
            set_args = (c, in_vrs.ctypes.data, len(in_vrs), ubuf.ctypes.data, len(ubuf))
            get_args = (c, out_vrs.ctypes.data, len(out_vrs), out_address, n_out)
            p = self._flag_ptrs
            tail = (True, p[0], p[1], p[2], self._last_ptr)
        return self._set, set_args, self._step, tail, self._get, get_args

    def do_step(self, t: float, h: float) -> int:
        if self.version == 2:
            return self._step(self.component, t, h, 1)
        p = self._flag_ptrs
        return self._step(self.component, t, h, True, p[0], p[1], p[2], self._last_ptr)

    def get_state(self):
        return self.fmu.getFMUState() if self.version == 3 else self.fmu.getFMUstate()

    def set_state(self, state) -> None:
        self.fmu.setFMUState(state) if self.version == 3 else self.fmu.setFMUstate(state)

    def free_state(self, state) -> None:
        self.fmu.freeFMUState(state) if self.version == 3 else self.fmu.freeFMUstate(state)


def load_model(path: Path):
    """(model description, unzip folder) of an FMU, with clear errors for broken archives."""
    if not path.exists():
        raise FMUError(f"{path}: no such FMU")
    unzipdir = safe_extract(path)
    xml = Path(unzipdir) / "modelDescription.xml"
    if not xml.is_file():
        raise FMUError(f"{path}: the archive has no modelDescription.xml")
    head = xml.read_bytes()
    if b"<!DOCTYPE" in head or b"<!ENTITY" in head:
        raise FMUError(f"{path}: modelDescription.xml declares a DOCTYPE or entities; refusing to read it "
                       "(FMI model descriptions need neither)")
    try:
        md = read_model_description(unzipdir, validate=False)
    except Exception as exc:
        raise FMUError(f"{path}: cannot read modelDescription.xml: {exc}") from None
    if md.coSimulation is None:
        raise FMUError(f"{path}: not a co-simulation FMU (it has no <CoSimulation> element)")
    return md, unzipdir
