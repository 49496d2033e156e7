"""The Python API: ``load_system(path).run(...) -> RunResult`` with the traces as numpy arrays."""

from __future__ import annotations

import datetime
import math
import os
import platform
import shutil
import sys
from pathlib import Path

from .limits import check_timing, out_folder_problem, run_name
from .master import Master, RunResult
from .plan import build_plan, remove_dirs
from .recorder import RunFolder
from .system import ConfigError, Origin, System


_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal"}


def build_root() -> Path:
    """Where cosot's own FMUs are found by entity name: fmus/build (or $COSOT_BUILD_DIR)."""
    env = os.environ.get("COSOT_BUILD_DIR")
    return Path(env) if env else Path(__file__).resolve().parent.parent / "fmus" / "build"


def read_system(path: str | Path) -> System:
    path = Path(path)
    if path.suffix.lower() in (".ssp", ".ssd"):
        from .ssp import read_ssp

        return read_ssp(path)
    if path.suffix.lower() != ".toml":
        raise ConfigError(Origin(str(path)), "a system is a .toml graph file or an .ssp/.ssd file")
    from .toml_config import load_toml

    return load_toml(path)


class LoadedSystem:
    """A system read from a graph file, ready to run (FMUs are loaded at each run).

    ``command_parsers`` maps an FMU's model name to a function turning its
    ``parsecmd`` string into parameter values; the orchestrator knows no
    entity, so they come from the caller (the CLI passes cosot's own).
    """

    def __init__(self, system: System, command_parsers: dict | None = None):
        self.system = system
        self.command_parsers = dict(command_parsers or {})

    @property
    def name(self) -> str:
        return self.system.name

    def with_overrides(self, *, stop_time: float | None = None, step: float | None = None,
                       master: str | None = None, set: dict[str, object] | None = None) -> "LoadedSystem":
        s = self.system.copy()
        origin = Origin("command line")
        if stop_time is not None:
            if not math.isfinite(stop_time):
                raise ConfigError(origin, f"--stop-time must be a finite number, got {stop_time}")
            if stop_time <= s.start_time:
                raise ConfigError(origin, f"--stop-time {stop_time} must be after the start time {s.start_time}")
            s.stop_time = stop_time
        if step is not None:
            if not math.isfinite(step) or step <= 0:
                raise ConfigError(origin, f"--step must be > 0, got {step}")
            s.step = step
        if master is not None:
            s.master = master
        if stop_time is not None or step is not None:
            check_timing(s.start_time, s.stop_time, s.step, origin,
                         ("the start time", "--stop-time" if stop_time is not None else "the stop time",
                          "--step" if step is not None else "step"))
        for key, value in (set or {}).items():
            comp, _, var = key.partition(".")
            if not var:
                raise ConfigError(origin, f"--set {key}: write component.parameter=value")
            try:
                s.component(comp).parameters[var] = value
            except KeyError:
                import difflib

                close = difflib.get_close_matches(comp, [c.name for c in s.components], n=1)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                raise ConfigError(origin, f"--set {key}: no component named '{comp}'{hint}") from None
        return LoadedSystem(s, self.command_parsers)

    def run(self, out: str | Path | None = None, *, progress: bool = False, init_cache: bool | None = None,
            reports: str = "wait", force: bool = False, timeout_step: float | None = None,
            log_fmu: bool = False, kept=None, **overrides) -> RunResult:
        """Run; with ``out`` a run folder is written (traces, config copy, summary.json, .rrd).

        ``init_cache``: restore expensive initializations (the plant's settling) made before with the same
        values from the initialization-state cache (orchestrator/init_cache.py); None: on unless the
        environment has ``COSOT_INIT_CACHE=0``. ``summary["init_cache"]`` says, per cached component,
        whether it was a "hit" or a "miss".

        ``log_fmu``: the FMUs are instantiated with debug logging on; every message of every FMU, named by its
        component, is in ``result.fmu_log`` (and ``fmu.log`` in the run folder).

        ``kept``: FMUs loaded once and reused from run to run (orchestrator/sweep.py's KeptFMUs, what a sweep's
        worker holds): the plan takes the components' FMUs from it (no extraction, no loading), and the
        instances stay alive at the end of the run, to be reset at the next.

        ``reports``: with ``out``, what follows the run (orchestrator/postrun.py, the same steps as `cosot
        run`): the walking figures into summary.json, graph.dot, then recording.rrd, scene.rrd, report.html
        and figures/ from a separate process, waited for ("wait"), not waited for ("background"; done when
        ``reports.json`` exists) or not started ("none"); ``result.reports`` is (that process, its files).
        """
        system = self.with_overrides(**overrides).system if overrides else self.system
        if out is not None and out_folder_problem(Path(out)):
            raise ConfigError(Origin("command line"), f"run folder {out} {out_folder_problem(Path(out))}")
        planned = system.copy()
        rerun, planned.record.rerun = planned.record.rerun, False  # recording.rrd: from the traces, after the run
        plan = build_plan(planned, build_root(), self.command_parsers, kept)
        try:
            master = Master(plan)
        except BaseException:  # a condition or a loop refused: nothing extracted stays behind
            remove_dirs(plan.unzip_dirs)
            raise
        master.init_cache = init_cache
        master.log_fmu = log_fmu
        master.keep_instances = kept is not None
        folder = Path(out) if out is not None else None
        run_folder = None  # a non-empty folder refused unless force, run.lock, summary.json "running" (recorder.py)
        if folder is not None:
            try:
                run_folder = RunFolder(folder, force=force, system=system.name, config=str(system.source),
                                       start_time=system.start_time, stop_time=system.stop_time, step=system.step)
            except BaseException:
                remove_dirs(plan.unzip_dirs)
                raise
            master.crash_report = (run_folder.summary_fd, run_folder.crash_head())
        try:
            if folder is not None:
                shutil.copy2(system.source, folder / system.source.name)
                _copy_includes(system, folder)
            result = master.run(folder, progress=progress, timeout_step=timeout_step)
            result.summary["versions"] = _versions()
            result.summary["config"] = str(system.source)
            result.summary["init_cache"] = getattr(master, "init_cache_outcome", {})
            if log_fmu:
                result.fmu_log = [f"{u.name}: {_STATUS.get(status, status)}: {message}"
                                  for u in plan.units for status, message in u.slave.log]
                if folder is not None:
                    (folder / "fmu.log").write_text("".join(line + "\n" for line in result.fmu_log))
            if run_folder is not None:
                run_folder.write_summary(result.summary)
        finally:
            if run_folder is not None:
                run_folder.release()
        # what follows the run: not after a signal (the user wants out) nor into an unwritable folder
        if folder is not None and result.status not in ("interrupted", "terminated") and \
                os.access(folder, os.W_OK | os.X_OK):
            from .postrun import finish_run_folder

            result.reports = finish_run_folder(folder, result, plan, rerun=rerun, mode=reports)
        return result


def load_system(path: str | Path, command_parsers: dict | None = None) -> LoadedSystem:
    """The system of a graph file (.toml) or SSP package; ``command_parsers`` (model name -> parser of its
    ``parsecmd`` strings) default to those of cosot's entities (fmus/entities.py)."""
    if command_parsers is None:
        from ..fmus.entities import COMMAND_PARSERS

        command_parsers = COMMAND_PARSERS
    return LoadedSystem(read_system(path), command_parsers)


def default_run_folder(system_name: str) -> Path:
    """runs/<system>-<date>-<time>, with -2, -3, ... when a run of the same second has that folder already
    (a run refuses a folder that is not empty)."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{run_name(system_name)}-{stamp}"
    folder, k = base, 1
    while folder.exists():
        k += 1
        folder = base.with_name(f"{base.name}-{k}")
    return folder


_DISTRIBUTIONS = {"cosot": "cosot", "fmpy": "fmpy", "numpy": "numpy", "pyarrow": "pyarrow", "rerun-sdk": "rerun"}
"""distribution -> its module, whose ``__version__`` is read when it is imported already"""


def _versions() -> dict[str, str]:
    """The versions that go into summary.json: from the imported modules, else from the installed
    distributions' metadata folder names (importlib.metadata alone costs 25 ms to import)."""
    out = {"python": platform.python_version(), "machine": platform.machine()}
    for dist, module in _DISTRIBUTIONS.items():
        version = getattr(sys.modules.get(module), "__version__", None) or _installed_version(dist)
        if version:
            out[dist] = str(version)
    return out


def _installed_version(dist: str) -> str | None:
    prefix = dist.replace("-", "_").lower() + "-"
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for name in names:
            if name.lower().startswith(prefix) and name.endswith(".dist-info"):
                return name[len(prefix): -len(".dist-info")]
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _copy_includes(system: System, folder: Path) -> None:
    """The parameter files the graph file includes, beside its copy at the same relative paths (so the copy runs
    as it is); a file outside the graph file's folder goes under ``included/``."""
    base = system.source.parent.resolve()
    for path in system.includes:
        try:
            rel = path.resolve().relative_to(base)
        except ValueError:
            rel = Path("included") / path.name
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, folder / rel)
