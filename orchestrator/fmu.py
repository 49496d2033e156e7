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
import os
import re
import shutil
import tempfile
import weakref
import zipfile
import zlib
from abc import ABC, abstractmethod
from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_void_p
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description

from .cache import cached_extraction
from .limits import archive_problem, declares_doctype, file_kind_problem, read_member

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
    lo: list[float | None] = field(default_factory=list)  # the valid range per element (None: unbounded)
    hi: list[float | None] = field(default_factory=list)
    element_units: list[str] = field(default_factory=list)  # per element ("" none): a wrench's N, then N.m
    element_descriptions: list[str] = field(default_factory=list)  # per element: a joint's name among them


def check_archive(path: Path) -> None:
    """Refuse, before anything is extracted, an FMU that is not a zip, whose entries would land outside its
    folder or are links, that is too big uncompressed (COSOT_MAX_ARCHIVE_BYTES), or whose modelDescription.xml
    is missing, too big (COSOT_MAX_DESCRIPTION_BYTES) or declares a DOCTYPE or entities (any encoding)."""
    problem = file_kind_problem(path)
    if problem:
        raise FMUError(f"{path}: {problem}")
    try:
        with zipfile.ZipFile(path) as z:
            problem = archive_problem(z)
            if problem:
                raise FMUError(f"{path}: {problem}; refusing to extract it")
            try:
                xml = read_member(z, "modelDescription.xml", "modelDescription.xml")
            except KeyError:
                raise FMUError(f"{path}: the archive has no modelDescription.xml") from None
            except ValueError as exc:
                raise FMUError(f"{path}: {exc}; refusing to read it") from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, NotImplementedError, zlib.error) as exc:
        detail = "not a zip archive (an FMU is a zip file)" if isinstance(exc, zipfile.BadZipFile) else \
            f"a damaged archive ({exc})"
        raise FMUError(f"{path}: {detail}") from None
    if declares_doctype(xml):
        raise FMUError(f"{path}: modelDescription.xml declares a DOCTYPE or entities; refusing to read it "
                       "(FMI model descriptions need neither)")


def private_extract(path: Path) -> str:
    """A temporary folder (named cosot-fmu-*) holding the extracted FMU, removed again if extraction fails."""
    folder = tempfile.mkdtemp(prefix="cosot-fmu-")
    try:
        extract(str(path), unzipdir=folder)
        return folder
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise


def safe_extract(path: Path, private: bool = False) -> tuple[str, bool]:
    """(folder, owned) of an extracted FMU, refusing what :func:`check_archive` refuses.

    The folder is the shared one of the FMU cache (orchestrator/cache.py: one per FMU content, reused by
    later runs; ``owned`` False) unless ``private`` or the cache is off or unwritable: then a temporary
    folder the caller removes (``owned`` True).
    """
    check_archive(path)
    try:
        if not private:
            folder = cached_extraction(path, lambda fmu, into: extract(str(fmu), unzipdir=str(into)))
            if folder is not None:
                return str(folder), False
        return private_extract(path), True
    except (zipfile.BadZipFile, EOFError, NotImplementedError, zlib.error) as exc:
        raise FMUError(f"{path}: cannot extract it: {exc}") from None


def discard(unzipdir: str) -> None:
    """Remove an extraction of an FMU that was refused (a private one or its FMU-cache entry)."""
    shutil.rmtree(unzipdir, ignore_errors=True)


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
        if port.unit != unit:  # FMI 2.0 scalars of one port with other units (a wrench: N, N.m): mixed units
            port.unit = ""
        port.vrs.append(v.valueReference)
        port.start += starts
        port.size += size
        port.lo += [_float(getattr(v, "min", None))] * size
        port.hi += [_float(getattr(v, "max", None))] * size
        descriptions, units = _elements(v.description or "", unit, size) if version == 3 else \
            ([v.description or ""], [unit])
        port.element_units += units
        port.element_descriptions += descriptions
    return ports


def _elements(description: str, unit: str, size: int) -> tuple[list[str], list[str]]:
    """(description, unit) per element: an FMI 3.0 array that lists its elements ("...; elements: a, b [N], ...",
    as cosot writes it) gives each its name and, with mixed units, its unit; else every element shares both."""
    head, sep, listed = description.rpartition("; elements: ")
    names = [n.strip() for n in listed.split(",")] if sep else []
    if not sep or len(names) != size:
        return [description] * size, [unit] * size
    descriptions, units = [], []
    for n in names:
        name, _, u = n.partition(" [")
        descriptions.append(f"{head} [{name}]")
        units.append(u.rstrip("]") if u else unit)
    return descriptions, units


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


class Slave(ABC):
    """A running co-simulation instance: the life cycle through FMPy, values through the binary.

    FMPy's FMU2Slave/FMU3Slave (``fmu``) do the life cycle with their status
    checks; ``set``/``get``/``step`` are ctypes prototypes of the binary's
    SetReal/GetReal/DoStep (SetFloat64/GetFloat64/DoStep), called on raw
    addresses so the step loop allocates nothing. Make one with
    :func:`open_slave`.
    """

    version: int  # 2 or 3
    _PROTOTYPES: tuple  # (name, argument types) of the binary's set, get and step

    def __init__(self, name: str, path: Path, unzipdir: str, md):
        self.name = name
        self.path = path
        self.md = md
        self.log: list[tuple[int, str]] = []
        self.fmu = self._open(unzipdir)
        self.set, self.get, self.step = (self._bind(fname, argtypes) for fname, argtypes in self._PROTOTYPES)
        self.component: int | None = None
        self.instantiated = False

    def _bind(self, fname: str, argtypes: tuple):
        """The binary's function ``fname`` as a plain ctypes prototype returning the FMI status."""
        address = ctypes.cast(getattr(self.fmu.dll, fname), c_void_p).value
        return ctypes.CFUNCTYPE(c_int, *argtypes)(address)

    @abstractmethod
    def _open(self, unzipdir: str):
        """FMPy's slave object for this FMU."""

    def _logged(self, status, message) -> None:
        self.log.append((status, message.decode(errors="replace")))

    def last_messages(self, n: int = 5) -> str:
        return " | ".join(m for _, m in self.log[-n:])

    # -- life cycle (through FMPy, which checks every status)
    @abstractmethod
    def _instantiate(self, logging_on: bool) -> None: ...

    def instantiate(self, logging_on: bool = False) -> None:
        self._instantiate(logging_on)
        self.component = self.fmu.component
        self.instantiated = True

    @abstractmethod
    def setup(self, start: float, stop: float | None) -> None:
        """Set up the experiment and enter initialization mode."""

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

    # -- values on raw addresses (an FMI status back, nothing raised)
    @abstractmethod
    def value_args(self, vrs: int, n_vrs: int, values: int, n_values: int) -> tuple:
        """The arguments of ``set``/``get`` for ``n_vrs`` value references and ``n_values`` values."""

    step_tail: tuple  # the arguments of ``step`` after (component, t, h)

    def set_values(self, vrs: np.ndarray, values: np.ndarray) -> int:
        """vrs: uint32 array; values: float64 array (FMI 3.0: the values of all elements)."""
        return self.set(*self.value_args(vrs.ctypes.data, len(vrs), values.ctypes.data, len(values)))

    def get_values(self, vrs: np.ndarray, values: np.ndarray) -> int:
        return self.get(*self.value_args(vrs.ctypes.data, len(vrs), values.ctypes.data, len(values)))

    def do_step(self, t: float, h: float) -> int:
        return self.step(self.component, t, h, *self.step_tail)

    @abstractmethod
    def set_elements(self, port: Port, elements: list[int], values: list[float]) -> int:
        """Set the 0-based ``elements`` of ``port`` to ``values``; the FMI status."""

    # -- values through FMPy (raising on an error status)
    @abstractmethod
    def read(self, vrs: list[int], size: int) -> list[float]:
        """The ``size`` values of the variables ``vrs``."""

    @abstractmethod
    def write(self, vrs: list[int], values: list[float]) -> None: ...

    # -- FMU state
    @abstractmethod
    def get_state(self): ...

    @abstractmethod
    def set_state(self, state) -> None: ...

    @abstractmethod
    def free_state(self, state) -> None: ...

    @abstractmethod
    def serialize_state(self, state) -> bytes: ...

    @abstractmethod
    def deserialize_state(self, data: bytes): ...


_LOG_SINKS: "weakref.WeakValueDictionary[int, Slave]" = weakref.WeakValueDictionary()
_NEXT_SINK = [0]
_FMI2_LOGGER = None  # the one fmi2CallbackLoggerTYPE every FMI 2.0 instance gets (kept alive here)


def _register_log_sink(slave: "Slave") -> int:
    """A process-unique componentEnvironment for ``slave``'s FMI 2.0 instance."""
    _NEXT_SINK[0] += 1
    _LOG_SINKS[_NEXT_SINK[0]] = slave
    return _NEXT_SINK[0]


def _fmi2_logger(env, name, status, category, message) -> None:
    slave = _LOG_SINKS.get(env or 0)
    if slave is not None:
        slave._logged(status, message)


class Fmi2Slave(Slave):
    """FMI 2.0: one value reference per scalar."""

    version = 2
    _PROTOTYPES = (("fmi2SetReal", (c_void_p, c_void_p, c_size_t, c_void_p)),
                   ("fmi2GetReal", (c_void_p, c_void_p, c_size_t, c_void_p)),
                   ("fmi2DoStep", (c_void_p, c_double, c_double, c_int)))
    step_tail = (1,)  # noSetFMUStatePriorToCurrentPoint

    def _open(self, unzipdir: str):
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        from fmpy.logging import addLoggerProxy

        md = self.md
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=self.name)
        cb = fmi2CallbackFunctions()
        # FMPy's logger proxy (it formats the variadic message) keeps one logger for the whole process: the
        # last one given. So every instance gives the same one, _fmi2_logger, and its own componentEnvironment,
        # by which the message reaches the instance that made it.
        global _FMI2_LOGGER
        if _FMI2_LOGGER is None:
            _FMI2_LOGGER = fmi2CallbackLoggerTYPE(_fmi2_logger)
        cb.logger = _FMI2_LOGGER
        self._env = _register_log_sink(self)
        cb.componentEnvironment = self._env
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self._callbacks = cb
        return fmu

    def _instantiate(self, logging_on: bool) -> None:
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)

    def setup(self, start: float, stop: float | None) -> None:
        self.fmu.setupExperiment(startTime=start, stopTime=stop)
        self.fmu.enterInitializationMode()

    def value_args(self, vrs: int, n_vrs: int, values: int, n_values: int) -> tuple:
        return self.component, vrs, n_vrs, values

    def set_elements(self, port: Port, elements: list[int], values: list[float]) -> int:
        return self.set_values(np.array([port.vrs[k] for k in elements], dtype=np.uint32), np.array(values))

    def read(self, vrs: list[int], size: int) -> list[float]:
        return self.fmu.getReal(vrs)

    def write(self, vrs: list[int], values: list[float]) -> None:
        self.fmu.setReal(vrs, values)

    def get_state(self):
        return self.fmu.getFMUstate()

    def set_state(self, state) -> None:
        self.fmu.setFMUstate(state)

    def free_state(self, state) -> None:
        self.fmu.freeFMUstate(state)

    def serialize_state(self, state) -> bytes:
        return bytes(self.fmu.serializeFMUstate(state))

    def deserialize_state(self, data: bytes):
        return self.fmu.deSerializeFMUstate(data)


class Fmi3Slave(Slave):
    """FMI 3.0: one value reference per variable, an array set and read whole."""

    version = 3
    _PROTOTYPES = (("fmi3SetFloat64", (c_void_p, c_void_p, c_size_t, c_void_p, c_size_t)),
                   ("fmi3GetFloat64", (c_void_p, c_void_p, c_size_t, c_void_p, c_size_t)),
                   ("fmi3DoStep", (c_void_p, c_double, c_double, c_bool, c_void_p, c_void_p, c_void_p, c_void_p)))

    def __init__(self, name: str, path: Path, unzipdir: str, md):
        super().__init__(name, path, unzipdir, md)
        # DoStep's out-arguments: eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
        self._flags = (c_bool * 3)()
        self._last = c_double()
        flags = [ctypes.addressof(self._flags) + i * ctypes.sizeof(c_bool) for i in range(3)]
        self.step_tail = (True, *flags, ctypes.addressof(self._last))  # noSetFMUStatePriorToCurrentPoint first
        self._readable = False  # GetFloat64 is allowed from initialization mode on
        self._unread: dict[str, np.ndarray] = {}  # arrays set element-wise before that

    def _open(self, unzipdir: str):
        from fmpy.fmi3 import FMU3Slave

        md = self.md
        return FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                         instanceName=self.name)

    def _instantiate(self, logging_on: bool) -> None:
        self.fmu.instantiate(loggingOn=logging_on,
                             logMessage=lambda env, status, category, message: self._logged(status, message))

    def setup(self, start: float, stop: float | None) -> None:
        self.fmu.enterInitializationMode(startTime=start, stopTime=stop)
        self._readable = True

    def value_args(self, vrs: int, n_vrs: int, values: int, n_values: int) -> tuple:
        return self.component, vrs, n_vrs, values, n_values

    def set_elements(self, port: Port, elements: list[int], values: list[float]) -> int:
        """The other elements keep their values: read from the FMU, or before initialization mode (no
        GetFloat64 then) the start values with what was set since."""
        vrs = np.array(port.vrs, dtype=np.uint32)
        if len(elements) == port.size:
            buf = np.empty(port.size)
        elif self._readable:
            buf = np.empty(port.size)
            status = self.get_values(vrs, buf)
            if status > 1:
                return status
        else:
            buf = self._unread.get(port.name)
            if buf is None:
                buf = np.array([0.0 if v is None else v for v in port.start])
        buf[elements] = values
        if not self._readable:
            self._unread[port.name] = buf
        return self.set_values(vrs, buf)

    def read(self, vrs: list[int], size: int) -> list[float]:
        return self.fmu.getFloat64(vrs, nValues=size)

    def write(self, vrs: list[int], values: list[float]) -> None:
        self.fmu.setFloat64(vrs, values)

    def get_state(self):
        return self.fmu.getFMUState()

    def set_state(self, state) -> None:
        self.fmu.setFMUState(state)

    def free_state(self, state) -> None:
        self.fmu.freeFMUState(state)

    def serialize_state(self, state) -> bytes:
        return bytes(self.fmu.serializeFMUState(state))

    def deserialize_state(self, data: bytes):
        return self.fmu.deserializeFMUState(data)


def open_slave(name: str, path: Path, unzipdir: str, md) -> Slave:
    """The Slave of an FMU's FMI version (from its model description)."""
    version = md.fmiVersion[0]
    if version not in ("2", "3"):
        raise FMUError(f"{path}: FMI {md.fmiVersion} is not supported (FMI 2.0 and 3.0 are)")
    cwd = os.getcwd()
    try:
        return (Fmi2Slave if version == "2" else Fmi3Slave)(name, path, unzipdir, md)
    except Exception as exc:  # FMPy: a binary that will not load (garbage, another architecture, missing)
        detail = str(exc).replace(str(unzipdir), "").strip() or type(exc).__name__
        raise FMUError(f"{path}: cannot load the FMU's binary: {detail}") from None
    finally:
        os.chdir(cwd)  # FMPy changes into the binary's folder and, when loading fails, stays there


def load_model(path: Path, private: bool = False):
    """(model description, unzip folder, owned) of an FMU, with clear errors for broken archives; an owned
    folder is the caller's to remove (see :func:`safe_extract`). A refused FMU leaves no extraction behind."""
    problem = file_kind_problem(path)
    if problem:
        raise FMUError(f"{path}: {'no such FMU' if problem == 'no such file' else problem}")
    unzipdir, owned = safe_extract(path, private)
    try:
        md, unzipdir = _read_description(path, unzipdir)
        _check_binary(path, unzipdir, md)
        return md, unzipdir, owned
    except FMUError:
        discard(unzipdir)
        raise


def _check_binary(path: Path, unzipdir: str, md) -> None:
    """The binary of this platform exists, is a regular file (not a link) and an ELF/Mach-O/PE file."""
    import fmpy

    if md.coSimulation is None:
        return
    version = md.fmiVersion[0]
    platform = fmpy.platform_tuple if version == "3" else fmpy.platform
    name = md.coSimulation.modelIdentifier + fmpy.sharedLibraryExtension
    binary = Path(unzipdir) / "binaries" / platform / name
    where = f"binaries/{platform}/{name}"
    if binary.is_symlink():
        raise FMUError(f"{path}: the binary {where} is a symbolic link; refusing it")
    if not binary.is_file():
        raise FMUError(f"{path}: the FMU has no binary for this platform ({where} is missing)")
    with open(binary, "rb") as f:
        magic = f.read(4)
    if magic not in (b"\x7fELF", b"\xcf\xfa\xed\xfe", b"\xfe\xed\xfa\xcf", b"\xca\xfe\xba\xbe") \
            and magic[:2] != b"MZ":
        raise FMUError(f"{path}: the binary {where} is not a shared library")


def _read_description(path: Path, unzipdir: str):
    xml = Path(unzipdir) / "modelDescription.xml"
    if not xml.is_file():
        raise FMUError(f"{path}: the archive has no modelDescription.xml")
    if declares_doctype(xml.read_bytes()):
        raise FMUError(f"{path}: modelDescription.xml declares a DOCTYPE or entities; refusing to read it "
                       "(FMI model descriptions need neither)")
    try:
        md = read_model_description(unzipdir, validate=False)
    except Exception as exc:
        raise FMUError(f"{path}: cannot read modelDescription.xml: {exc}") from None
    if md.coSimulation is None:
        raise FMUError(f"{path}: not a co-simulation FMU (it has no <CoSimulation> element)")
    return md, unzipdir
