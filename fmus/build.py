"""The builder: entity spec -> generated C -> shared library -> FMI 2.0 and FMI 3.0 .fmu.

Three steps, each a function, and :func:`build` that runs them when needed:

1. :func:`generate` writes the C sources (``model.c``, the layout header, the
   runtime, the kernel) to ``<build>/<entity>/src/`` and the two
   modelDescription.xml files to ``<build>/<entity>/xml/``;
2. :func:`compile_binaries` compiles the objects (in parallel, once for both
   FMI versions) into ``obj/`` and links one shared library per version;
3. :func:`package` zips each version into ``<build>/fmi2/<entity>.fmu`` and
   ``<build>/fmi3/<entity>.fmu`` (sorted entries, fixed timestamps: the same
   inputs give the same bytes).

``<build>`` is ``fmus/build`` in the checkout, or ``$COSOT_BUILD_DIR``. A
:func:`fingerprint` of everything an FMU is made from (spec, kernel, resources,
the builder's own sources and runtime C, flags, tool versions) is kept beside
the build, so an entity whose inputs did not change is not rebuilt.
:mod:`cosot.fmus.stamp` answers "is it up to date?" without calling the
entity's factory at all.

This module imports only the standard library at load time (casadi, the
entity model and the XML generator are imported by the functions that use
them), so the up-to-date check of ``cosot build`` stays quick.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    import casadi as ca

    from ..models.entity import Entity

HERE = Path(__file__).resolve().parent
RUNTIME = HERE / "runtime"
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
LOOSE = ("-std=c11",)  # casadi's generated kernel: not held to our warnings
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed, so the same inputs give the same bytes


class BuildError(RuntimeError):
    """A build step failed; the message carries the command's output."""


@dataclass(frozen=True)
class BuildResult:
    name: str
    fmi2: Path
    fmi3: Path
    rebuilt: bool


@dataclass(frozen=True)
class Generated:
    """What :func:`generate` wrote: the C sources to compile and the two XML files.

    ``strict`` are compiled with ``STRICT`` warnings, ``loose`` with ``LOOSE``
    flags only; ``api`` maps an FMI version to its API source (compiled
    strict, linked into that version's binary only); ``libraries`` are the
    shared libraries linked and shipped next to the binary.
    """

    src: Path
    token: str
    strict: tuple[str, ...]
    loose: tuple[str, ...]
    includes: tuple[str, ...]
    libraries: tuple[Path, ...]
    xml: dict[int, Path]  # version -> modelDescription.xml
    sources: dict[int, tuple[str, ...]]  # version -> the files of src/ it ships under sources/
    headers: tuple[str, ...] = ()  # a C kernel's headers, copied under src/include/ and shipped as sources/include/


def build_root() -> Path:
    env = os.environ.get("COSOT_BUILD_DIR")
    return Path(env) if env else HERE / "build"


def fmu_paths(name: str, root: Path | None = None) -> dict[int, Path]:
    """FMI version -> where the entity's FMU is written."""
    root = Path(root) if root else build_root()
    return {v: root / f"fmi{v}" / f"{name}.fmu" for v in (2, 3)}


def fmi_headers() -> Path:
    """FMPy ships the standard FMI headers; the FMUs are compiled against them."""
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def compile_flags() -> str:
    """The compiler and flags every build uses, as one string (fingerprinted, and compared by the stamp)."""
    return " ".join((CC, *STRICT, *COMMON, "|", *LOOSE))


def builder_sources() -> list[Path]:
    """Every file of the builder that shapes an FMU besides the spec itself: this module, the XML
    generator (model_description), units, the documentation page, the entity model's module, cosot's
    version and the runtime C.

    These are hashed into the fingerprint: editing any of them rebuilds every entity (no version
    number to bump by hand)."""
    from .. import __name__ as package
    from ..models.entity import Entity
    from . import documentation, model_description, units

    names = {__name__, model_description.__name__, units.__name__, documentation.__name__, Entity.__module__,
             package}  # the package's __init__ holds the version the model descriptions carry
    files = {Path(sys.modules[n].__file__).resolve() for n in names}
    files.update(p.resolve() for p in RUNTIME.iterdir() if p.suffix in (".c", ".h"))
    return sorted(files)


def _builder_label(path: Path) -> str:
    """A file's name in the fingerprint: relative to the repository, so the checkout's place does not matter."""
    for base in (HERE.parent, HERE):
        try:
            return path.relative_to(base).as_posix()
        except ValueError:
            pass
    return path.name


def _kernel_functions(spec: Entity) -> list[ca.Function]:
    """The kernel functions renamed to their deterministic C names ``<entity>_<role>``."""
    import casadi as ca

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


def fingerprint(spec: Entity) -> str:
    """SHA-256 of everything the entity's FMUs are made from: spec, kernel (serialized casadi functions
    or the C kernel's sources, headers and libraries), resources, the builder's own sources
    (:func:`builder_sources`), flags and the casadi version."""
    import casadi as ca

    from ..models.entity import CasadiKernel

    h = hashlib.sha256()

    def feed(label: str, data: bytes | str) -> None:
        h.update(label.encode() + b"\0" + (data.encode() if isinstance(data, str) else data) + b"\0")

    for path in builder_sources():
        feed("builder:" + _builder_label(path), path.read_bytes())
    feed("casadi", ca.__version__)
    feed("flags", compile_flags())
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


def model_c(spec: Entity, token: str) -> str:
    """The generated C that binds value references to the kernel's arrays."""
    from . import model_description as md
    from ..models.entity import CasadiKernel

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


def layout_header(spec: Entity) -> str:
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
    import subprocess

    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{what} failed:\n$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")


def _compile_all(jobs: list[tuple[list[str], str]]) -> None:
    """Compile in parallel, one process per core."""
    import subprocess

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


def generate(spec: Entity, work: Path, fp: str) -> Generated:
    """Step 1: write everything the compiler and the packager read into the (emptied) ``work`` folder.

    ``src/``: ``model.c`` (variable table, start values, kernel binding; carries the token derived
    from the fingerprint ``fp``), ``model_layout.h``, the runtime's C and headers, and the kernel:
    casadi's generated ``<entity>_kernel.c/.h`` or the C kernel's own sources. ``xml/``: the FMI 2.0
    and FMI 3.0 modelDescription.xml. Nothing is compiled here."""
    import shutil

    import casadi as ca

    from . import model_description as md
    from ..models.entity import CasadiKernel

    if work.exists():
        shutil.rmtree(work)
    src, xml = work / "src", work / "xml"
    src.mkdir(parents=True)
    xml.mkdir()
    token = md.token(spec, fp)
    (src / "model.c").write_text(model_c(spec, token))
    (src / "model_layout.h").write_text(layout_header(spec))
    for name in (*RUNTIME_COMMON, *API.values(), *RUNTIME_HEADERS, "casadi_kernel.c"):
        shutil.copy2(RUNTIME / name, src / name)
    strict = ["runtime.c", "uri.c", "model.c"]
    loose: list[str] = []
    includes = [f"-I{src}", f"-I{fmi_headers()}"]
    libraries: list[Path] = []
    headers: list[str] = []
    if isinstance(spec.kernel, CasadiKernel):
        cg = ca.CodeGenerator(f"{spec.name}_kernel.c", {"with_header": True})
        for f in _kernel_functions(spec):
            cg.add(f)
        cg.generate(str(src) + os.sep)
        strict.append("casadi_kernel.c")
        loose.append(f"{spec.name}_kernel.c")
    else:
        for path in spec.kernel.sources:
            shutil.copy2(path, src / Path(path).name)
            strict.append(Path(path).name)
        includes += [f"-I{d}" for d in spec.kernel.include_dirs]
        libraries += [Path(lib) for lib in spec.kernel.libraries]
        for d in spec.kernel.include_dirs:  # so that sources/ alone rebuilds the binary
            for h in sorted(Path(d).rglob("*.h")):
                rel = Path("include") / h.relative_to(d)
                (src / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(h, src / rel)
                headers.append(rel.as_posix())
    everything = sorted(p.name for p in src.iterdir() if p.is_file())
    sources = {v: tuple(s for s in everything if s != API[5 - v]) for v in (2, 3)}
    xml_files = {2: xml / "fmi2.xml", 3: xml / "fmi3.xml"}
    xml_files[2].write_bytes(md.fmi2(spec, token, list(sources[2])))
    xml_files[3].write_bytes(md.fmi3(spec, token))
    return Generated(src=src, token=token, strict=tuple(strict), loose=tuple(loose), includes=tuple(includes),
                     libraries=tuple(libraries), xml=xml_files, sources=sources, headers=tuple(headers))


def compile_binaries(name: str, gen: Generated, obj: Path) -> dict[int, Path]:
    """Step 2: compile every source of ``gen`` once into ``obj/`` (in parallel), then link one shared
    library per FMI version (the common objects plus that version's API). Returns version -> binary."""
    obj.mkdir(parents=True, exist_ok=True)
    jobs = []
    objects = []
    for src_name in gen.strict + gen.loose:
        flags = [*COMMON, *(STRICT if src_name in gen.strict else LOOSE)]
        o = obj / (Path(src_name).stem + ".o")
        objects.append(str(o))
        jobs.append(([CC, *flags, *gen.includes, "-c", str(gen.src / src_name), "-o", str(o)],
                     f"compiling {src_name}"))
    for api in API.values():
        o = obj / (Path(api).stem + ".o")
        jobs.append(([CC, *COMMON, *STRICT, *gen.includes, "-c", str(gen.src / api), "-o", str(o)],
                     f"compiling {api}"))
    _compile_all(jobs)
    binaries = {}
    for v in (2, 3):
        binary = obj / f"fmi{v}" / f"{name}.so"
        binary.parent.mkdir(exist_ok=True)
        link = [CC, "-shared", "-fvisibility=hidden", "-o", str(binary), *objects,
                str(obj / (Path(API[v]).stem + ".o"))]
        if gen.libraries:  # shipped next to the binary
            link += ["-Wl,-rpath,$ORIGIN", *(str(lib) for lib in gen.libraries)]
        link.append("-lm")
        _run(link, f"linking the FMI {v}.0 binary of {name}")
        binaries[v] = binary
    return binaries


def package(spec: Entity, version: int, target: Path, gen: Generated, binary: Path) -> None:
    """Step 3: zip one FMU: modelDescription.xml, the binary and its shipped libraries, sources/ (the
    C and the FMI headers, buildDescription.xml) and resources/. Entries are sorted and carry fixed
    timestamps and permissions; the archive is written beside ``target`` and renamed over it."""
    import zipfile

    from . import model_description as md
    from .documentation import index_html

    target.parent.mkdir(parents=True, exist_ok=True)
    sources = list(gen.sources[version])
    entries: dict[str, bytes] = {"modelDescription.xml": gen.xml[version].read_bytes()}
    bin_dir = f"binaries/{PLATFORM[version]}/"
    entries[bin_dir + f"{spec.name}.so"] = binary.read_bytes()
    for lib in gen.libraries:
        entries[bin_dir + lib.name] = lib.read_bytes()
    for name in (*sources, *gen.headers):
        entries["sources/" + name] = (gen.src / name).read_bytes()
    for name in FMI_HEADERS[version]:
        entries["sources/" + name] = (fmi_headers() / name).read_bytes()
    entries["sources/buildDescription.xml"] = md.build_description(spec, sources, include="include" if gen.headers
                                                                    else None, libraries=gen.libraries)
    entries["documentation/index.html"] = index_html(spec, version, md.identity(spec))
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


def build(spec: Entity, *, root: Path | None = None, force: bool = False,
          log: Callable[[str], None] = lambda s: None) -> BuildResult:
    """Build both FMUs of an entity unless they are up to date (same :func:`fingerprint` as the last
    build, both FMUs present): :func:`generate`, :func:`compile_binaries`, :func:`package`.

    The fingerprint is written last, so an interrupted build is redone."""
    root = Path(root) if root else build_root()
    if spec.name in ("fmi2", "fmi3"):
        raise BuildError(f"'{spec.name}' is reserved for the FMU folders; rename the entity")
    work = root / spec.name
    fmus = fmu_paths(spec.name, root)
    fp = fingerprint(spec)
    done = work / "fingerprint"
    if not force and done.exists() and done.read_text() == fp and all(p.exists() for p in fmus.values()):
        log(f"{spec.name}: up to date")
        return BuildResult(spec.name, fmus[2], fmus[3], False)

    log(f"{spec.name}: generating C")
    gen = generate(spec, work, fp)
    log(f"{spec.name}: compiling")
    binaries = compile_binaries(spec.name, gen, work / "obj")
    for v in (2, 3):
        package(spec, v, fmus[v], gen, binaries[v])
    done.write_text(fp)
    log(f"{spec.name}: wrote {fmus[2]} and {fmus[3]}")
    return BuildResult(spec.name, fmus[2], fmus[3], True)
