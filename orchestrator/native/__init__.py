"""The C macro step (stepper.c), compiled on first use into a cache folder.

COSOT_MASTER_LOOP chooses the master's step loop: unset, the C loop, or the
Python loop with a warning when stepper.c cannot be built; ``c`` or
``native``, the C loop or an error; ``python``, the Python loop (the two give
identical traces; the tests run both).
"""

from __future__ import annotations

import ctypes
import enum
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from ctypes import POINTER, c_double, c_int, c_long, c_size_t, c_void_p
from pathlib import Path

SOURCE = Path(__file__).resolve().parent / "stepper.c"
CFLAGS = ("-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC", "-std=c11", "-D_POSIX_C_SOURCE=200809L")
_LIB: ctypes.CDLL | None = None
_BUILD_ERROR: str | None = None  # why stepper.c did not build in this process (tried once)
_WARNED = False


class NativeStepperError(RuntimeError):
    """The C step loop was asked for but cannot be built, or the library does not match its ctypes mirror."""


class Phase(enum.IntEnum):
    """The part of a component's macro step that failed (stepper.c's cs_phase)."""

    SET = 1
    STEP = 2
    GET = 3

    @property
    def doing(self) -> str:
        """For messages: "component 'x' failed <doing> at t = ..."."""
        return ("setting its inputs", "in doStep", "reading its outputs")[self - 1]


class CsChan(ctypes.Structure):
    """stepper.c's cs_chan: one channel of values of a kind other than Float64 (its size is checked at load)."""

    _fields_ = [("kind", c_int), ("output", c_int), ("fn", c_void_p), ("vrs", c_void_p), ("n_vrs", c_size_t),
                ("n", c_size_t), ("slots", c_void_p), ("buf", c_void_p)]


class CsUnit(ctypes.Structure):
    """stepper.c's cs_unit (the layout is checked against the library at load)."""

    _fields_ = [
        ("version", c_int), ("rate", c_int), ("h", c_double), ("component", c_void_p),
        ("set", c_void_p), ("step", c_void_p), ("get", c_void_p),
        ("in_vrs", c_void_p), ("n_in_vrs", c_size_t), ("ubuf", c_void_p), ("n_in", c_size_t),
        ("gather", c_void_p),
        ("out_vrs", c_void_p), ("n_out_vrs", c_size_t), ("out", c_void_p), ("n_out", c_size_t),
        ("wall", c_double),
        ("n_in_f64", c_size_t), ("n_out_f64", c_size_t), ("chans", c_void_p), ("n_in_chans", c_size_t),
        ("n_chans", c_size_t),
    ]


class CsFailure(ctypes.Structure):
    """stepper.c's cs_failure: the failing unit (index into the array passed), its Phase, the FMI status."""

    _fields_ = [("unit", c_int), ("phase", c_int), ("status", c_int)]


def requested_loop() -> str:
    """"auto", "native" or "python", from COSOT_MASTER_LOOP."""
    value = os.environ.get("COSOT_MASTER_LOOP", "")
    if value in ("", "auto"):
        return "auto"
    if value in ("c", "native"):
        return "native"
    if value == "python":
        return "python"
    raise NativeStepperError(f"COSOT_MASTER_LOOP={value!r}: use 'native' (or 'c') or 'python'")


def load_stepper(cache: Path) -> ctypes.CDLL | None:
    """The compiled library (kept in the folder ``cache``), or None for the Python loop (asked for, or
    stepper.c does not build: a warning, or NativeStepperError when the C loop was asked for)."""
    global _LIB, _BUILD_ERROR, _WARNED
    loop = requested_loop()
    if loop == "python":
        return None
    if _LIB is None and _BUILD_ERROR is None:
        try:
            _LIB = _load(_build(cache))
        except _BuildError as exc:
            _BUILD_ERROR = str(exc)
    if _LIB is not None:
        return _LIB
    if loop == "native":
        raise NativeStepperError(f"COSOT_MASTER_LOOP={os.environ['COSOT_MASTER_LOOP']} but the C step loop "
                                 f"cannot be built: {_BUILD_ERROR}")
    message = (f"cosot: the C step loop cannot be built ({_BUILD_ERROR}); the master falls back to the Python "
               "loop, about 10x slower per component-step (COSOT_MASTER_LOOP=python silences this)")
    warnings.warn(message, RuntimeWarning, stacklevel=2)
    if not _WARNED:  # once per process on stderr, whatever the warning filters
        print(message, file=sys.stderr)
        _WARNED = True
    return None


class _BuildError(Exception):
    pass


def _build(cache: Path) -> Path:
    """The shared library of stepper.c in the cache folder, compiled if not there yet."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise _BuildError(f"no C compiler: '{cc}' not found (set CC)")
    digest = hashlib.sha256(SOURCE.read_bytes() + "\0".join((cc, *CFLAGS)).encode()).hexdigest()[:16]
    lib = cache / f"cosot_stepper_{digest}.so"
    if lib.exists():
        return lib
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        out = Path(tmp) / lib.name
        proc = subprocess.run([cc, *CFLAGS, str(SOURCE), "-o", str(out)], capture_output=True, text=True)
        if proc.returncode != 0:
            lines = proc.stderr.splitlines()
            first = next((line for line in lines if "error" in line), lines[0] if lines else "")
            raise _BuildError(f"{cc} {SOURCE.name} failed: {first.strip() or f'exit status {proc.returncode}'}")
        os.replace(out, lib)  # atomic: a concurrent run sees the old file or the whole new one
    return lib


def _load(path: Path) -> ctypes.CDLL:
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise _BuildError(f"cannot load {path}: {exc}") from None
    for name in ("cs_unit_size", "cs_failure_size", "cs_chan_size"):
        getattr(lib, name).argtypes, getattr(lib, name).restype = [], c_size_t
    lib.cs_unit_layout.argtypes, lib.cs_unit_layout.restype = [POINTER(c_size_t), c_size_t], c_size_t
    check_layout(lib)
    lib.cs_macro_step.argtypes = [POINTER(CsUnit), c_int, c_void_p, c_int, POINTER(CsFailure), c_long, c_double]
    lib.cs_macro_step.restype = c_int
    lib.cs_crash_arm.argtypes, lib.cs_crash_arm.restype = [c_int, ctypes.c_char_p, POINTER(ctypes.c_char_p), c_int], c_int
    lib.cs_crash_disarm.argtypes, lib.cs_crash_disarm.restype = [], None
    lib.cs_crash_altstack.argtypes, lib.cs_crash_altstack.restype = [], c_int
    return lib


def current_position(lib: ctypes.CDLL) -> tuple[ctypes.c_int, ctypes.c_long]:
    """stepper.c's cs_current_unit (the unit in set/doStep/get, -1 between macro steps) and cs_current_step."""
    return c_int.in_dll(lib, "cs_current_unit"), c_long.in_dll(lib, "cs_current_step")


def check_layout(lib: ctypes.CDLL, unit: type = CsUnit, failure: type = CsFailure) -> None:
    """Raise NativeStepperError unless the ctypes mirrors have the C structs' sizes and field offsets."""
    offsets = (c_size_t * 64)()
    count = lib.cs_unit_layout(offsets, len(offsets))
    c_layout = (lib.cs_unit_size(), list(offsets[:count]), lib.cs_failure_size())
    mirror = (ctypes.sizeof(unit), [getattr(unit, name).offset for name, _ in unit._fields_], ctypes.sizeof(failure))
    if lib.cs_chan_size() != ctypes.sizeof(CsChan):
        raise NativeStepperError(f"{lib._name}: cs_chan is {lib.cs_chan_size()} bytes, its mirror CsChan in "
                                 f"{Path(__file__).name} {ctypes.sizeof(CsChan)}; update CsChan to the C struct")
    if c_layout != mirror:
        raise NativeStepperError(
            f"{lib._name}: the ctypes mirrors in {Path(__file__).name} do not match {SOURCE.name} "
            f"(cs_unit: {c_layout[0]} bytes, offsets {c_layout[1]}; mirror: {mirror[0]} bytes, offsets {mirror[1]}; "
            f"cs_failure: {c_layout[2]} bytes, mirror {mirror[2]}); update CsUnit/CsFailure to the C structs")


__all__ = ["CsChan", "CsFailure", "CsUnit", "NativeStepperError", "Phase", "check_layout", "current_position", "load_stepper", "requested_loop"]
