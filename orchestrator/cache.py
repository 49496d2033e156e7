"""cosot's cache folder, and the extracted-FMU cache in it.

``$COSOT_CACHE_DIR`` (default ``$XDG_CACHE_HOME/cosot``, else ``~/.cache/cosot``)
holds what a run can reuse from the last: the compiled stepper (``native/``),
extracted SSP packages (``ssp/``), initialization states (``init/``) and
extracted FMUs (``fmu/``). Every entry is keyed by the SHA-256 of what it was
made from, written under a temporary name and renamed into place (a reader sees
a whole entry or none), so concurrent runs share it safely.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

FMU_ENTRIES = 32
"""Extracted FMUs kept; the least recently used beyond this are removed once unused for IN_USE seconds."""
IN_USE = 3600.0
"""[s] an entry used this recently may be in use by a run of another process (an FMU loads its resources when it
is instantiated): never removed."""


def cache_root() -> Path:
    env = os.environ.get("COSOT_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "cosot"


_DIGESTS: dict[tuple, str] = {}


def file_digest(path: Path) -> str:
    """SHA-256 of a file (hex), read in 1 MiB blocks; remembered in this process while the file's path, size,
    modification time and inode stay the same."""
    st = path.stat()
    key = (str(Path(path).resolve()), st.st_size, st.st_mtime_ns, st.st_ino)
    if key not in _DIGESTS:
        digest = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        _DIGESTS[key] = digest.hexdigest()
    return _DIGESTS[key]


def fmu_cache_enabled() -> bool:
    return os.environ.get("COSOT_FMU_CACHE", "1") != "0"


def cached_extraction(path: Path, extract) -> Path | None:
    """The folder of ``path`` extracted by ``extract(path, into)``, made once per content and reused;
    None when the cache is off (``COSOT_FMU_CACHE=0``) or not writable (the caller then extracts a
    private copy)."""
    if not fmu_cache_enabled():
        return None
    parent = cache_root() / "fmu"
    folder = parent / f"{path.stem}-{file_digest(path)[:32]}"
    done = folder / ".complete"
    if done.is_file():
        os.utime(done)  # most recently used
        return folder
    try:
        parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=".extract-", dir=parent))
    except OSError:
        return None
    try:
        extract(path, work)
        (work / ".complete").write_text(str(path) + "\n")
        try:
            os.rename(work, folder)
        except OSError:
            if not done.is_file():  # not another process that won the race
                raise
    except OSError:
        return None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    _evict(parent)
    return folder


STALE_EXTRACTION = 3600.0
"""Seconds after which a temporary ``.extract-*`` folder in the cache is a killed process's leftover."""


def _evict(parent: Path) -> None:
    """Keep the FMU_ENTRIES most recently used entries (and any used within IN_USE); remove the leftovers of
    killed extractions."""
    import time

    entries = []
    for child in parent.iterdir():
        if child.name.startswith(".extract-"):
            try:
                if time.time() - child.stat().st_mtime > STALE_EXTRACTION:
                    shutil.rmtree(child, ignore_errors=True)
            except OSError:
                pass
            continue
        marker = child / ".complete"
        if marker.is_file():
            entries.append((marker.stat().st_mtime_ns, child))
    recent = time.time_ns() - int(IN_USE * 1e9)
    for used, child in sorted(entries, reverse=True)[FMU_ENTRIES:]:
        if used > recent:
            continue
        shutil.rmtree(child, ignore_errors=True)
