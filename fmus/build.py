"""The builder: entity spec -> generated C -> shared library -> FMI 2.0 and FMI 3.0 .fmu.

Generation and compilation go to ``<build>/<entity>/`` (``src/`` generated C,
``obj/`` objects); the FMUs to ``<build>/fmi2/<entity>.fmu`` and
``<build>/fmi3/<entity>.fmu``. ``<build>`` is ``fmus/build`` in the checkout,
or ``$COSOT_BUILD_DIR``. A fingerprint of everything an FMU is made from
(spec, kernel, runtime sources, flags, tool versions) is kept beside the
build, so an entity whose inputs did not change is not rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import casadi as ca

from . import model_description as md
from .spec import CasadiKernel, CKernel, EntitySpec

RUNTIME = Path(__file__).resolve().parent / "runtime"
RUNTIME_COMMON = ("runtime.c", "uri.c")
RUNTIME_HEADERS = ("cosot_runtime.h", "uri.h", "casadi_kernel.h")
API = {2: "fmi2_api.c", 3: "fmi3_api.c"}
PLATFORM = {2: "linux64", 3: "x86_64-linux"}
FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
CC = os.environ.get("CC", "gcc")
STRICT = ("-std=c11", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
COMMON = ("-O2", "-fPIC", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=")
BUILDER_VERSION = "1"
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed, so the same inputs give the same bytes


class BuildError(RuntimeError):
    """A build step failed; the message carries the command's output."""


@dataclass(frozen=True)
class BuildResult:
    name: str
    fmi2: Path
    fmi3: Path
    rebuilt: bool


def build_root() -> Path:
    env = os.environ.get("COSOT_BUILD_DIR")
    return Path(env) if env else Path(__file__).resolve().parent / "build"


def fmi_headers() -> Path:
    """FMPy ships the standard FMI headers; the FMUs are compiled against them."""
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def _kernel_functions(spec: EntitySpec) -> list[ca.Function]:
    """The kernel functions renamed to their deterministic C names ``<entity>_<role>``."""
    k = spec.kernel
    out = []
    for role, f in (("init", k.init), ("step", k.step), ("output", k.output)):
        name = f"{spec.name}_{role}"
        if f.is_a("SXFunction"):
            args = f.sx_in()
        else:
            args = f.mx_in()
        out.append(ca.Function(name, args, f.call(args), f.name_in(), f.name_out()))
    return out


def fingerprint(spec: EntitySpec) -> str:
    h = hashlib.sha256()

    def feed(label: str, data: bytes | str) -> None:
        h.update(label.encode() + b"\0" + (data.encode() if isinstance(data, str) else data) + b"\0")

    feed("builder", BUILDER_VERSION)
    feed("casadi", ca.__version__)
    feed("flags", " ".join((CC, *STRICT, *COMMON)))
    meta = {
        "name": spec.name,
        "description": spec.description,
        "inputs": [asdict(p) for p in spec.inputs],
        "outputs": [asdict(p) for p in spec.outputs],
        "parameters": [asdict(p) for p in spec.parameters],
        "step": spec.default_step,
        "stop": spec.default_stop,
    }
    feed("spec", json.dumps(meta, sort_keys=True, default=str))
    for path in sorted(RUNTIME.iterdir()):
        if path.suffix in (".c", ".h"):
            feed(path.name, path.read_bytes())
    for src, dest in spec.resources:
        feed("resource:" + dest, _tree_bytes(Path(src)))
    if isinstance(spec.kernel, CasadiKernel):
        for f in _kernel_functions(spec):
            feed(f.name(), f.serialize())
        feed("substep", str(spec.kernel.substep))
    else:
        k = spec.kernel
        for path in (*k.sources, *k.libraries):
            feed(str(path), Path(path).read_bytes())
        for d in k.include_dirs:
            for path in sorted(Path(d).rglob("*.h")):
                feed(str(path), path.read_bytes())
        feed("ckernel", json.dumps([k.symbol, k.n_states, k.output_dependencies], sort_keys=True))
    return h.hexdigest()


def _tree_bytes(path: Path) -> bytes:
    if path.is_file():
        return path.read_bytes()
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(path)).encode() + f.read_bytes())
    return h.digest()


def _c_double(v: float) -> str:
    if v == float("inf"):
        return "INFINITY"
    if v == float("-inf"):
        return "-INFINITY"
    return repr(float(v))


def model_c(spec: EntitySpec, token: str) -> str:
    """The generated C that binds value references to the kernel's arrays."""
    variables = md.layout(spec)
    kinds = {"input": "CS_INPUT", "output": "CS_OUTPUT", "parameter": "CS_PARAMETER"}
    max_vr = max((v.vr + v.size - 1 for v in variables), default=0)
    vr2 = [-1] * (max_vr + 1)
    vr3 = [-1] * (max_vr + 1)
    rows = []
    for i, v in enumerate(variables):
        tunable = int(getattr(v.item, "tunable", False))
        lo, hi = (v.item.min, v.item.max) if v.kind == "parameter" else (float("-inf"), float("inf"))
        rows.append(
            f'    {{"{v.name}", {v.vr}u, {kinds[v.kind]}, {tunable}, {v.offset}, {v.size}, '
            f"{_c_double(lo)}, {_c_double(hi)}}},"
        )
        vr3[v.vr] = i
        for e in range(v.size):
            vr2[v.vr + e] = i
    u_start = [x for p in spec.inputs for x in p.start_values] or [0.0]
    p_start = [x for p in spec.parameters for x in p.start_values] or [0.0]

    def array(values, fmt=str):
        return ", ".join(fmt(x) for x in values)

    lines = [
        f"/* Generated by cosot from the entity spec of '{spec.name}'. Do not edit: rebuild. */",
        "#include <math.h>",
        '#include "cosot_runtime.h"',
    ]
    if isinstance(spec.kernel, CasadiKernel):
        n = spec.name
        substep = spec.parameter_offset(spec.kernel.substep) if spec.kernel.substep else -1
        lines += [
            '#include "casadi_kernel.h"',
            f'#include "{n}_kernel.h"',
            "",
            "static const cs_casadi_kernel_data KERNEL_DATA = {",
            f"    {{{n}_init, {n}_init_work}}, {{{n}_step, {n}_step_work}}, {{{n}_output, {n}_output_work}}, {substep}}};",
        ]
        kernel, kernel_data = "&cs_casadi_kernel", "&KERNEL_DATA"
    else:
        lines += ["", f"extern const cs_kernel {spec.kernel.symbol};"]
        kernel, kernel_data = f"&{spec.kernel.symbol}", "NULL"
    lines += [
        "",
        "static const cs_var VARS[] = {",
        *rows,
        "};",
        f"static const int32_t VR2_VAR[] = {{{array(vr2)}}};",
        f"static const int32_t VR3_VAR[] = {{{array(vr3)}}};",
        f"static const double U_START[] = {{{array(u_start, _c_double)}}};",
        f"static const double P_START[] = {{{array(p_start, _c_double)}}};",
        "",
        "const cs_model COSOT_MODEL = {",
        f'    .name = "{spec.name}",',
        f'    .token = "{token}",',
        f"    .nx = {spec.nx}, .nu = {spec.nu}, .ny = {spec.ny}, .np = {spec.np},",
        f"    .vars = VARS, .nvars = {len(variables)}, .max_vr = {max_vr}u,",
        "    .vr2_var = VR2_VAR, .vr3_var = VR3_VAR,",
        "    .u_start = U_START, .p_start = P_START,",
        f"    .kernel = {kernel}, .kernel_data = {kernel_data},",
        "};",
        "",
    ]
    return "\n".join(lines)


def layout_header(spec: EntitySpec) -> str:
    """model_layout.h: where each port and parameter sits in the kernel's arrays, for C kernels:
    CS_U_<NAME> / CS_Y_<NAME> / CS_P_<NAME> offsets and CS_N<NAME> sizes."""
    lines = [f"/* Generated by cosot from the entity spec of '{spec.name}'. Do not edit: rebuild. */",
             "#ifndef COSOT_MODEL_LAYOUT_H", "#define COSOT_MODEL_LAYOUT_H", ""]
    for prefix, group in (("U", spec.inputs), ("Y", spec.outputs), ("P", spec.parameters)):
        offset = 0
        for item in group:
            name = item.name.upper()
            lines.append(f"#define CS_{prefix}_{name} {offset}")
            lines.append(f"#define CS_N_{prefix}_{name} {item.size}")
            offset += item.size
        lines.append(f"#define CS_N{prefix} {offset}")
        lines.append("")
    lines.append("#endif")
    return "\n".join(lines) + "\n"


def _run(cmd: list[str], what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{what} failed:\n$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")


def _compile_all(jobs: list[tuple[list[str], str]]) -> None:
    """Compile in parallel, one process per core."""
    width = max(1, os.cpu_count() or 1)
    running: list[tuple[subprocess.Popen, list[str], str]] = []
    errors = []
    queue = list(jobs)
    while queue or running:
        while queue and len(running) < width:
            cmd, what = queue.pop(0)
            running.append((subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True), cmd, what))
        proc, cmd, what = running.pop(0)
        out, _ = proc.communicate()
        if proc.returncode != 0:
            errors.append(f"{what} failed:\n$ {' '.join(cmd)}\n{out}")
    if errors:
        raise BuildError("\n".join(errors))


def build(spec: EntitySpec, *, root: Path | None = None, force: bool = False,
          log: Callable[[str], None] = lambda s: None) -> BuildResult:
    """Build both FMUs of an entity unless they are up to date."""
    root = Path(root) if root else build_root()
    if spec.name in ("fmi2", "fmi3"):
        raise BuildError(f"'{spec.name}' is reserved for the FMU folders; rename the entity")
    work = root / spec.name
    fmus = {v: root / f"fmi{v}" / f"{spec.name}.fmu" for v in (2, 3)}
    fp = fingerprint(spec)
    stamp = work / "fingerprint"
    if not force and stamp.exists() and stamp.read_text() == fp and all(p.exists() for p in fmus.values()):
        log(f"{spec.name}: up to date")
        return BuildResult(spec.name, fmus[2], fmus[3], False)

    log(f"{spec.name}: generating C")
    if work.exists():
        shutil.rmtree(work)
    src, obj = work / "src", work / "obj"
    src.mkdir(parents=True)
    obj.mkdir()
    token = md.token(spec, fp)
    (src / "model.c").write_text(model_c(spec, token))
    (src / "model_layout.h").write_text(layout_header(spec))
    for name in (*RUNTIME_COMMON, *API.values(), *RUNTIME_HEADERS, "casadi_kernel.c"):
        shutil.copy2(RUNTIME / name, src / name)
    strict_sources = ["runtime.c", "uri.c", "model.c"]
    loose_sources: list[str] = []
    includes = [f"-I{src}", f"-I{fmi_headers()}"]
    libs: list[str] = []
    shipped_libs: list[Path] = []
    if isinstance(spec.kernel, CasadiKernel):
        cg = ca.CodeGenerator(f"{spec.name}_kernel.c", {"with_header": True})
        for f in _kernel_functions(spec):
            cg.add(f)
        cg.generate(str(src) + os.sep)
        strict_sources.append("casadi_kernel.c")
        loose_sources.append(f"{spec.name}_kernel.c")  # generated by casadi: not held to our warnings
    else:
        for path in spec.kernel.sources:
            shutil.copy2(path, src / Path(path).name)
            strict_sources.append(Path(path).name)
        includes += [f"-I{d}" for d in spec.kernel.include_dirs]
        for lib in spec.kernel.libraries:
            shipped_libs.append(Path(lib))
            libs.append(str(lib))

    log(f"{spec.name}: compiling")
    jobs = []
    objects = []
    for name in strict_sources + loose_sources:
        flags = [*COMMON, *(STRICT if name in strict_sources else ("-std=c11",))]
        o = obj / (Path(name).stem + ".o")
        objects.append(str(o))
        jobs.append(([CC, *flags, *includes, "-c", str(src / name), "-o", str(o)], f"compiling {name}"))
    for v, api in API.items():
        o = obj / (Path(api).stem + ".o")
        jobs.append(([CC, *COMMON, *STRICT, *includes, "-c", str(src / api), "-o", str(o)], f"compiling {api}"))
    _compile_all(jobs)

    sources = sorted(p.name for p in src.iterdir())
    for v in (2, 3):
        binary = obj / f"fmi{v}" / f"{spec.name}.so"
        binary.parent.mkdir()
        link = [CC, "-shared", "-fvisibility=hidden", "-o", str(binary), *objects, str(obj / (Path(API[v]).stem + ".o"))]
        if libs:  # shipped next to the binary
            link += ["-Wl,-rpath,$ORIGIN", *libs]
        link.append("-lm")
        _run(link, f"linking the FMI {v}.0 binary of {spec.name}")
        xml = md.fmi2(spec, token, [s for s in sources if s != API[3]]) if v == 2 else md.fmi3(spec, token)
        version_sources = [s for s in sources if s != API[5 - v]]
        _package(spec, v, fmus[v], xml, binary, shipped_libs, src, version_sources)
    stamp.write_text(fp)
    log(f"{spec.name}: wrote {fmus[2]} and {fmus[3]}")
    return BuildResult(spec.name, fmus[2], fmus[3], True)


def _package(spec: EntitySpec, version: int, target: Path, xml: bytes, binary: Path, libs: list[Path],
             src: Path, sources: list[str]) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    entries: dict[str, bytes] = {"modelDescription.xml": xml}
    bin_dir = f"binaries/{PLATFORM[version]}/"
    entries[bin_dir + f"{spec.name}.so"] = binary.read_bytes()
    for lib in libs:
        entries[bin_dir + lib.name] = lib.read_bytes()
    for name in sources:
        entries["sources/" + name] = (src / name).read_bytes()
    for name in FMI_HEADERS[version]:
        entries["sources/" + name] = (fmi_headers() / name).read_bytes()
    entries["sources/buildDescription.xml"] = md.build_description(spec, sources)
    for source, dest in spec.resources:
        source = Path(source)
        files = [source] if source.is_file() else sorted(p for p in source.rglob("*") if p.is_file())
        for f in files:
            rel = dest if source.is_file() else f"{dest}/{f.relative_to(source).as_posix()}"
            entries["resources/" + rel] = f.read_bytes()
    if not any(k.startswith("resources/") for k in entries):
        entries["resources/README.txt"] = f"{spec.name} needs no resources.\n".encode()
    tmp = target.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, entries[name])
    tmp.replace(target)
