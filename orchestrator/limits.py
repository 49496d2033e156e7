"""What cosot reads from outside, checked before it is read: file kinds, sizes, archive entries, run names.

Every limit can be changed by an environment variable (a whole number of bytes or steps):

* ``COSOT_MAX_CONFIG_BYTES`` (default 16 MiB): a graph file, a parameter file, a bare ``.ssd``;
* ``COSOT_MAX_ARCHIVE_BYTES`` (default 4 GiB): the uncompressed total of an ``.fmu`` or ``.ssp``;
* ``COSOT_MAX_ARCHIVE_ENTRIES`` (default 100,000): the entries of one archive;
* ``COSOT_MAX_DESCRIPTION_BYTES`` (default 64 MiB): a ``modelDescription.xml`` or ``SystemStructure.ssd``;
* ``COSOT_MAX_STEPS`` (default 10^9): the macro steps of one run.

A graph file must be a regular file (not a folder, FIFO or device) in UTF-8.
"""

from __future__ import annotations

import os
import re
import stat
import zipfile
from pathlib import Path, PurePosixPath

from .system import ConfigError, Origin

_DEFAULTS = {
    "COSOT_MAX_CONFIG_BYTES": 16 << 20,
    "COSOT_MAX_ARCHIVE_BYTES": 4 << 30,
    "COSOT_MAX_ARCHIVE_ENTRIES": 100_000,
    "COSOT_MAX_DESCRIPTION_BYTES": 64 << 20,
    "COSOT_MAX_STEPS": 10 ** 9,
}


def limit(name: str) -> int:
    """The limit ``name`` from the environment (a positive whole number), else its default."""
    text = os.environ.get(name, "").strip().replace("_", "")
    try:
        value = int(text)
    except ValueError:
        return _DEFAULTS[name]
    return value if value > 0 else _DEFAULTS[name]


def _size(n: int) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


def file_kind_problem(path: Path, max_bytes: int | None = None) -> str | None:
    """Why ``path`` cannot be read as a file (without opening it), or None."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:
        return exc.strerror or str(exc)
    if stat.S_ISDIR(st.st_mode):
        return "is a folder, not a file"
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        return f"is {kind}, not a regular file"
    if max_bytes is not None and st.st_size > max_bytes:
        return f"is {_size(st.st_size)}, more than the limit of {_size(max_bytes)} (COSOT_MAX_CONFIG_BYTES)"
    return None


def read_text(path: Path, origin: Origin, what: str) -> str:
    """A config file's text: a regular file, at most COSOT_MAX_CONFIG_BYTES, in UTF-8; else a ConfigError."""
    cap = limit("COSOT_MAX_CONFIG_BYTES")
    problem = file_kind_problem(path, cap)
    if problem:
        raise ConfigError(origin, f"cannot read the {what} {path}: {problem}")
    try:
        with open(path, "rb") as f:
            data = f.read(cap + 1)
    except OSError as exc:
        raise ConfigError(origin, f"cannot read the {what} {path}: {exc.strerror}") from None
    if len(data) > cap:
        raise ConfigError(origin, f"cannot read the {what} {path}: more than {_size(cap)} (COSOT_MAX_CONFIG_BYTES)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ConfigError(Origin(str(path), line), f"not UTF-8: byte 0x{data[exc.start]:02x} "
                                                   f"(a {what} is UTF-8 text)") from None


_DRIVE = re.compile(r"^[A-Za-z]:")


def archive_problem(z: zipfile.ZipFile) -> str | None:
    """Why the archive must not be extracted (an entry that could land outside its folder, a link, too big
    or too many entries), or None."""
    infos = z.infolist()
    max_entries = limit("COSOT_MAX_ARCHIVE_ENTRIES")
    if len(infos) > max_entries:
        return f"it has {len(infos)} entries, more than the limit of {max_entries} (COSOT_MAX_ARCHIVE_ENTRIES)"
    total = 0
    seen: set[str] = set()
    for info in infos:
        name = info.filename
        if name.rstrip("/") in seen:
            return f"the archive has two entries named '{name}'"
        seen.add(name.rstrip("/"))
        if (name.startswith("/") or "\\" in name or _DRIVE.match(name) or ".." in PurePosixPath(name).parts
                or "\0" in name):
            return f"the archive entry '{name}' points outside the FMU or package (the folder it is extracted into)"
        if stat.S_ISLNK(info.external_attr >> 16):
            return f"the archive entry '{name}' is a symbolic link"
        total += info.file_size
    max_bytes = limit("COSOT_MAX_ARCHIVE_BYTES")
    if total > max_bytes:
        return (f"it holds {_size(total)} uncompressed, more than the limit of {_size(max_bytes)} "
                "(COSOT_MAX_ARCHIVE_BYTES)")
    return None


_DECLARATIONS = [needle.encode(enc) for needle in ("<!DOCTYPE", "<!ENTITY")
                 for enc in ("utf-8", "utf-16-le", "utf-16-be", "utf-32-le", "utf-32-be")]


def declares_doctype(data: bytes) -> bool:
    """Whether an XML document declares a DOCTYPE or entities, in UTF-8, UTF-16 or UTF-32."""
    return any(needle in data for needle in _DECLARATIONS)


def read_member(z: zipfile.ZipFile, name: str, what: str) -> bytes:
    """An archive member of at most COSOT_MAX_DESCRIPTION_BYTES; ValueError with the reason otherwise."""
    cap = limit("COSOT_MAX_DESCRIPTION_BYTES")
    info = z.getinfo(name)
    if info.file_size > cap:
        raise ValueError(f"{what} is {_size(info.file_size)}, more than the limit of {_size(cap)} "
                         "(COSOT_MAX_DESCRIPTION_BYTES)")
    with z.open(info) as f:
        data = f.read(cap + 1)
    if len(data) > cap:
        raise ValueError(f"{what} is more than the limit of {_size(cap)} (COSOT_MAX_DESCRIPTION_BYTES)")
    return data


def run_name(name: str) -> str:
    """A system name made safe as one folder name under runs/: letters, digits, '.', '_' and '-' only,
    no leading dot (so never absolute, '..' or hidden)."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip("._-")[:100]
    return safe or "system"


def out_folder_problem(folder: Path) -> str | None:
    """Why ``folder`` cannot be a run folder: it is a file, or below one."""
    if folder.exists() and not folder.is_dir():
        return "exists and is not a folder"
    for parent in folder.absolute().parents:
        if parent.exists():
            return None if parent.is_dir() else f"is below {parent}, which is not a folder"
    return None


def check_timing(start: float, stop: float, step: float, origin: Origin, names=("start_time", "stop_time", "step")):
    """Times finite, the step positive, the interval a whole number of steps, and not more than
    COSOT_MAX_STEPS of them; a ConfigError otherwise."""
    import math

    for value, name in zip((start, stop, step), names):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(origin, f"{name} must be a finite number, got {value!r}")
    if step <= 0:
        raise ConfigError(origin, f"{names[2]} must be > 0, got {step!r}")
    if stop <= start:
        raise ConfigError(origin, f"{names[1]} ({stop}) must be after {names[0]} ({start})")
    n = (stop - start) / step
    cap = limit("COSOT_MAX_STEPS")
    if not math.isfinite(n) or n > cap:
        raise ConfigError(origin, f"the interval [{start}, {stop}] s is {n:.3g} macro steps of {step} s, more than "
                                  f"the limit of {cap} (COSOT_MAX_STEPS)")
    if round(n) < 1 or abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ConfigError(origin, f"the {names[2]} {step} s does not divide the interval [{start}, {stop}] s "
                                  f"({n:.6g} steps); choose a {names[1]} of {start} + k * {step}")
