"""Compile and run fmi_driver.c, a tiny C importer, against an FMU's binary.

Used by the leak test (under valgrind) and by the doStep benchmarks, where the
C loop measures the FMU without any Python in the way.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from fmpy import extract, read_model_description

from ..build import CC, fmi_headers

SOURCE = Path(__file__).resolve().parent / "fmi_driver.c"


def compile_driver(out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    exe = out_dir / "fmi_driver"
    if not exe.exists() or exe.stat().st_mtime < SOURCE.stat().st_mtime:
        subprocess.run([CC, "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{fmi_headers()}", str(SOURCE),
                        "-o", str(exe), "-ldl"], check=True, capture_output=True, text=True)
    return exe


def _refs(md, version: int, causality: str) -> str:
    items = []
    for v in md.modelVariables:
        if v.causality != causality:
            continue
        if version == 3:
            size = 1
            for d in v.dimensions or ():
                size *= int(d.start)
            items.append(f"{v.valueReference}:{size}")
        else:
            items.append(str(v.valueReference))
    return ",".join(items)


def driver_command(exe: Path, fmu: Path, unzipdir: Path, mode: str, n: int, h: float) -> list[str]:
    md = read_model_description(str(fmu))
    version = int(md.fmiVersion[0])
    ident = md.coSimulation.modelIdentifier
    platform = "linux64" if version == 2 else "x86_64-linux"
    lib = unzipdir / "binaries" / platform / f"{ident}.so"
    resources = (unzipdir / "resources").as_uri() if version == 2 else str(unzipdir / "resources") + os.sep
    cmd = [str(exe), str(version), str(lib), md.guid, resources, mode, str(n), repr(h)]
    ins, outs = _refs(md, version, "input"), _refs(md, version, "output")
    if ins:
        cmd.append(f"in={ins}")
    if outs:
        cmd.append(f"out={outs}")
    return cmd


def run_driver(exe: Path, fmu: Path, mode: str, n: int, h: float, unzipdir: Path, prefix: tuple[str, ...] = ()):
    """Run the driver (optionally under `prefix`, e.g. valgrind); returns the CompletedProcess."""
    extract(str(fmu), str(unzipdir))
    cmd = [*prefix, *driver_command(exe, fmu, unzipdir, mode, n, h)]
    return subprocess.run(cmd, capture_output=True, text=True)


def parse_bench(stdout: str) -> dict[str, float]:
    out = {}
    for line in stdout.splitlines():
        key, _, value = line.partition(" ")
        try:
            out[key] = float(value)
        except ValueError:
            pass
    return out
