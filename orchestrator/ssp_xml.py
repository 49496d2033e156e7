"""The file side of SSP: namespaces, a safe XML parser, and packages (.ssp archives, bare .ssd folders).

SSP 2.0 keeps the SSP 1.0 namespace URIs (``http://ssp-standard.org/SSP1/...``);
a 2.0 document differs by ``version="2.0"`` and by new type elements such as
``Float64``. Both are read with the same names below.

An .ssp is extracted once into a content-addressed cache folder,
``$COSOT_CACHE_DIR/ssp/<stem>-<sha256[:16]>`` (default cache:
``$XDG_CACHE_HOME/cosot`` or ``~/.cache/cosot``). The folder outlives the
process on purpose: a System read from an .ssp points its components at FMUs
in there, and it stays valid when the System is run later, pickled to a
worker, or read again (the same bytes reuse the same folder).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlsplit
from urllib.request import url2pathname

from lxml import etree

from .cache import cache_root, file_digest
from .limits import archive_problem, declares_doctype, file_kind_problem, limit
from .system import ConfigError, Origin

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
SSB = "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary"
OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"  # libcosim's (com.opensimulationplatform)
COSOT = "urn:cosot:ssp-annotations:1"
NSMAP = {"ssd": SSD, "ssc": SSC, "ssv": SSV}

DEFAULT_SSD = "SystemStructure.ssd"


def tag(ns: str, local: str) -> str:
    return f"{{{ns}}}{local}"


def origin(file: str, el) -> Origin:
    return Origin(file, getattr(el, "sourceline", None))


def parse_xml(path: Path, file: str):
    """The root element of an XML file; refuses DOCTYPE and ENTITY declarations (XML external entities)."""
    problem = file_kind_problem(path)
    if problem is None and path.stat().st_size > limit("COSOT_MAX_DESCRIPTION_BYTES"):
        problem = (f"it is {path.stat().st_size} bytes, more than the limit of {limit('COSOT_MAX_DESCRIPTION_BYTES')} "
                   "(COSOT_MAX_DESCRIPTION_BYTES)")
    if problem:
        raise ConfigError(Origin(file), f"cannot read the file: {problem}")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(Origin(file), f"cannot read the file: {exc.strerror}") from None
    refusal = ("declares a DOCTYPE or entities; refusing to read it (SSP documents need neither, and "
               "external entities can pull in local files)")
    if declares_doctype(data):
        raise ConfigError(Origin(file), refusal)
    parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True, remove_comments=True,
                             remove_pis=True)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise ConfigError(Origin(file, exc.lineno or None), f"not well-formed XML: {exc.msg}") from None
    info = root.getroottree().docinfo
    if info.doctype or info.internalDTD is not None:  # an encoding the byte scan above cannot see (UTF-16)
        raise ConfigError(Origin(file), refusal)
    return root


@dataclass
class Package:
    """Where an SSD and the files it references live: an extracted .ssp, or the folder of a bare .ssd."""

    source: Path  # the .ssp or .ssd the user named
    root: Path  # relative URIs resolve against this folder
    ssd: Path
    packaged: bool

    def label(self, path: Path) -> str:
        """How errors name a file: 'system.ssp!/resources/x.ssv' inside a package, else the path."""
        if not self.packaged:
            return str(path)
        return f"{self.source}!/{path.relative_to(self.root).as_posix()}"

    def resolve(self, uri: str, where: Origin, what: str) -> Path:
        """A source URI (relative to the SSD, or file: for a bare .ssd) as an existing file."""
        parts = urlsplit(uri)
        inside = "the package" if self.packaged else str(self.root)
        if parts.fragment:
            raise ConfigError(where, f"{what} '{uri}' has a fragment; references into documents are not supported")
        if parts.scheme == "file" and not self.packaged:
            path = Path(url2pathname(parts.path))
        elif parts.scheme or parts.netloc:
            raise ConfigError(where, f"{what} '{uri}' is not a relative URI; give the file's path relative to "
                                     f"the SSD{' (inside the package)' if self.packaged else ''}")
        else:
            rel = PurePosixPath(unquote(parts.path))
            if self.packaged and (rel.is_absolute() or ".." in rel.parts):
                raise ConfigError(where, f"{what} '{uri}' points outside the package; refusing it")
            path = self.root / rel
        if self.packaged and not path.resolve().is_relative_to(self.root.resolve()):
            raise ConfigError(where, f"{what} '{uri}' points outside the package; refusing it")
        if not path.is_file():
            raise ConfigError(where, f"{what} '{uri}' is not in {inside}")
        return path


def open_package(path: Path) -> Package:
    """A bare .ssd as it lies, or an .ssp checked entry by entry and extracted into the cache."""
    problem = file_kind_problem(path)
    if problem:
        raise ConfigError(Origin(str(path)), f"cannot read it: {problem}")
    if path.suffix.lower() == ".ssd":
        return Package(path, path.parent, path, packaged=False)
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            for name in names:
                if _escapes(name):
                    raise ConfigError(Origin(str(path)), f"the archive entry '{name}' points outside the package; "
                                                         "refusing to extract it")
            problem = archive_problem(z)
            if problem:
                raise ConfigError(Origin(str(path)), f"refusing to extract the package: {problem}")
            if DEFAULT_SSD not in names:
                raise ConfigError(Origin(str(path)), f"the archive has no {DEFAULT_SSD} at its root (an .ssp "
                                                     "is a zip with SystemStructure.ssd and resources/)")
            size = z.getinfo(DEFAULT_SSD).file_size
            if size > limit("COSOT_MAX_DESCRIPTION_BYTES"):
                raise ConfigError(Origin(str(path)), f"{DEFAULT_SSD} is {size} bytes, more than the limit of "
                                                     f"{limit('COSOT_MAX_DESCRIPTION_BYTES')} (COSOT_MAX_DESCRIPTION_BYTES)")
            folder = _extract(path, z)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError) as exc:
        if not isinstance(exc, zipfile.BadZipFile):
            raise ConfigError(Origin(str(path)), f"cannot extract the package: {exc}") from None
        raise ConfigError(Origin(str(path)), "not a zip archive (an .ssp is a zip file)") from None
    return Package(path, folder, folder / DEFAULT_SSD, packaged=True)


def _escapes(name: str) -> bool:
    pure = PurePosixPath(name)
    return (name.startswith(("/", "\\")) or "\\" in name or ".." in pure.parts
            or (bool(pure.parts) and ":" in pure.parts[0]))


def _extract(path: Path, z: zipfile.ZipFile) -> Path:
    parent = cache_root() / "ssp"
    folder = parent / f"{path.stem}-{file_digest(path)[:16]}"
    if (folder / DEFAULT_SSD).is_file():
        return folder
    try:
        parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=".extract-", dir=parent))
    except OSError as exc:
        raise ConfigError(Origin(str(path)), f"cannot extract the package into {parent}: {exc.strerror}; set "
                                             "COSOT_CACHE_DIR to a writable folder") from None
    try:
        z.extractall(work)
        try:
            os.rename(work, folder)  # atomic: a reader sees the whole package or none
        except OSError:
            if not (folder / DEFAULT_SSD).is_file():  # not another process that won the race
                raise
    except OSError as exc:
        raise ConfigError(Origin(str(path)), f"cannot extract the package into {parent}: {exc.strerror}") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return folder
