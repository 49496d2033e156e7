"""Parameter sweeps on Ray: ``cosot sweep CONFIG --param comp.p=...`` and ``sweep(config, params, ...)``.

**Variants.** A grid parameter takes a list of values (``comp.p=v1,v2,...``) or ``start:stop:n`` (n values,
ends included); a sampled one a distribution, ``uniform:low:high`` or ``normal:mean:std``, drawn ``samples``
times from one ``numpy.random.default_rng(seed)`` (each parameter's column in the order given, so a seed
gives the same variants on every machine). The variants are every sample (one if nothing is sampled) with
every point of the grid (the product of the grid lists, the last parameter varying fastest), numbered from
0 in that order. A name is ``component.parameter`` or ``component.parameter[i]`` (one element, 1-based), as
in ``--set``; the options of `cosot run` (``set``, ``stop_time``, ``step``, ``master``, ``timeout_step``)
apply to every variant, and a variant's values win over ``set``.

**Ray** is the engine. Without ``address`` a local Ray instance is started (``num_cpus`` = ``workers``, no
dashboard) and stopped at the end; with one, the sweep joins that cluster (``ray start --head`` elsewhere;
the config, its FMUs and the output folder must be at the same paths on every node). A Ray session already
open in the calling process is used as it is and left open. One actor per worker (:class:`SweepWorker`,
one CPU each) reads the system once and keeps its FMUs (:class:`KeptFMUs`): the first variant loads them
(extracted folder, binary, instance), every later one builds its plan around the same instances, resets
them (fmi2Reset/fmi3Reset), sets its values and runs. No unpacking, no build check, no instantiation per
variant. A variant whose run ends in ``error`` gets its worker's FMUs freed and loaded afresh for the next
(whatever state the failure left them in); a worker process that dies (an FMU crashed) is replaced. The
driver hands each idle actor the next variant (``ray.wait``), so a slow variant holds up nobody.

**Output** (``out``, default ``runs/<system>-sweep-<date>-<time>``): each variant's run folder,
``variants/NNNN/`` (what `cosot run --out` writes but the reports: traces.parquet, summary.json with the
walking and interaction figures, the config copy, and ``variant.json``, its number and values);
``sweep.parquet``, one row per finished variant: ``variant``, its parameters (one column each, named as
given), ``status`` (a run's status: ``ok``, ``fell``, ``error``, ``timeout``, ...; ``crashed`` when the worker
died), ``error``, ``simulated_time``, ``wall_time`` and ``wall_time_loop`` [s], ``fell_at`` [s], the
walking figures as ``walking.<name>`` and the interaction figures as ``interaction.<name>`` (null where a
run has none), ``run`` (its folder, relative to ``out``), ``worker`` (host:pid), ``fmus_loaded`` (how many FMUs that
variant loaded: 0 when it reused its worker's), ``wall_time_variant`` (its worker's time on it [s]) and
``finished_at`` (when the driver had its row, [s] from the sweep's start); and ``sweep.json``, what was asked and how it went
(``status``: ``complete`` or ``interrupted``). A variant that fails or falls is a row like any other. The
table is rewritten (atomically) at most every second while the sweep runs and at its end; Ctrl-C stops the
sweep, keeps every finished row and stops the Ray instance it started (:class:`SweepInterrupted` carries
the table).
"""

from __future__ import annotations

import io
import itertools
import json
import logging
import math
import os
import shutil
import socket
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from .system import ConfigError, Origin

TABLE = "sweep.parquet"
SPEC = "sweep.json"
VARIANTS = "variants"
SAVE_EVERY = 1.0
"""[s] the least time between two rewrites of sweep.parquet while the sweep runs"""


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: ``table`` holds the finished rows (also in ``out/sweep.parquet``)."""

    def __init__(self, table, folder: Path):
        super().__init__(f"sweep interrupted: {len(table)} finished variants kept in {folder / TABLE}")
        self.table, self.folder = table, folder


# ------------------------------------------------------------------------------------------------ parameters


@dataclass(frozen=True)
class Uniform:
    """A sampled parameter, uniform on [low, high]."""

    low: float
    high: float

    def draw(self, rng, n: int):
        return rng.uniform(self.low, self.high, n)

    def __str__(self) -> str:
        return f"uniform:{self.low:g}:{self.high:g}"


@dataclass(frozen=True)
class Normal:
    """A sampled parameter, normal with ``mean`` and standard deviation ``std``."""

    mean: float
    std: float

    def draw(self, rng, n: int):
        return rng.normal(self.mean, self.std, n)

    def __str__(self) -> str:
        return f"normal:{self.mean:g}:{self.std:g}"


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(Origin("--param"), f"{what}: '{text}' is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(Origin("--param"), f"{what}: {text} is not a finite number")
    return value


def parse_values(name: str, text: str) -> list[float] | Uniform | Normal:
    """One parameter's values as the command line gives them: ``v1,v2,...``, ``start:stop:n``,
    ``uniform:low:high`` or ``normal:mean:std``."""
    what = f"--param {name}={text}"
    text = text.strip()
    head, _, rest = text.partition(":")
    if head.strip().lower() in ("uniform", "normal"):
        parts = rest.split(":")
        if len(parts) != 2:
            raise ConfigError(Origin("--param"), f"{what}: write {head.strip()}:a:b")
        a, b = (_number(p, what) for p in parts)
        if head.strip().lower() == "uniform":
            if not a < b:
                raise ConfigError(Origin("--param"), f"{what}: uniform:low:high needs low < high")
            return Uniform(a, b)
        if not b > 0:
            raise ConfigError(Origin("--param"), f"{what}: normal:mean:std needs std > 0")
        return Normal(a, b)
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ConfigError(Origin("--param"), f"{what}: a range is start:stop:n")
        start, stop = _number(parts[0], what), _number(parts[1], what)
        try:
            n = int(parts[2])
        except ValueError:
            n = 0
        if n < 1 or str(n) != parts[2].strip():
            raise ConfigError(Origin("--param"), f"{what}: n in start:stop:n is a whole number >= 1, got "
                                                 f"'{parts[2]}'")
        if n == 1:
            return [start]
        return [start + (stop - start) * k / (n - 1) for k in range(n)]
    values = [_number(v, what) for v in text.split(",")]
    if not values:
        raise ConfigError(Origin("--param"), f"{what}: no values")
    return values


def parse_param(item: str) -> tuple[str, list[float] | Uniform | Normal]:
    """``--param comp.p=SPEC`` as (name, values)."""
    name, sep, text = item.partition("=")
    name = name.strip()
    if not sep or not name or not text.strip():
        raise ConfigError(Origin("--param"), f"--param {item}: write component.parameter=values "
                                             "(v1,v2,... or start:stop:n, or uniform:low:high or "
                                             "normal:mean:std with --samples)")
    _check_name(name)
    return name, parse_values(name, text)


def _check_name(name: str) -> None:
    comp, dot, var = name.partition(".")
    if not dot or not comp or not var:
        raise ConfigError(Origin("--param"), f"--param {name}: name a component's parameter, component.parameter "
                                             "or component.parameter[i]")


def normalize(params: dict | None) -> dict[str, list[float] | Uniform | Normal]:
    """The API's ``params``: name -> a number, a sequence of numbers, a string as on the command line, or a
    :class:`Uniform`/:class:`Normal`."""
    out: dict[str, list[float] | Uniform | Normal] = {}
    for name, spec in (params or {}).items():
        _check_name(name)
        if isinstance(spec, (Uniform, Normal)):
            out[name] = spec
        elif isinstance(spec, str):
            out[name] = parse_values(name, spec)
        elif isinstance(spec, (int, float)) and not isinstance(spec, bool):
            out[name] = [_number(str(float(spec)), name)]
        else:
            try:
                values = [float(v) for v in spec]
            except (TypeError, ValueError):
                raise ConfigError(Origin("--param"), f"parameter {name}: give numbers, a 'start:stop:n' or "
                                                     f"'uniform:a:b' string, or Uniform/Normal, not {spec!r}") from None
            if not values or not all(math.isfinite(v) for v in values):
                raise ConfigError(Origin("--param"), f"parameter {name}: values must be finite numbers")
            out[name] = values
    return out


def expand(params: dict[str, list[float] | Uniform | Normal], samples: int | None = None,
           seed: int = 0) -> list[dict[str, float]]:
    """The variants: every sample (drawn from ``default_rng(seed)``, one column per sampled parameter in
    order) with every point of the grid (the last grid parameter varying fastest)."""
    import numpy as np

    grid = {k: v for k, v in params.items() if isinstance(v, list)}
    drawn = {k: v for k, v in params.items() if not isinstance(v, list)}
    if drawn and not samples:
        names = ", ".join(drawn)
        raise ConfigError(Origin("--param"), f"{names}: a distribution needs --samples N (how many draws)")
    if samples is not None and not drawn:
        raise ConfigError(Origin("--samples"), "--samples needs a sampled parameter (uniform:low:high or "
                                               "normal:mean:std)")
    if samples is not None and samples < 1:
        raise ConfigError(Origin("--samples"), f"--samples must be >= 1, got {samples}")
    rng = np.random.default_rng(seed)
    columns = {k: [float(x) for x in d.draw(rng, samples)] for k, d in drawn.items()}
    rows = [{k: columns[k][i] for k in drawn} for i in range(samples or 1)]
    points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())]
    order = list(params)
    return [{k: {**row, **point}[k] for k in order} for row in rows for point in points]


# ------------------------------------------------------------------------------------- FMUs kept by a worker


class KeptFMUs:
    """The FMUs one worker loaded, kept for its next runs: per (component, FMU path), the model description,
    the extracted folder and the instance (plan.build_plan takes them, the master resets the instances).

    An instance freed since (its library unloaded with it, FMPy's way) is not handed out again: its component
    is loaded afresh. ``loads`` counts the FMUs loaded."""

    def __init__(self):
        self.entries: dict[tuple[str, str], tuple] = {}
        self.dirs: list[str] = []  # private extractions (an FMU instantiable once per process), ours to remove
        self.loads = 0

    def reuse(self, name: str, path: Path):
        entry = self.entries.get((name, str(path)))
        if entry is None:
            return None
        slave = entry[2]
        if slave.instantiated or slave.component is None:  # alive, or never instantiated yet
            return entry
        del self.entries[(name, str(path))]
        return None

    def add(self, name: str, path: Path, md, unzipdir: str, slave, unzip_dirs: list[str]) -> None:
        self.entries[(name, str(path))] = (md, unzipdir, slave)
        self.loads += 1
        if unzipdir in unzip_dirs:  # the plan would remove it at the end of the run
            unzip_dirs.remove(unzipdir)
            self.dirs.append(unzipdir)

    def close(self) -> None:
        """Free every instance and remove the private extractions."""
        for _, _, slave in self.entries.values():
            try:
                slave.terminate_and_free()
            except Exception:
                pass
        self.entries.clear()
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)
        self.dirs.clear()

    def abandon(self) -> None:
        """Forget the instances without touching them (a run stopped while one may still be in use)."""
        self.entries.clear()


# ------------------------------------------------------------------------------------------------ the worker


def _flat(summary: dict) -> dict:
    """A run's summary figures as table columns."""
    row = {"simulated_time": summary.get("simulated_time"), "wall_time": summary.get("wall_time"),
           "wall_time_loop": summary.get("wall_time_loop")}
    fell = summary.get("fell")
    row["fell_at"] = fell.get("time") if isinstance(fell, dict) else None
    for group in ("walking", "interaction"):
        for key, value in (summary.get(group) or {}).items():
            if value is None or isinstance(value, (bool, int, float, str)):
                row[f"{group}.{key}"] = value
    return row


class SweepWorker:
    """One Ray actor of a sweep: the system read once (with the options every variant shares), its FMUs
    kept from variant to variant."""

    def __init__(self, config: str, overrides: dict, timeout_step: float | None = None):
        from .api import load_system

        self.system = load_system(config).with_overrides(**overrides)
        self.timeout_step = timeout_step
        self.kept = KeptFMUs()
        self.name = f"{socket.gethostname()}:{os.getpid()}"

    def run(self, index: int, values: dict[str, float], folder: str) -> dict:
        """Variant ``index``: ``values`` set, run into ``folder``; its row (without the parameters)."""
        loads = self.kept.loads
        t0 = time.perf_counter()
        row: dict = {}
        ran = False
        try:
            result = self.system.run(folder, set=values, reports="none", kept=self.kept,
                                     timeout_step=self.timeout_step)
            ran = True
            status, error = result.status, result.error
            row.update(_flat(result.summary))
        except ConfigError as exc:  # refused before it ran (a value out of its range): the FMUs are untouched
            status, error = "error", exc
        except Exception as exc:  # noqa: BLE001 - every variant is a row
            status, error, ran = "error", f"{type(exc).__name__}: {exc}", True
        if ran and status == "error":  # whatever the failure left behind: fresh FMUs for the next variant
            self.kept.close()
        elif status not in ("ok", "fell", "error"):  # stopped (timeout): an FMU may still be busy
            self.kept.abandon()
        if Path(folder).is_dir():
            (Path(folder) / "variant.json").write_text(json.dumps({"variant": index, "parameters": values},
                                                                  indent=2) + "\n")
        row.update(status=status, error=None if error is None else str(error), worker=self.name,
                   fmus_loaded=self.kept.loads - loads, wall_time_variant=time.perf_counter() - t0)
        return row

    def close(self) -> None:
        self.kept.close()


# ------------------------------------------------------------------------------------------------ the driver


def _check_names(loaded, names: list[str], first: dict[str, float]) -> None:
    """Every parameter name against the system's FMUs (components, parameters, elements), before any
    variant runs: the errors name the --param, with the closest names."""
    import difflib

    from .api import build_root
    from .plan import build_plan, remove_dirs

    known = [c.name for c in loaded.system.components]
    for name in names:
        comp = name.partition(".")[0]
        if comp not in known:
            close = difflib.get_close_matches(comp, known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f" (components: {', '.join(known)})"
            raise ConfigError(Origin(f"--param {name}"), f"no component named '{comp}'{hint}")
    system = loaded.with_overrides(set=first).system
    for name in names:
        comp, _, var = name.partition(".")
        system.component(comp).parameter_origins[var] = Origin(f"--param {name}")
    plan = build_plan(system, build_root(), loaded.command_parsers)
    remove_dirs(plan.unzip_dirs)


def _table(rows: dict[int, dict], names: list[str]):
    """The finished rows in variant order as a pyarrow Table (the union of their columns)."""
    import pyarrow as pa

    ordered = [rows[k] for k in sorted(rows)]
    columns = ["variant", *names, "status", "error"]
    for r in ordered:
        columns += [c for c in r if c not in columns]
    tail = ["run", "worker", "fmus_loaded", "wall_time_variant", "finished_at"]
    columns = [c for c in columns if c not in tail] + tail
    data = {}
    for c in columns:
        values = [r.get(c) for r in ordered]
        if c in names:
            data[c] = pa.array(values, type=pa.float64())
        elif c == "variant":
            data[c] = pa.array(values, type=pa.int64())
        elif c in ("status", "error", "run", "worker"):
            data[c] = pa.array(values, type=pa.string())
        else:
            data[c] = pa.array(values)
    return pa.table(data)


def _write_table(folder: Path, table) -> None:
    import pyarrow.parquet as pq

    from .recorder import write_atomic

    buf = io.BytesIO()
    pq.write_table(table, buf)
    write_atomic(folder / TABLE, buf.getvalue())


class _Bar:
    """tqdm counting variants, on a terminal (or on the stream given)."""

    def __init__(self, total: int, progress, name: str):
        stream = progress if hasattr(progress, "write") else sys.stderr
        self.bar = None
        if progress and (stream is not sys.stderr or sys.stderr.isatty()):
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=stream, unit="variant", desc=name, dynamic_ncols=True,
                            mininterval=0.2, leave=True, ascii=stream is not sys.stderr)

    def update(self, counts: dict) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in sorted(counts.items())), refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _prepare_out(out: Path | None, name: str, force: bool) -> Path:
    from .api import default_run_folder
    from .limits import out_folder_problem

    folder = Path(out) if out is not None else default_run_folder(f"{name}-sweep")
    problem = out_folder_problem(folder)
    if problem:
        raise ConfigError(Origin("command line"), f"sweep folder {folder} {problem}")
    if folder.is_dir() and any(folder.iterdir()):
        if not force:
            raise ConfigError(Origin("command line"), f"sweep folder {folder} is not empty (force=True or "
                                                      "--force replaces its sweep)")
        shutil.rmtree(folder / VARIANTS, ignore_errors=True)
        for f in (TABLE, SPEC):
            (folder / f).unlink(missing_ok=True)
    (folder / VARIANTS).mkdir(parents=True, exist_ok=True)
    return folder


def _ray_env() -> dict:
    """The cosot settings of this process (build and cache folders, loops, caches) for the workers."""
    return {k: v for k, v in os.environ.items() if k.startswith("COSOT_")}


def sweep(config: str | Path, params: dict | None = None, *, samples: int | None = None, seed: int = 0,
          variants: list[dict[str, float]] | None = None, workers: int | None = None, address: str | None = None,
          out: str | Path | None = None, set: dict | None = None, stop_time: float | None = None,
          step: float | None = None, master: str | None = None, timeout_step: float | None = None,
          force: bool = False, progress=True, log=None):
    """Run the variants of ``config`` on Ray; the table (``sweep.parquet``) as a pandas DataFrame.

    ``params``: name -> values (see the module's docstring; a string as on the command line, a list of
    numbers, :class:`Uniform` or :class:`Normal`), expanded with ``samples`` and ``seed``; or ``variants``,
    an explicit list of {name: value}. ``workers``: Ray actors (default: this machine's CPUs, or the
    cluster's); ``address``: an existing Ray cluster. ``set``, ``stop_time``, ``step``, ``master``,
    ``timeout_step``: as for `cosot run`, for every variant. ``progress``: a bar counting variants on a
    terminal (or a stream to write it to). ``log``: a function for the lines the CLI prints (None: quiet).
    Ctrl-C raises :class:`SweepInterrupted` once the finished rows are written.
    """
    table = run_sweep(config, params, samples=samples, seed=seed, variants=variants, workers=workers,
                      address=address, out=out, set=set, stop_time=stop_time, step=step, master=master,
                      timeout_step=timeout_step, force=force, progress=progress, log=log)
    return table.to_pandas()


def run_sweep(config, params=None, *, samples=None, seed=0, variants=None, workers=None, address=None, out=None,
              set=None, stop_time=None, step=None, master=None, timeout_step=None, force=False, progress=True,
              log=None, command_line: list[str] | None = None):
    """:func:`sweep`, returning the pyarrow Table (what the CLI calls)."""
    from .api import load_system

    config = Path(config).resolve()
    overrides = {k: v for k, v in (("stop_time", stop_time), ("step", step), ("master", master),
                                   ("set", set)) if v is not None}
    loaded = load_system(config).with_overrides(**overrides)
    if variants is not None:
        if params:
            raise ConfigError(Origin("sweep"), "give params or variants, not both")
        rows = [{k: float(v) for k, v in dict(row).items()} for row in variants]
        names = list(dict.fromkeys(k for row in rows for k in row))
        for name in names:
            _check_name(name)
        spec = {"variants": len(rows)}
    else:
        specs = normalize(params)
        if not specs:
            raise ConfigError(Origin("--param"), "a sweep needs at least one --param")
        rows = expand(specs, samples, seed)
        names = list(specs)
        spec = {name: v if isinstance(v, list) else str(v) for name, v in specs.items()}
    if not rows:
        raise ConfigError(Origin("sweep"), "no variants to run")
    if workers is not None and workers < 1:
        raise ConfigError(Origin("--workers"), f"--workers must be >= 1, got {workers}")
    first: dict[str, float] = {}
    for row in rows:  # each name with a value it takes (the first)
        first.update({k: v for k, v in row.items() if k not in first})
    _check_names(loaded, names, first)
    folder = _prepare_out(out, loaded.name, force).resolve()
    width = max(4, len(str(len(rows) - 1)))

    import ray

    t_start = time.perf_counter()
    started = False
    if not ray.is_initialized():
        quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
        if address:
            ray.init(address=address, **quiet)
        else:
            ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, **quiet)
        started = True
    cpus = int(ray.cluster_resources().get("CPU", 0)) or 1  # one CPU per actor: no more actors than CPUs
    n_workers = min(workers or cpus, cpus, len(rows))
    options = {"num_cpus": 1}
    env = _ray_env()
    if env:
        options["runtime_env"] = {"env_vars": env}
    remote = ray.remote(SweepWorker).options(**options)
    worker_overrides = dict(overrides)

    def spawn():
        return remote.remote(str(config), worker_overrides, timeout_step)

    actors: list = []
    done: dict[int, dict] = {}
    counts: dict[str, int] = {}
    status = "complete"
    bar = _Bar(len(rows), progress, loaded.name)
    last_save = time.perf_counter()
    try:
        actors = [spawn() for _ in range(n_workers)]
        queue = deque(range(len(rows)))
        pending: dict = {}

        def submit(a: int) -> None:
            k = queue.popleft()
            run = f"{VARIANTS}/{k:0{width}d}"
            pending[actors[a].run.remote(k, rows[k], str(folder / run))] = (a, k, run)

        for a in range(len(actors)):
            if queue:
                submit(a)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                a, k, run = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayActorError as exc:  # the worker process died (an FMU crashed)
                    row = _crashed(folder / run, exc)
                    try:
                        ray.kill(actors[a])
                    except Exception:
                        pass
                    actors[a] = spawn()
                except ray.exceptions.RayTaskError as exc:
                    row = {"status": "error", "error": str(exc).strip().splitlines()[-1]}
                row.update(variant=k, run=run, finished_at=time.perf_counter() - t_start, **rows[k])
                done[k] = row
                counts[row["status"]] = counts.get(row["status"], 0) + 1
                bar.update(counts)
                if queue:
                    submit(a)
            if time.perf_counter() - last_save >= SAVE_EVERY and done:
                _write_table(folder, _table(done, names))
                last_save = time.perf_counter()
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        bar.close()
        for actor in actors:
            try:
                ray.kill(actor)
            except Exception:
                pass
        table = _table(done, names)
        _write_table(folder, table)
        wall = time.perf_counter() - t_start
        (folder / SPEC).write_text(json.dumps({
            "config": str(config), "system": loaded.name, "status": status, "command_line": command_line,
            "parameters": spec, "samples": samples, "seed": seed, "set": set, "stop_time": stop_time,
            "step": step, "master": master, "timeout_step": timeout_step, "variants": len(rows),
            "finished": len(done), "counts": counts, "workers": n_workers, "address": address,
            "ray": ray.__version__, "wall_time": wall,
            "variants_per_second": len(done) / wall if wall > 0 else None}, indent=2, default=str) + "\n")
        if started:
            ray.shutdown()
    if log is not None:
        log(f"{loaded.name}: {len(done)}/{len(rows)} variants in {wall:.1f} s on {n_workers} workers "
            f"({', '.join(f'{k} {v}' for k, v in sorted(counts.items()))})")
        log(f"table: {folder / TABLE}")
    if status == "interrupted":
        raise SweepInterrupted(table.to_pandas() if _has_pandas() else table, folder)
    return table


def _has_pandas() -> bool:
    try:
        import pandas  # noqa: F401
    except ImportError:
        return False
    return True


def _crashed(folder: Path, exc: Exception) -> dict:
    """The row of a variant whose worker died: what stepper.c's crash report wrote, if it got that far."""
    row = {"status": "crashed", "error": f"the worker died: {type(exc).__name__}"}
    try:
        summary = json.loads((folder / "summary.json").read_text())
        message = (summary.get("error") or {}).get("message")
        if message:
            row["error"] = message
    except (OSError, ValueError):
        pass
    return row
