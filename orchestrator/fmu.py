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
from ctypes import (byref, c_bool, c_char_p, c_double, c_float, c_int, c_int8, c_int16, c_int32, c_int64, c_size_t,
                    c_uint8, c_uint16, c_uint32, c_uint64, c_void_p)
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from .cache import cached_extraction
from .limits import archive_problem, declares_doctype, file_kind_problem, read_member
from .values import KINDS, Kind, kind_of, parse_start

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
    kind: Kind = KINDS["Float64"]  # how its values are set, read and carried (values.py)
    items: dict[str, int] | None = None  # an Enumeration's items, name -> value
    declared: str = ""  # the name of its declared type (an Enumeration's type)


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
    """Every variable cosot can set, read or carry, by port: its type (values.py's Kind), its start values
    typed (a Boolean's false, an Integer's 0 and a String's "" are start values; None: no start), its range
    (the variable's min/max, else its declared type's) and, for an Enumeration, its items."""
    version = int(md.fmiVersion[0])
    ports: dict[str, Port] = {}
    for v in md.modelVariables:
        if v.causality not in ("input", "output", "parameter", "calculatedParameter", "local", "independent"):
            continue
        kind = kind_of(v.type, version)
        if kind is None:  # a Clock: nothing cosot sets or reads
            continue
        m = _ELEMENT.match(v.name) if version == 2 else None
        base = m.group(1) if m else v.name
        declared = getattr(v, "declaredType", None)
        unit = v.unit or (declared.unit if declared is not None else None) or ""
        port = ports.get(base)
        if port is None:
            port = ports[base] = Port(base, v.causality, v.variability, v.type, unit, v.description or "", kind=kind)
            if v.type == "Enumeration" and declared is not None:
                port.declared = declared.name or ""
                port.items = {item.name: int(item.value) for item in declared.items if item.value is not None}
        if version == 3:
            size = math.prod(int(d.start) if d.start is not None else 1 for d in (v.dimensions or ()))
            starts = _starts(v.start, size, kind)
        else:
            size, starts = 1, [None if v.start is None else parse_start(v.start, kind)]
        if port.unit != unit:  # FMI 2.0 scalars of one port with other units (a wrench: N, N.m): mixed units
            port.unit = ""
        port.vrs.append(v.valueReference)
        port.start += starts
        port.size += size
        lo, hi = (_bound(v, declared, bound, kind) for bound in ("min", "max"))
        port.lo += [lo] * size
        port.hi += [hi] * size
        descriptions, units = _elements(v.description or "", unit, size) if version == 3 else \
            ([v.description or ""], [unit])
        port.element_units += units
        port.element_descriptions += descriptions
    return ports


def _bound(v, declared, name: str, kind: Kind):
    """The variable's min or max (else its declared type's), as a float or an integer; None: unbounded."""
    text = getattr(v, name, None)
    if text is None and declared is not None:
        text = getattr(declared, name, None)
    if text is None or kind.family not in ("float", "int"):
        return None
    if kind.family == "int":
        try:
            return int(text)
        except (TypeError, ValueError):
            return None
    return _float(text)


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


def _starts(start, size: int, kind: Kind = KINDS["Float64"]) -> list:
    """An FMI 3.0 variable's start values, one per element (numbers and Booleans: a space-separated list; a
    String's or a Binary's first <Start>, for every element)."""
    if start is None:
        return [None] * size
    if kind.family in ("string", "binary"):
        return [parse_start(str(start), kind)] * size
    values = [parse_start(p, kind) for p in str(start).split()]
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

    def terminate(self) -> None:
        """End the run and keep the instance, for :meth:`reset` and another run (orchestrator/sweep.py)."""
        if self.instantiated:
            try:
                self.fmu.terminate()
            except Exception:
                pass  # an FMU in its error state may refuse; a reset follows

    def reset(self) -> None:
        """The instance back in the state instantiation leaves it in (fmi2Reset/fmi3Reset), its log emptied:
        the next run of a kept instance starts as a fresh one does."""
        self.fmu.reset()
        self.log.clear()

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

    def set_elements(self, port: Port, elements: list[int], values: list) -> int:
        """Set the 0-based ``elements`` of ``port`` to ``values`` (of the port's kind); the FMI status."""
        if port.kind.code == 0:
            return self._set_floats(port, elements, values)
        vrs, whole = self._elements_to_set(port, elements, values)
        if vrs is None:
            return whole  # the status of reading the elements kept
        return self._set_typed(port.kind, vrs, whole)

    @abstractmethod
    def _set_floats(self, port: Port, elements: list[int], values: list[float]) -> int: ...

    @abstractmethod
    def _elements_to_set(self, port: Port, elements: list[int], values: list) -> tuple:
        """(value references, values) that set ``elements`` of ``port`` (FMI 3.0: the whole array, the other
        elements kept), or (None, status) when the elements kept cannot be read."""

    # -- values of any type (values.py's kinds), through the binary
    _TYPED: dict  # kind name -> (the FMI functions' type suffix, the ctypes type of one value)

    def typed(self, kind: Kind) -> tuple:
        """(Set, Get) of the binary for values of ``kind`` (SetInteger/GetInteger, SetInt8/GetInt8, ...), plain
        ctypes prototypes on raw addresses returning the FMI status."""
        cache = self.__dict__.setdefault("_typed_functions", {})
        functions = cache.get(kind.name)
        if functions is None:
            suffix, _ = self._TYPED[kind.name]
            prefix = f"fmi{self.version}"
            argtypes = self._typed_argtypes(kind)
            functions = cache[kind.name] = (self._bind(f"{prefix}Set{suffix}", argtypes),
                                            self._bind(f"{prefix}Get{suffix}", argtypes))
        return functions

    def _typed_argtypes(self, kind: Kind) -> tuple:
        return self._PROTOTYPES[0][1]

    def ctype(self, kind: Kind):
        """The ctypes type of one value of ``kind`` in this FMI version's Set/Get calls."""
        return self._TYPED[kind.name][1]

    def channel_code(self, kind: Kind) -> int:
        """stepper.c's cs_kind for values of ``kind`` (kind.code; an FMI 2.0 Boolean is an int)."""
        return kind.code

    def _set_typed(self, kind: Kind, vrs: list[int], values: list) -> int:
        set_fn, _ = self.typed(kind)
        vr = (c_uint32 * max(1, len(vrs)))(*vrs)
        n = len(values)
        if kind.family == "binary":
            data = [ctypes.create_string_buffer(bytes(b), max(1, len(b))) for b in values]
            sizes = (c_size_t * max(1, n))(*(len(b) for b in values))
            pointers = (c_void_p * max(1, n))(*(ctypes.addressof(d) for d in data))
            return set_fn(self.component, ctypes.addressof(vr), len(vrs), ctypes.addressof(sizes),
                          ctypes.addressof(pointers), n)
        ctype = self.ctype(kind)
        if kind.family == "string":
            items = [v.encode("utf-8") for v in values]
        elif kind.family == "bool":
            items = [bool(v) for v in values]
        else:
            items = list(values)
        buf = (ctype * max(1, n))(*items)
        return set_fn(*self.value_args(ctypes.addressof(vr), len(vrs), ctypes.addressof(buf), n))

    def get_typed(self, port: Port) -> tuple[int, list]:
        """(status, the values of every element of ``port``), typed: floats, ints, bools, str, bytes."""
        kind = port.kind
        _, get_fn = self.typed(kind)
        vrs = port.vrs
        n = port.size
        vr = (c_uint32 * max(1, len(vrs)))(*vrs)
        if kind.family == "binary":
            sizes = (c_size_t * max(1, n))()
            pointers = (c_void_p * max(1, n))()
            status = get_fn(self.component, ctypes.addressof(vr), len(vrs), ctypes.addressof(sizes),
                            ctypes.addressof(pointers), n)
            if status > 1:
                return status, []
            return status, [ctypes.string_at(pointers[k], sizes[k]) if pointers[k] else b"" for k in range(n)]
        buf = (self.ctype(kind) * max(1, n))()
        status = get_fn(*self.value_args(ctypes.addressof(vr), len(vrs), ctypes.addressof(buf), n))
        if status > 1:
            return status, []
        values = list(buf[:n])
        if kind.family == "string":
            return status, [(b or b"").decode("utf-8", errors="replace") for b in values]
        if kind.family == "bool":
            return status, [bool(b) for b in values]
        return status, values

    # -- values by port, raising on an error status (cosot check, tests)
    def read(self, port: Port) -> list:
        """The values of every element of ``port``; FMPy's FMICallException if the FMU answers Error or Fatal."""
        status, values = self.get_typed(port)
        if status > 1:
            raise FMICallException(f"fmi{self.version}Get{self._TYPED[port.kind.name][0]}", status)
        return values

    def write(self, port: Port, values: list) -> None:
        """Set every element of ``port``; FMPy's FMICallException if the FMU answers Error or Fatal."""
        status = self.set_elements(port, list(range(port.size)), list(values))
        if status > 1:
            raise FMICallException(f"fmi{self.version}Set{self._TYPED[port.kind.name][0]}", status)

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

    _TYPED = {"Float64": ("Real", c_double), "Int32": ("Integer", c_int32), "Boolean": ("Boolean", c_int32),
              "String": ("String", c_char_p)}

    def channel_code(self, kind: Kind) -> int:
        return 11 if kind.family == "bool" else kind.code  # fmi2Boolean is an int

    def _set_floats(self, port: Port, elements: list[int], values: list[float]) -> int:
        return self.set_values(np.array([port.vrs[k] for k in elements], dtype=np.uint32), np.array(values))

    def _elements_to_set(self, port: Port, elements: list[int], values: list) -> tuple:
        return [port.vrs[k] for k in elements], list(values)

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

    def reset(self) -> None:
        super().reset()
        self._readable = False  # Instantiated again: no GetFloat64 until initialization mode
        self._unread = {}

    def value_args(self, vrs: int, n_vrs: int, values: int, n_values: int) -> tuple:
        return self.component, vrs, n_vrs, values, n_values

    _TYPED = {"Float64": ("Float64", c_double), "Float32": ("Float32", c_float), "Int8": ("Int8", c_int8),
              "UInt8": ("UInt8", c_uint8), "Int16": ("Int16", c_int16), "UInt16": ("UInt16", c_uint16),
              "Int32": ("Int32", c_int32), "UInt32": ("UInt32", c_uint32), "Int64": ("Int64", c_int64),
              "UInt64": ("UInt64", c_uint64), "Boolean": ("Boolean", c_bool), "String": ("String", c_char_p),
              "Binary": ("Binary", c_void_p)}

    def _typed_argtypes(self, kind: Kind) -> tuple:
        if kind.family == "binary":  # (instance, vrs, nvr, valueSizes, values, nValues)
            return (c_void_p, c_void_p, c_size_t, c_void_p, c_void_p, c_size_t)
        return self._PROTOTYPES[0][1]

    def _set_floats(self, port: Port, elements: list[int], values: list[float]) -> int:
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

    def _elements_to_set(self, port: Port, elements: list[int], values: list) -> tuple:
        """An array is set whole: the other elements keep their values (read from the FMU, or before
        initialization mode the start values with what was set since)."""
        if len(elements) == port.size:
            whole = list(values)
        else:
            whole = self._unread.get(port.name)
            if self._readable:
                status, whole = self.get_typed(port)
                if status > 1:
                    return None, status
            elif whole is None:
                blank = {"float": 0.0, "int": 0, "bool": False, "string": "", "binary": b""}[port.kind.family]
                whole = [blank if v is None else v for v in port.start]
            whole = list(whole)
            for k, v in zip(elements, values):
                whole[k] = v
        if not self._readable:
            self._unread[port.name] = whole
        return list(port.vrs), whole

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
