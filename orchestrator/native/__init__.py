"""The C macro step (stepper.c), compiled on first use into a cache folder.

Set COSOT_MASTER_LOOP=python to use the pure-Python step loop instead (the
two give identical traces; the tests run both). Without a C compiler the
Python loop is used.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from ctypes import POINTER, c_double, c_int, c_long, c_size_t, c_uint, c_void_p
from pathlib import Path

SOURCE = Path(__file__).resolve().parent / "stepper.c"
_LIB = None


class Unit(ctypes.Structure):
    _fields_ = [
        ("version", c_int), ("rate", c_int), ("h", c_double), ("component", c_void_p),
        ("set", c_void_p), ("step", c_void_p), ("get", c_void_p),
        ("in_vrs", c_void_p), ("n_in_vrs", c_size_t), ("ubuf", c_void_p), ("n_in", c_size_t),
        ("gather", c_void_p),
        ("out_vrs", c_void_p), ("n_out_vrs", c_size_t), ("out", c_void_p), ("n_out", c_size_t),
        ("wall", c_double),
    ]


def cache_dir() -> Path:
    return Path(os.environ.get("COSOT_CACHE_DIR", Path.home() / ".cache" / "cosot"))


def load_stepper():
    """The compiled library, or None when the Python loop is asked for or no compiler is found."""
    global _LIB
    if os.environ.get("COSOT_MASTER_LOOP", "c") == "python":
        return None
    if _LIB is not None:
        return _LIB
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        return None
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
    lib = cache_dir() / f"cosot_stepper_{digest}.so"
    if not lib.exists():
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            out = Path(tmp) / lib.name
            proc = subprocess.run([cc, "-O2", "-shared", "-fPIC", "-std=c11", "-D_POSIX_C_SOURCE=199309L",
                                   str(SOURCE), "-o", str(out)], capture_output=True, text=True)
            if proc.returncode != 0:
                return None
            os.replace(out, lib)  # atomic: a concurrent run sees the old file or the whole new one
    _LIB = ctypes.CDLL(str(lib))
    _LIB.cs_macro_step.argtypes = [POINTER(Unit), c_int, c_void_p, c_long, c_double, c_int, POINTER(c_int)]
    _LIB.cs_macro_step.restype = c_int
    return _LIB


__all__ = ["Unit", "load_stepper", "c_uint"]
