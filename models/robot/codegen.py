"""C code generation of the symbolic robot Functions (generate, then build).

:func:`generate_c` writes one ``<basename>.c`` and ``<basename>.h`` holding the
chosen casadi Functions under their own names (``talos_kinematics``,
``talos_crba``, ...: casadi's C API, ``<name>(arg, res, iw, w, mem)`` plus
``<name>_work`` and friends). Files are rewritten only when their text changed,
so a make-like builder rebuilds only what changed. :func:`compile_shared`
builds a shared library from them; the FMU builder compiles the source itself.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import NamedTuple

import casadi as cs

_SOURCE_TREE = Path(__file__).resolve().parents[1]   # the cosot.models package


class GeneratedC(NamedTuple):
    source: Path
    """the generated ``.c``"""
    header: Path
    """its header, declaring every function"""
    functions: tuple[str, ...]
    """the C symbols of the Functions, in generation order"""


class CompiledLibrary(NamedTuple):
    path: Path
    seconds: float
    """wall time of the compiler run [s]"""


def generate_c(functions: Iterable[cs.Function] | Mapping[str, cs.Function], folder: str | Path,
               basename: str) -> GeneratedC:
    """Generate C for ``functions`` into ``folder`` as ``<basename>.c`` / ``.h``.

    :param functions: casadi Functions (e.g. from ``SymbolicRobot.functions()``);
        each keeps its own name as its C symbol.
    :param folder: output folder, created if missing; it must lie outside the
        cosot.models source tree (build outputs go to ignored folders such as
        ``fmus/build/``).
    :param basename: C identifier naming the two files.
    """
    funcs = list(functions.values()) if isinstance(functions, Mapping) else list(functions)
    if not funcs:
        raise ValueError("generate_c needs at least one casadi Function")
    if not basename.isidentifier():
        raise ValueError(f"basename {basename!r} must be a C identifier")
    names = [f.name() for f in funcs]
    if len(set(names)) != len(names):
        raise ValueError(f"two Functions share a name in {names}; C symbols must be unique")
    folder = Path(folder).resolve()
    if folder == _SOURCE_TREE or _SOURCE_TREE in folder.parents:
        raise ValueError(f"refusing to write generated C into the source tree ({folder}); "
                         "pass a build folder such as fmus/build/<entity> or a temporary folder")
    folder.mkdir(parents=True, exist_ok=True)

    gen = cs.CodeGenerator(f"{basename}.c", {"with_header": True, "verbose": False, "indent": 2})
    for f in funcs:
        gen.add(f)
    with tempfile.TemporaryDirectory(dir=folder, prefix=f".{basename}-") as tmp:
        gen.generate(str(tmp) + "/")   # the trailing slash makes casadi treat it as a folder
        for suffix in (".c", ".h"):
            _replace_if_changed(Path(tmp, basename + suffix), folder / (basename + suffix))
    return GeneratedC(folder / f"{basename}.c", folder / f"{basename}.h", tuple(names))


def _replace_if_changed(new: Path, target: Path) -> None:
    if target.is_file() and target.read_bytes() == new.read_bytes():
        return
    shutil.move(str(new), str(target))


def compile_shared(generated: GeneratedC, output: str | Path, compiler: str = "gcc",
                   flags: Iterable[str] = ("-O2",)) -> CompiledLibrary:
    """Compile the generated source into a shared library ``output`` (``-shared -fPIC``).

    Raises RuntimeError with the compiler's message when compilation fails.
    """
    output = Path(output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    cmd = [compiler, *flags, "-shared", "-fPIC", "-o", str(output), str(generated.source), "-lm"]
    start = time.perf_counter()
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    if run.returncode != 0:
        raise RuntimeError(f"compiling {generated.source} failed ({' '.join(cmd)}):\n{run.stderr}")
    return CompiledLibrary(output, seconds)
