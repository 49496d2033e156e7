"""Build stamps: "is this entity up to date?" answered from ``stat()`` alone, without its factory.

An entity's factory (``entities.ENTITIES[name]``) is costly: it builds casadi
functions, compiles Modelica with rumoca, writes the robot's MJCF. The
builder's :func:`~cosot.fmus.build.fingerprint` needs the spec it returns. So
at the end of every successful build :func:`build_entity` writes
``<build>/<entity>/stamp.json``: every input that factory and build depended
on, each with its size, ``mtime_ns`` and SHA-256, plus the fingerprint, the
tool versions, the compiler and its flags, and the two FMUs with their
SHA-256. :func:`stale_reason` reads it back and stats each file: same size and
mtime, unchanged; another mtime, re-hashed and compared. Only when the stamp
says stale (or is missing, or the build is forced) is the factory called and
the fingerprint path of :func:`~cosot.fmus.build.build` taken.

What a stamp records (``inputs``):

* ``python``: the source file of every module the factory and the build ran
  from: every loaded module of the ``cosot`` package (except the
  ``cosot.orchestrator`` and ``cosot.reports`` modules already loaded before
  the factory ran: the caller's own code, which no module of fmus/ or models/
  imports; ``tests/test_architecture.py`` checks that), every module first
  imported while the factory and the build ran, and the factory's own module.
* ``data``: every file opened for reading through Python meanwhile (an audit
  hook sees ``open``: the sot stack ``.toml`` files, the robot's model
  sources, the MJCF folder; a file looked for and not found is recorded as
  ``{"absent": true}``), every data file (not ``.py``) of the package folders
  of those modules and of their non-package subfolders (the Modelica ``.mo``
  files are read by rumoca's native code, which no hook sees), the files the
  FMU is made from (kernel sources and headers, libmujoco, the resources,
  FMPy's FMI headers, the builder's sources and runtime C) and the
  compiler's driver and ``cc1``. The build's own outputs (``<build>/<entity>/``,
  the FMUs) are not inputs.
* ``listings``: the folders listed through Python (a glob, an ``rglob`` of
  the resources; not the import system's own listings) and the data folders
  above, by the SHA-256 of their sorted names, so a new file in them is seen.
* ``environment``: the Python version, and per ``site-packages`` folder the
  installed distributions (name, version, and the ``mtime_ns`` of their
  ``.dist-info``) instead of hashing third-party files: the mujoco or
  example-robot-data wheels' meshes are covered by their version. Files under
  the interpreter's prefixes are otherwise not recorded, except the ones the
  FMU is made from (libmujoco, the FMI headers), which are.

The file, in short (paths are absolute; every file entry is ``{"size",
"mtime_ns", "sha256"}``)::

    {"format": 1, "entity": "sot", "fingerprint": "<sha256>", "casadi": "3.8.2",
     "compiler": {"cc": "gcc", "path": "/usr/bin/x86_64-linux-gnu-gcc-12", "cc1": "...",
                  "version": "gcc (Debian 12.2.0-14+deb12u1) 12.2.0", "flags": "gcc -std=c11 ..."},
     "fmus": {"2": {"path": ".../fmi2/sot.fmu", <entry>}, "3": {...}},
     "inputs": {"python": {path: <entry>}, "data": {path: <entry> | {"absent": true}},
                "listings": {folder: {"kind": "all" | "data", "sha256": ...}},
                "environment": {"python": sys.version, "executable": ...,
                                "site_packages": {folder: {"digest": ..., "distributions": {name: version}}}}}}

``<build>/registry.json`` keeps the registry's entity names the same way
(``entities.ENTITIES`` keys and the modules importing the registry ran), so
``cosot build`` with no names need not import it (it imports casadi).

Why the list is complete: what the factory and the build do is decided by
the code they run and the files they read. The code is the recorded
modules; a module the factory would *newly* import can only be imported
because some recorded module (or data file, or listed folder) changed, which
the check sees first. The files are the recorded data files; a file it would
newly read is named by recorded code or data, or found by listing a recorded
folder, or was looked for and recorded absent. Not seen: files read by native
code outside the cosot package folders and the interpreter's prefixes (none
today; the builder's own such reads, the kernel's headers and libraries, are
recorded from the spec), and a mere ``os.stat``/``exists()`` of a path that
is never opened (stat raises no audit event). Every doubt goes to "stale": a
file that changed between the moment it was read and the moment the stamp
was written is recorded with no hash, so the next check calls it stale. A
stale verdict costs the factory and a fingerprint comparison, which rebuilds
nothing if the FMU's inputs are the same, and writes a new stamp.

This module imports only the standard library and :mod:`cosot.fmus.build`
(itself standard library only at load time): the up-to-date path of
``cosot build`` never loads numpy or casadi.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat as _stat
import sys
from pathlib import Path
from typing import Callable

from .build import CC, FMI_HEADERS, HERE, BuildResult, build, build_root, compile_flags, fmi_headers, fmu_paths

FORMAT = 1
STAMP = "stamp.json"
REGISTRY = "registry.json"
_CALLER_PACKAGES = ("cosot.orchestrator", "cosot.reports")
_SYSTEM = ("/proc/", "/sys/", "/dev/")
_CHUNK = 1 << 20


# ---------------------------------------------------------------------------- files


def sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def _stat_key(path: str) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_size, st.st_mtime_ns) if _stat.S_ISREG(st.st_mode) else None


def file_entry(path: str | Path, first: tuple[int, int] | None = None) -> dict | None:
    """``{"size", "mtime_ns", "sha256"}`` of a regular file, or None if there is none.

    ``first`` is the (size, mtime_ns) the file had when it was read: if it changed since,
    the entry keeps the old stat and no hash, so the next check calls it stale."""
    now = _stat_key(str(path))
    if now is None:
        return None
    if first is not None and first != now:
        return {"size": first[0], "mtime_ns": first[1], "sha256": None}
    digest = sha256(path)
    if _stat_key(str(path)) != now:  # written while we hashed it
        return {"size": now[0], "mtime_ns": now[1], "sha256": None}
    return {"size": now[0], "mtime_ns": now[1], "sha256": digest}


def file_unchanged(path: str, entry: dict) -> bool:
    """Same size and mtime: unchanged; another mtime (same size): re-hashed and compared. An entry
    ``{"absent": true}`` (a file that was looked for and not there) is unchanged while it stays absent."""
    if entry.get("absent"):
        return not os.path.lexists(path)
    now = _stat_key(path)
    if now is None or now[0] != entry["size"]:
        return False
    if now[1] == entry["mtime_ns"]:
        return True
    return entry["sha256"] is not None and sha256(path) == entry["sha256"]


def _data_names(folder: str) -> list[str] | None:
    """The names in a data folder that matter: everything but Python sources, bytecode and dot files."""
    try:
        names = os.listdir(folder)
    except OSError:
        return None
    return sorted(n for n in names if not n.startswith(".") and n != "__pycache__" and not n.endswith((".py", ".pyc")))


def listing_digest(folder: str, kind: str = "all") -> str | None:
    """SHA-256 of a folder's sorted names (``kind`` "data": only its data names), or None if it is gone."""
    if kind == "data":
        names = _data_names(folder)
    else:
        try:
            names = sorted(os.listdir(folder))
        except OSError:
            names = None
    return None if names is None else hashlib.sha256("\0".join(names).encode()).hexdigest()


# ---------------------------------------------------------------------------- environment


_MEMO: dict = {}


def _prefixes() -> tuple[str, ...]:
    """The interpreter's own trees (standard library, site-packages): covered by versions, not hashed."""
    key = ("prefixes", sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix)
    if key not in _MEMO:
        out = {os.path.realpath(p) for p in key[1:]}
        _MEMO[key] = tuple(p.rstrip(os.sep) + os.sep for p in sorted(out))
    return _MEMO[key]


def _site_dirs() -> list[str]:
    key = ("sites", tuple(sys.path))
    if key not in _MEMO:
        _MEMO[key] = sorted({os.path.realpath(p) for p in sys.path
                             if p and os.path.basename(p) in ("site-packages", "dist-packages") and os.path.isdir(p)})
    return _MEMO[key]


def _distributions(site: str) -> tuple[str, dict[str, str]]:
    """(digest of the .dist-info/.egg-info names and mtimes, name -> version) of one site-packages folder.

    Kept per process while the folder's own mtime stays (installing, removing or reinstalling a
    distribution adds, removes or renames entries of the folder, which changes it)."""
    try:
        key = ("dists", site, os.stat(site).st_mtime_ns)
    except OSError:
        return _scan_distributions(site)
    if key not in _MEMO:
        _MEMO[key] = _scan_distributions(site)
    return _MEMO[key]


def _scan_distributions(site: str) -> tuple[str, dict[str, str]]:
    h = hashlib.sha256()
    versions = {}
    try:
        names = sorted(os.listdir(site))
    except OSError:
        names = []
    for n in names:
        if n.endswith((".dist-info", ".egg-info")):
            try:
                mtime = os.stat(os.path.join(site, n)).st_mtime_ns
            except OSError:
                continue
            h.update(f"{n}\0{mtime}\0".encode())
            stem = n.rsplit(".", 1)[0]
            dist, _, version = stem.partition("-")
            versions[dist] = version
    return h.hexdigest(), versions


def _environment() -> dict:
    sites = {}
    for site in _site_dirs():
        digest, versions = _distributions(site)
        sites[site] = {"digest": digest, "distributions": versions}
    return {"python": sys.version, "executable": sys.executable, "site_packages": sites}


def _which(cc: str) -> str | None:
    if os.sep in cc:
        return os.path.realpath(cc) if os.path.isfile(cc) else None
    for d in os.environ.get("PATH", os.defpath).split(os.pathsep):
        p = os.path.join(d or ".", cc)
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return os.path.realpath(p)
    return None


_COMPILER: dict[str, dict] = {}


def _compiler() -> dict:
    """The compiler's identity: resolved driver, ``--version``'s first line, ``cc1``, the flags."""
    key = CC + os.environ.get("PATH", "")
    if key not in _COMPILER:
        import subprocess

        path = _which(CC)
        version, cc1 = "", None
        if path:
            out = subprocess.run([CC, "--version"], capture_output=True, text=True)
            version = (out.stdout.splitlines() or [""])[0]
            prog = subprocess.run([CC, "-print-prog-name=cc1"], capture_output=True, text=True).stdout.strip()
            cc1 = os.path.realpath(prog) if prog and os.path.isfile(prog) else None
        _COMPILER[key] = {"cc": CC, "path": path, "version": version, "cc1": cc1}
    return {**_COMPILER[key], "flags": compile_flags()}


# ---------------------------------------------------------------------------- recording


class Recorder:
    """What Python code opens and lists while it is active (see the module docstring).

    Files opened for writing are remembered as produced: when they are read too, their final
    content is what the stamp records. ``exclude`` are path prefixes of the build's own outputs."""

    def __init__(self, exclude: tuple[str, ...] = (), exclude_dirs: tuple[str, ...] = ()):
        self.exclude = tuple(exclude) + _SYSTEM + _prefixes()
        self.exclude_dirs = frozenset(exclude_dirs)
        self.first: dict[str, tuple[int, int] | None] = {}
        self.read: set[str] = set()
        self.produced: set[str] = set()
        self.listed: set[str] = set()
        self.modules_before: frozenset[str] = frozenset()
        self.failed = False  # something could not be recorded: write no stamp

    def __enter__(self) -> "Recorder":
        _install_hook()
        self.modules_before = frozenset(sys.modules)
        for name, mod in list(sys.modules.items()):
            path = _module_file(mod)
            if path and (name == "cosot" or name.startswith("cosot.")):
                self.first.setdefault(path, _stat_key(path))
        _ACTIVE.append(self)
        return self

    def __exit__(self, *exc) -> None:
        _ACTIVE.remove(self)

    def _open(self, path: str, writing: bool) -> None:
        if path.endswith(".pyc"):
            head, tail = os.path.split(path)
            if os.path.basename(head) == "__pycache__":  # the module's source, as it was when imported
                source = os.path.join(os.path.dirname(head), tail.split(".", 1)[0] + ".py")
                if not source.startswith(self.exclude):
                    self.first.setdefault(source, _stat_key(source))
            return
        if path.startswith(self.exclude):
            return
        if writing:
            self.produced.add(path)
        else:
            self.read.add(path)
            if path not in self.produced:
                self.first.setdefault(path, _stat_key(path))

    def _list(self, path: str) -> None:
        if not path.startswith(self.exclude) and path not in self.exclude_dirs:
            self.listed.add(path)


_ACTIVE: list[Recorder] = []
_HOOKED = False
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND


def _abspath(p) -> str | None:
    if isinstance(p, int) or p is None:
        return None
    try:
        p = os.fsdecode(os.fspath(p))
    except TypeError:
        return None
    return os.path.abspath(p)


def _hook(event: str, args: tuple) -> None:
    if not _ACTIVE or event not in ("open", "os.listdir", "os.scandir"):
        return
    try:
        _record(event, args)
    except Exception:  # an audit hook that raises would fail the audited call; never do that
        for r in _ACTIVE:
            r.failed = True


def _record(event: str, args: tuple) -> None:
    if event == "open":
        path = _abspath(args[0])
        if path is None:
            return
        mode, flags = args[1], args[2]
        writing = any(c in mode for c in "wax+") if isinstance(mode, str) else bool((flags or 0) & _WRITE_FLAGS)
        for r in _ACTIVE:
            r._open(path, writing)
    elif event in ("os.listdir", "os.scandir"):
        if sys._getframe(1).f_code.co_filename.startswith("<frozen importlib"):
            return  # the import system's path cache: imports are recorded as modules
        path = _abspath(args[0] if args and args[0] is not None else ".")
        if path is None:
            return
        for r in _ACTIVE:
            r._list(path)


def _install_hook() -> None:
    global _HOOKED
    if not _HOOKED:
        sys.addaudithook(_hook)
        _HOOKED = True


def _module_file(mod) -> str | None:
    path = getattr(mod, "__file__", None)
    if not isinstance(path, str) or not path.endswith(".py"):
        return None
    return os.path.abspath(path)


def _python_sources(rec: Recorder, extra_modules: tuple[str, ...]) -> dict[str, str]:
    """path -> module name of the modules the recorded work depended on (rules: module docstring)."""
    out = {}
    for name, mod in list(sys.modules.items()):
        path = _module_file(mod)
        if path is None or path.startswith(rec.exclude):
            continue
        ours = name == "cosot" or name.startswith("cosot.")
        caller = name in rec.modules_before and any(name == p or name.startswith(p + ".") for p in _CALLER_PACKAGES)
        if name not in rec.modules_before or name in extra_modules or (ours and not caller):
            out[path] = name
    return out


def _data_folders(python: dict[str, str], skip: tuple[str, ...]) -> list[str]:
    """The package folders of the cosot modules and their non-package subfolders (recursively), but
    not the build folders (``skip`` and ``fmus/build``)."""
    skip = skip + (str((HERE / "build").resolve()) + os.sep, str(build_root().resolve()) + os.sep)
    folders = sorted({os.path.dirname(p) for p, name in python.items() if name == "cosot" or name.startswith("cosot.")})
    out, queue = [], list(folders)
    seen = set()
    while queue:
        d = queue.pop()
        if d in seen or d.startswith(skip) or d + os.sep in skip:
            continue
        seen.add(d)
        out.append(d)
        for n in _data_names(d) or ():
            sub = os.path.join(d, n)
            if os.path.isdir(sub) and not os.path.exists(os.path.join(sub, "__init__.py")):
                queue.append(sub)
    return sorted(out)


def _spec_files(spec) -> tuple[list[str], list[str]]:
    """(files, folders) the FMU is made from, wherever they are: kernel sources, headers, libraries,
    resources, FMPy's FMI headers."""
    from .build import builder_sources

    files = [str(p) for p in builder_sources()]
    folders: list[str] = []
    headers = fmi_headers()
    files += [str(headers / n) for names in FMI_HEADERS.values() for n in names]
    k = spec.kernel
    files += [str(Path(p).resolve()) for p in (*getattr(k, "sources", ()), *getattr(k, "libraries", ()))]
    trees = [Path(d) for d in getattr(k, "include_dirs", ())] + [Path(src) for src, _ in spec.resources]
    for tree in trees:
        tree = tree.resolve()
        if tree.is_file():
            files.append(str(tree))
            continue
        folders.append(str(tree))
        for p in sorted(tree.rglob("*")):
            (folders if p.is_dir() else files).append(str(p))
    return files, folders


def inputs_of(rec: Recorder, *, spec=None, extra_modules: tuple[str, ...] = (), skip: tuple[str, ...] = ()) -> dict:
    """The ``inputs`` section of a stamp from what ``rec`` saw (and the spec's own files)."""
    python = _python_sources(rec, extra_modules)
    data_folders = _data_folders(python, skip + rec.exclude)
    data: dict[str, dict | None] = {}
    listings: dict[str, dict] = {}
    for path in sorted(rec.read):
        if path not in python and not path.startswith(skip):
            data[path] = None
    for d in sorted(rec.listed):  # listed by code: every name counts
        if not d.startswith(skip) and os.path.isdir(d):
            listings[d] = {"kind": "all", "sha256": listing_digest(d)}
    for d in data_folders:
        listings.setdefault(d, {"kind": "data", "sha256": listing_digest(d, "data")})
        for n in _data_names(d) or ():
            p = os.path.join(d, n)
            if os.path.isfile(p):
                data.setdefault(p, None)
    if spec is not None:
        files, folders = _spec_files(spec)
        for p in files:
            data.setdefault(p, None)
        for d in folders:
            listings.setdefault(d, {"kind": "all", "sha256": listing_digest(d)})
        comp = _compiler()
        for p in (comp["path"], comp["cc1"]):
            if p:
                data.setdefault(p, None)

    def entry(path: str) -> dict | None:
        return file_entry(path, None if path in rec.produced else rec.first.get(path))

    out_python = {p: e for p in sorted(python) if (e := entry(p)) is not None}
    out_data = {}
    for p in sorted(data):
        if p not in out_python:
            e = entry(p)
            if e is None and p in rec.read and not os.path.lexists(p):
                e = {"absent": True}  # opened and not found: its appearance would matter
            if e is not None:
                out_data[p] = e
    return {"python": out_python, "data": out_data,
            "listings": {d: v for d, v in sorted(listings.items()) if v["sha256"] is not None},
            "environment": _environment()}


def _rel(path: str) -> str:
    root = str(HERE.parent) + os.sep
    return path[len(root):] if path.startswith(root) else path


def inputs_changed(inputs: dict) -> str | None:
    """Why the recorded inputs are not what they were (the first difference found), or None."""
    env = inputs.get("environment", {})
    if env.get("python") != sys.version:
        return "another Python"
    sites = env.get("site_packages", {})
    if sorted(sites) != _site_dirs():
        return "other site-packages folders"
    for site, recorded in sites.items():
        if _distributions(site)[0] != recorded["digest"]:
            return f"installed packages changed in {site}"
    for section in ("python", "data"):
        for path, e in inputs.get(section, {}).items():
            if not file_unchanged(path, e):
                return f"{_rel(path)} changed"
    for folder, e in inputs.get("listings", {}).items():
        if listing_digest(folder, e["kind"]) != e["sha256"]:
            return f"files added or removed in {_rel(folder)}"
    return None


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("format") == FORMAT else None


# ---------------------------------------------------------------------------- entity stamps


def stamp_path(name: str, root: Path | None = None) -> Path:
    return (Path(root) if root else build_root()) / name / STAMP


def stale_reason(name: str, root: Path | None = None) -> str | None:
    """None when the entity's FMUs are up to date by its stamp, else why not (no factory is called)."""
    return _check(name, Path(os.path.abspath(root or build_root())))[0]


def is_up_to_date(name: str, root: Path | None = None) -> bool:
    """Whether the stamp of ``name`` says its FMUs are up to date; calls no entity factory."""
    return stale_reason(name, root) is None


def _check(name: str, root: Path) -> tuple[str | None, bool]:
    """(why the entity is stale or None, whether it is because its FMUs were altered or removed)."""
    stamp = _read_json(stamp_path(name, root))
    if stamp is None:
        return "no build stamp", False
    try:
        if stamp.get("entity") != name:
            return "the stamp is another entity's", False
        comp = stamp.get("compiler", {})
        if comp.get("cc") != CC or comp.get("flags") != compile_flags() or comp.get("path") != _which(CC):
            return "another compiler or other flags", False
        why = _fmus_changed(stamp, name, root)
        if why:
            return why, True
        return inputs_changed(stamp.get("inputs", {})), False
    except (AttributeError, KeyError, TypeError, ValueError):
        return "unreadable build stamp", False


def _fmus_changed(stamp: dict, name: str, root: Path) -> str | None:
    """Why the FMUs are not the ones the stamp's build wrote, or None."""
    for v, path in fmu_paths(name, root).items():
        e = stamp.get("fmus", {}).get(str(v))
        if e is None or e.get("path") != str(path) or not file_unchanged(str(path), e):
            return f"{path.name} (FMI {v}.0) missing or changed"
    return None


def write_stamp(result: BuildResult, spec, fp: str, rec: Recorder, *, root: Path, factory=None) -> Path:
    """Write ``<root>/<entity>/stamp.json`` after a successful build (format: module docstring)."""
    name = result.name
    work = root / name
    skip = tuple(str(p) + os.sep for p in (work.resolve(), (root / "fmi2").resolve(), (root / "fmi3").resolve()))
    extra = (factory.__module__,) if factory is not None and getattr(factory, "__module__", None) else ()
    fmus = {}
    for v, path in ((2, result.fmi2), (3, result.fmi3)):
        fmus[str(v)] = {"path": str(path), **file_entry(path)}
    casadi = sys.modules.get("casadi")
    stamp = {
        "format": FORMAT,
        "entity": name,
        "fingerprint": fp,
        "casadi": getattr(casadi, "__version__", None),
        "compiler": _compiler(),
        "fmus": fmus,
        "inputs": inputs_of(rec, spec=spec, extra_modules=extra, skip=skip),
    }
    path = work / STAMP
    _write_json(path, stamp)
    return path


def build_entity(name: str, *, root: Path | None = None, force: bool = False,
                 log: Callable[[str], None] = lambda s: None) -> BuildResult:
    """Build a registered entity (``entities.ENTITIES[name]``) unless its stamp says it is up to date.

    Up to date: nothing is imported or called beyond this module. Otherwise the factory runs and
    :func:`~cosot.fmus.build.build` compares fingerprints (rebuilding only if they differ), both
    under a :class:`Recorder`, and a new stamp is written."""
    root = Path(os.path.abspath(root or build_root()))
    if not force:
        why, fmus_altered = _check(name, root)
        if why is None:
            fmus = fmu_paths(name, root)
            log(f"{name}: up to date")
            return BuildResult(name, fmus[2], fmus[3], False)
        log(f"{name}: checking ({why})")
        force = fmus_altered  # an FMU was altered or removed since it was built: write it again
    work = (root / name).resolve()
    outputs = tuple(str(p) + os.sep for p in (work, (root / "fmi2").resolve(), (root / "fmi3").resolve()))
    with Recorder(exclude=outputs, exclude_dirs=(str(root.resolve()),)) as rec:
        from . import entities

        factory = entities.ENTITIES.get(name)
        if factory is None:
            raise KeyError(f"no entity named '{name}' (known: {', '.join(sorted(entities.ENTITIES))})")
        spec = factory()
        result = build(spec, root=root, force=force, log=log)
    if spec.name == name and not rec.failed:
        write_stamp(result, spec, (root / name / "fingerprint").read_text(), rec, root=root, factory=factory)
    return result


# ---------------------------------------------------------------------------- the registry's names


def entity_names(root: Path | None = None) -> list[str]:
    """The registered entities' names (``entities.ENTITIES`` keys), without importing the registry
    when ``<root>/registry.json`` says its modules did not change (the registry imports casadi)."""
    if "cosot.fmus.entities" in sys.modules:
        return sorted(sys.modules["cosot.fmus.entities"].ENTITIES)
    root = Path(root) if root else build_root()
    path = root / REGISTRY
    reg = _read_json(path)
    try:
        if reg is not None and inputs_changed(reg.get("inputs", {})) is None:
            return [str(n) for n in reg["entities"]]
    except (AttributeError, KeyError, TypeError, ValueError):
        pass  # unreadable: import the registry
    with Recorder(exclude_dirs=(str(root.resolve()),)) as rec:
        from . import entities

        names = sorted(entities.ENTITIES)
    if rec.failed:
        return names
    try:
        _write_json(path, {"format": FORMAT, "entities": names, "inputs": inputs_of(rec)})
    except OSError:
        pass  # a read-only build folder: the registry is imported next time too
    return names
