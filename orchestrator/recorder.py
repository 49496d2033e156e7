"""Recording to a run folder: traces (Parquet or CSV) and summary.json.

Rows are collected in a preallocated block and written out block by block, so
a run that fails keeps everything up to its last recorded step, and the step
loop pays one ``numpy.take`` per recorded row.

Crash safety. Each block of a Parquet run is one closed Parquet file,
``traces.parts/part-NNNNNN.parquet``, written under a dot-name, fsynced and
renamed into place (then the folder fsynced): whatever kills the process (an
FMU's segfault, kill -9, power loss), the parts up to the last flushed block
read. When the run ends in any way the process survives (ok, error,
interrupted, terminated, timeout), ``close`` writes the whole run, partial
last block included, as ``traces.parquet`` (atomically, by rename) and
removes the parts. :func:`read_traces` reads either. A CSV run appends each
block and fsyncs it; a torn last line is dropped by :func:`read_traces`.
:class:`RunFolder` is the folder's life: refusal of a non-empty folder
(unless forced), ``run.lock``, summary.json (``running`` from the start, kept
open so that it can be rewritten when the folder turns unwritable, and by
stepper.c's crash handler).

Columns have their signal's type (values.py): float64 for a Float64 (a
Float32 column float32), int8..uint64 for integers and Enumerations (an FMI 2.0
Integer or Enumeration int32, an FMI 3.0 Enumeration int64), bool for a
Boolean; the block holds V's slots as they are (an integer's 64-bit pattern),
converted when a block is written. CSV writes the same values as text.

The rerun recording (``recording.rrd``) is written from these traces after the run, by
reports/recording.py (orchestrator/postrun.py starts it), not in the step loop.
"""

from __future__ import annotations

import csv
import datetime
import io
import json
import os
import shutil
import threading
from pathlib import Path

import numpy as np

from .system import ConfigError
from .values import KINDS, Kind, as_values

BLOCK = 2048
"""rows per block (COSOT_RECORD_BLOCK overrides it, for tests that want frequent flushes)"""
PARQUET_OPTIONS = {"use_dictionary": False}
"""float time series: dictionary encoding (pyarrow's default) costs 5x the rest of a block's write and
rarely pays (a constant column compresses as well plain, through snappy)"""
PARTS = "traces.parts"
LOCK = "run.lock"
SUMMARY = "summary.json"
OUTPUTS = ("traces.parquet", "traces.csv", PARTS, SUMMARY, "recording.rrd", "scene.rrd", "reports.json",
           "reports.log", "report.html", "figures", "graph.dot")
"""what a run writes into its folder: what ``force`` removes from a folder run into before"""


class RecordingError(OSError):
    """The run folder cannot be written (unwritable, removed, disk full)."""


class RunFolderError(ConfigError):
    """A run folder that cannot be used: not empty (without force), in use by another run, or not a folder."""

    def __init__(self, message: str):
        super().__init__(None, message)


def block_size() -> int:
    value = os.environ.get("COSOT_RECORD_BLOCK")
    try:
        return max(1, int(value)) if value else BLOCK
    except ValueError:
        return BLOCK


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_atomic(path: Path, data: bytes) -> None:
    """``path`` holds either its old content or ``data``, whatever happens (write, fsync, rename, fsync)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    _fsync_dir(path.parent)


class Recorder:
    def __init__(self, folder: Path, names: list[str], indices: np.ndarray, fmt: str = "parquet",
                 durable: bool | None = None, metadata: list[dict[str, str]] | None = None,
                 kinds: list[Kind] | None = None):
        self.folder = folder
        self.names = names
        self.indices = indices
        self.kinds = kinds or [KINDS["Float64"]] * len(names)  # per recorded signal: its column's type
        self.fmt = fmt
        self.block = np.empty((block_size(), 1 + len(names)))
        self.rows = 0
        self.total_rows = 0
        self.blocks: list[np.ndarray] = []  # kept in memory for the Python API's result and the final file
        self.parts = 0  # parts written
        self.durable = os.environ.get("COSOT_RECORD_FSYNC", "1") != "0" if durable is None else durable
        self.closed = False
        self.error: RecordingError | None = None  # the first write that failed
        self._lock = threading.Lock()  # flush and close: the master's takeover may close from another thread
        self._csv = None
        folder.mkdir(parents=True, exist_ok=True)
        if fmt == "parquet":  # imported here, not at the first flush inside the step loop
            import pyarrow.parquet  # noqa: F401
        self.metadata = metadata  # per recorded signal: unit and description, in the Parquet schema
        self._schema = None
        self.traces_path = folder / ("traces.parquet" if fmt == "parquet" else "traces.csv")
        self.parts_dir = folder / PARTS

    def record(self, t: float, V: np.ndarray) -> None:
        r = self.rows
        self.block[r, 0] = t
        V.take(self.indices, out=self.block[r, 1:])
        self.rows = r + 1
        if self.rows == len(self.block):
            self.flush()

    def flush(self) -> None:
        with self._lock:
            if self.closed:
                self.rows = 0  # a run taken over (master.py): nothing more is written
                return
            if self.rows == 0:
                return
            data = self.block[: self.rows].copy()
            self.blocks.append(data)
            self.total_rows += self.rows
            self.rows = 0
            if self.error is not None:  # the folder failed before: keep the rows in memory only
                return
            try:
                if self.fmt == "parquet":
                    self._write_part(data)
                else:
                    self._write_csv(data)
            except OSError as exc:
                self.error = RecordingError(exc.errno, f"cannot write the traces into {self.folder}: "
                                                       f"{exc.strerror or exc}")
                raise self.error from None

    def _table(self, data: np.ndarray):
        import pyarrow as pa

        if self._schema is None:  # once: every column's type, unit and description (field metadata)
            meta = self.metadata or [{}] * len(self.names)
            fields = [pa.field("time", pa.float64(), metadata={"unit": "s", "description": "simulated time"})]
            fields += [pa.field(n, _arrow_type(kind), metadata={k: v for k, v in m.items() if v} or None)
                       for n, m, kind in zip(self.names, meta, self.kinds)]
            self._schema = pa.schema(fields, metadata={"producer": "cosot"})
        # columns from their buffers: pa.array(numpy) would probe for pandas, and import it if installed (0.3 s)
        columns = [_arrow_column(pa, data[:, 0], KINDS["Float64"])]
        columns += [_arrow_column(pa, data[:, i + 1], kind) for i, kind in enumerate(self.kinds)]
        return pa.Table.from_arrays(columns, schema=self._schema)

    def _write_part(self, data: np.ndarray) -> None:
        import pyarrow.parquet as pq

        if self.parts == 0:
            self.parts_dir.mkdir(exist_ok=True)
            if self.durable:
                _fsync_dir(self.folder)
        name = f"part-{self.parts:06d}.parquet"
        tmp = self.parts_dir / f".{name}.tmp"
        with open(tmp, "wb") as f:
            pq.write_table(self._table(data), f, **PARQUET_OPTIONS)
            if self.durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, self.parts_dir / name)
        if self.durable:
            _fsync_dir(self.parts_dir)
        self.parts += 1

    def _write_csv(self, data: np.ndarray) -> None:
        if self._csv is None:
            self._csv = open(self.traces_path, "w", newline="")
            header = io.StringIO()
            csv.writer(header, lineterminator="\n").writerow(["time", *self.names])
            self._csv.write(header.getvalue())
        text = io.StringIO()
        if all(kind.code == 0 for kind in self.kinds):
            np.savetxt(text, data, delimiter=",", fmt="%.17g")
        else:  # integers and Booleans as their values (1/0), Float32 values as the doubles they are exactly
            columns = [data[:, 0]] + [as_values(data[:, i + 1], kind) for i, kind in enumerate(self.kinds)]
            formats = ["%.17g"] + ["%.17g" if kind.family == "float" else "%d" for kind in self.kinds]
            rows = np.rec.fromarrays(columns) if columns else data
            np.savetxt(text, rows, delimiter=",", fmt=formats)
        self._csv.write(text.getvalue())
        self._csv.flush()
        if self.durable:
            os.fsync(self._csv.fileno())

    def close(self) -> None:
        """Flush the last rows, then the whole run as traces.parquet (the parts removed), or close the CSV.
        Idempotent; raises RecordingError when the folder cannot be written (the parts stay then)."""
        try:
            self.flush()
        except RecordingError:
            pass
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                if self.fmt == "parquet" and self.error is None:
                    self._write_final()
            except OSError as exc:
                self.error = RecordingError(exc.errno, f"cannot write {self.traces_path}: {exc.strerror or exc}")
            finally:
                if self._csv is not None:
                    try:
                        self._csv.close()
                    except OSError:
                        pass
                    self._csv = None
        if self.error is not None:
            raise self.error

    def _write_final(self) -> None:
        import pyarrow.parquet as pq

        tmp = self.folder / ".traces.parquet.tmp"
        data = self.blocks or [np.empty((0, 1 + len(self.names)))]
        with open(tmp, "wb") as f:
            writer = pq.ParquetWriter(f, self._table(data[0]).schema, **PARQUET_OPTIONS)
            for block in data:
                writer.write_table(self._table(block))
            writer.close()
            if self.durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, self.traces_path)
        if self.durable:
            _fsync_dir(self.folder)
        shutil.rmtree(self.parts_dir, ignore_errors=True)

    def traces(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(time, {name: values}), each signal's values of its type (int arrays, bool arrays, ...)."""
        data = np.concatenate(self.blocks + [self.block[: self.rows]]) if (self.blocks or self.rows) else \
            np.empty((0, 1 + len(self.names)))
        kinds = getattr(self, "kinds", None) or [KINDS["Float64"]] * len(self.names)
        return data[:, 0], {name: data[:, i + 1] if kind.code == 0 else as_values(data[:, i + 1], kind)
                            for i, (name, kind) in enumerate(zip(self.names, kinds))}


def _arrow_type(kind: Kind):
    import pyarrow as pa

    return pa.bool_() if kind.family == "bool" else pa.from_numpy_dtype(np.dtype(kind.dtype))


def _arrow_column(pa, column: np.ndarray, kind: Kind):
    """One recorded column (V's slots) as an Arrow array of the signal's type, from its buffer."""
    values = np.ascontiguousarray(column) if kind.code == 0 else as_values(column, kind)
    if kind.family == "bool":
        return pa.Array.from_buffers(pa.bool_(), len(values), [None, pa.py_buffer(np.packbits(values,
                                                                                            bitorder="little"))])
    return pa.Array.from_buffers(_arrow_type(kind), len(values), [None, pa.py_buffer(values)])


def write_summary(folder: Path, summary: dict) -> Path:
    """summary.json, atomically (a reader sees the old one or the new one, never half of one)."""
    path = folder / SUMMARY
    write_atomic(path, (json.dumps(summary, indent=2, sort_keys=False, default=str) + "\n").encode())
    return path


def read_traces(folder: str | Path):
    """A run folder's traces as one pyarrow Table (column ``time`` first), however the run ended:
    ``traces.parquet`` (any end the process survived), else the parts of a run that died (every row up
    to its last flushed block; an unreadable last part is left out), else ``traces.csv`` (a torn last
    line dropped)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(folder)
    final = folder / "traces.parquet"
    if final.exists():
        return pq.read_table(final)
    parts = sorted((folder / PARTS).glob("part-*.parquet"))
    if parts:
        tables = []
        for part in parts:
            try:
                tables.append(pq.read_table(part))
            except (OSError, pa.ArrowException):
                break
        if tables:
            return pa.concat_tables(tables)
    text = folder / "traces.csv"
    if text.exists():
        return _read_csv(text)
    raise FileNotFoundError(f"{folder}: no traces (traces.parquet, {PARTS}/ or traces.csv)")


def _read_csv(path: Path):
    import pyarrow as pa

    raw = path.read_bytes()
    reader = csv.reader(io.StringIO(raw.decode("utf-8"), newline=""))
    try:
        header = next(reader)
    except StopIteration:
        raise FileNotFoundError(f"{path}: empty") from None
    # the rows: numbers only; a torn last line (no newline yet) is not a row
    body_start = _csv_header_end(raw)
    body = raw[body_start:]
    body = body[: body.rfind(b"\n") + 1]
    rows = [line.split(b",") for line in body.splitlines() if line]
    rows = [r for r in rows if len(r) == len(header)]
    data = np.array(rows, dtype=float).reshape(len(rows), len(header)) if rows else np.empty((0, len(header)))
    return pa.table({name: data[:, i] for i, name in enumerate(header)})


def _csv_header_end(raw: bytes) -> int:
    """The offset just past the header record (quoted names may hold newlines)."""
    quoted = False
    for i, b in enumerate(raw):
        if b == 0x22:  # '"'
            quoted = not quoted
        elif b == 0x0A and not quoted:
            return i + 1
    return len(raw)


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, ValueError, TypeError):
        return False
    return True


def _locked(folder: Path) -> int | None:
    """The pid holding the folder's run.lock, or None when no live run holds it."""
    import fcntl

    path = folder / LOCK
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            text = os.pread(fd, 32, 0).decode(errors="replace").strip()
            return int(text) if text.isdigit() else -1
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def read_summary(folder: str | Path) -> dict:
    """A run folder's summary.json. A run that died without a word (kill -9, power loss) left its
    ``running`` summary: its status is given as ``killed`` (``running`` while its process still holds
    the lock). A crash report (status ``crashed``, from stepper.c) gets its ``time`` from its step."""
    folder = Path(folder)
    summary = json.loads((folder / SUMMARY).read_text())
    if summary.get("status") == "running" and _locked(folder) is None:
        summary["status"] = "killed"
        summary.setdefault("error", {"message": "the run ended without writing its summary (killed by SIGKILL, "
                                                "power loss, or a crash outside cosot's report)",
                                     "component": None})
    if summary.get("status") == "crashed" and summary.get("crashed_step", -1) >= 0 and "step" in summary:
        summary["simulated_time"] = summary["crashed_step"] * summary["step"]  # the steps completed
        summary.setdefault("error", {})["time"] = summary["start_time"] + summary["simulated_time"]
    return summary


class RunFolder:
    """A run folder's life: refused if not empty (unless ``force``: the previous run's outputs removed),
    locked by ``run.lock`` (flock: a run killed leaves no live lock), summary.json ``running`` from the start
    (kept open: :meth:`write_summary` falls back to writing through it when the folder turns unwritable,
    and stepper.c's crash report writes through it)."""

    def __init__(self, path: str | Path, *, force: bool = False, system: str = "", config: str = "",
                 start_time: float = 0.0, stop_time: float = 0.0, step: float = 0.0):
        import fcntl

        self.path = path = Path(path)
        if path.exists() and not path.is_dir():
            raise RunFolderError(f"run folder {path} exists and is not a folder")
        if path.is_dir():
            pid = _locked(path)
            if pid is not None:
                raise RunFolderError(f"run folder {path} is in use by another run (pid {pid})")
            if not force and any(path.iterdir()):
                raise RunFolderError(f"run folder {path} exists and is not empty (use --force, or force=True, "
                                     "to run into it again)")
        try:
            path.mkdir(parents=True, exist_ok=True)
            self._lock_fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RunFolderError(f"run folder {path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._lock_fd)
            raise RunFolderError(f"run folder {path} is in use by another run") from None
        os.ftruncate(self._lock_fd, 0)
        os.pwrite(self._lock_fd, f"{os.getpid()}\n".encode(), 0)
        if force:
            for name in OUTPUTS:
                target = path / name
                if target.is_dir() and not target.is_symlink():
                    shutil.rmtree(target, ignore_errors=True)
                elif target.exists() or target.is_symlink():
                    target.unlink()
            for tmp in path.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)
        self.head = {"system": system, "status": "running", "pid": os.getpid(),
                     "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                     "config": config, "start_time": start_time, "stop_time": stop_time, "step": step}
        write_summary(path, self.head)
        self.summary_fd = os.open(path / SUMMARY, os.O_RDWR)

    def crash_head(self) -> bytes:
        """The crash report's head: the summary so far with status ``crashed``, without its closing brace."""
        text = json.dumps({**self.head, "status": "crashed"}, default=str)
        return text[:-1].encode()

    def write_summary(self, summary: dict) -> None:
        data = (json.dumps(summary, indent=2, sort_keys=False, default=str) + "\n").encode()
        try:
            write_atomic(self.path / SUMMARY, data)
        except OSError:  # the folder cannot take a new file: rewrite the one opened at the start
            os.ftruncate(self.summary_fd, 0)
            os.pwrite(self.summary_fd, data, 0)
            os.fsync(self.summary_fd)

    def release(self) -> None:
        if self.summary_fd is not None:
            os.close(self.summary_fd)
            self.summary_fd = None
        if self._lock_fd is not None:
            try:
                (self.path / LOCK).unlink()
            except OSError:
                pass
            os.close(self._lock_fd)
            self._lock_fd = None
