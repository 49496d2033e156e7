"""Generate the walking kernels' C and build a shared library from it (tests, benchmarks).

Generation and build are separate steps; both write only into the folder they
are given (never the source tree). The C symbols are the Functions' own names:
``pg_init``, ``pg_step``, ``pg_output``, ``footsteps_output``, ...
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Iterable

import casadi as ca

_SOURCE_TREE = Path(__file__).resolve().parents[1]


def generate(functions: Iterable[ca.Function], folder: str | Path, basename: str) -> Path:
    """Write ``<folder>/<basename>.c`` (and ``.h``) holding ``functions``; returns the .c path."""
    folder = Path(folder).resolve()
    if folder == _SOURCE_TREE or _SOURCE_TREE in folder.parents:
        raise ValueError(f"refusing to generate C into the source tree ({folder}); use a build folder")
    folder.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f"{basename}.c", {"with_header": True, "casadi_real": "double"})
    for f in functions:
        cg.add(f)
    cg.generate(str(folder) + "/")
    return folder / f"{basename}.c"


def compile_shared(source: str | Path, output: str | Path | None = None, flags: Iterable[str] = ("-O2",)) -> Path:
    """``gcc <flags> -shared -fPIC`` of one generated source; returns the library path."""
    source = Path(source)
    output = Path(output) if output else source.with_suffix(".so")
    cmd = ["gcc", *flags, "-shared", "-fPIC", "-o", str(output), str(source), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling {source} failed ({' '.join(cmd)}):\n{done.stderr}")
    return output
