"""The `cosot` command: the one place that ties building, checking and running together.

Commands import what they need when they run, so `cosot --help` stays quick.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _cmd_build(args: argparse.Namespace) -> int:
    """Each entity's stamp is checked first (fmus/stamp.py): a no-op build imports neither the
    registry nor casadi and calls no factory."""
    from ..fmus.build import BuildError
    from ..fmus.stamp import build_entity, entity_names

    known = entity_names(args.out)
    names = args.names or known
    unknown = [n for n in names if n not in known]
    if unknown:
        import difflib

        close = [c for n in unknown for c in difflib.get_close_matches(n, known, n=1)]
        hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        print(f"cosot build: unknown entity {', '.join(unknown)}{hint} (known: {', '.join(known)})", file=sys.stderr)
        return 2
    for name in names:
        try:
            result = build_entity(name, root=args.out, force=args.force, log=print)
        except BuildError as exc:
            print(f"cosot build: {exc}", file=sys.stderr)
            return 1
        if result.rebuilt:
            print(f"  {result.fmi2}\n  {result.fmi3}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from .check import check_fmu_isolated, report
    from .limits import file_kind_problem

    status = 0
    for path in args.fmus:
        problem = file_kind_problem(Path(path))
        if problem:
            print(f"cosot check: {path}: {problem}", file=sys.stderr)
            status = 2
            continue
        ok, text = report(path, check_fmu_isolated(path))  # a crashing or hanging FMU: its verdict, then the next
        print(text)
        status = status or (0 if ok else 1)
    return status


def _overrides(items: list[str] | None, command: str, form: str, prefix: str = "") -> dict | None:
    """The ``--set KEY=VALUE`` options as {prefix + KEY: value}; None (the error printed) for a bad one."""
    overrides = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            print(f"{command}: --set {item}: write {form}=value", file=sys.stderr)
            return None
        try:
            overrides[prefix + key.strip()] = _parse_value(value.strip())
        except ValueError as exc:
            print(f"{command}: --set {key.strip()}: {exc}", file=sys.stderr)
            return None
    return overrides


def _parse_value(text: str):
    import json

    if len(text) > 1_000_000:
        raise ValueError(f"--set value of {len(text)} characters is too long")
    try:
        value = json.loads(text)
    except (ValueError, RecursionError):
        raise ValueError(f"--set value '{text[:40]}' is not a number or a [list] of numbers") from None
    if isinstance(value, list) and any(isinstance(v, list) for v in value):
        raise ValueError(f"--set value '{text[:40]}' is a nested list; give a number or a [list] of numbers")
    if not isinstance(value, (int, float, list)) or isinstance(value, bool):
        raise ValueError(f"--set value '{text[:40]}' is not a number or a [list] of numbers")
    return value


def _build_entities(system) -> None:
    """Components named after cosot entities are (re)built first; by their stamps, a no-op when up to date."""
    from ..fmus import entities
    from ..fmus.stamp import build_entity

    for comp in system.components:
        if comp.fmu in entities.ENTITIES and not comp.fmu.endswith(".fmu"):
            build_entity(comp.fmu)


def _cmd_run(args: argparse.Namespace) -> int:
    """Run; then the walking figures from the traces in memory. The rerun recording and the 3D scene
    are written by a detached process (reports/background.py) so that the command returns as soon as
    the traces and summary.json are (``--wait`` waits for them): the run itself imports no rerun."""
    from .api import default_run_folder, load_system
    from .system import ConfigError

    overrides = _overrides(args.set, "cosot run", "component.parameter")
    if overrides is None:
        return 2
    try:
        system = load_system(args.config).with_overrides(stop_time=args.stop_time, step=args.step,
                                                         master=args.master, set=overrides)
        if not args.no_build:
            _build_entities(system.system)
        out = Path(args.out) if args.out else default_run_folder(system.name)
        # the post-run steps (orchestrator/postrun.py): walking figures, then recording.rrd, scene.rrd and
        # report.html from a detached process
        result = system.run(out, progress=not args.quiet, reports="wait" if args.wait else "background",
                            force=args.force, timeout_step=args.timeout_step, log_fmu=args.log_fmu)
    except ConfigError as exc:
        print(f"cosot run: {exc}", file=sys.stderr)
        return 2
    for line in result.fmu_log:
        print(line, file=sys.stderr)
    if args.quiet:
        if result.error is not None:
            print(f"cosot run: {result.error}", file=sys.stderr)
            return EXIT_STATUS.get(result.status, 1)
        return EXIT_STATUS.get(result.status, 0)
    s = result.summary
    print(f"{s['system']}: {s['status']} at t = {s['simulated_time'] + s['start_time']:.6g} s, "
          f"{s['simulated_time']:.6g} s simulated in {s['wall_time']:.3f} s "
          f"(real-time factor {s['real_time_factor']:.1f}), master {s['wall_time_master']:.3f} s")
    for name, wall in s["wall_time_per_component"].items():
        print(f"  {name:<16} {wall:.3f} s")
    if s.get("fell"):
        print(f"  FELL: '{s['fell']['component']}' fell at t = {s['fell']['time']:.3f} s")
    walking = result.summary.get("walking")
    if walking is not None:
        taken = walking.get("steps_taken")
        steps = (f"{taken} steps taken ({walking.get('steps_planned')} planned)" if taken is not None else
                 f"{walking.get('steps_planned')} steps planned (no contacts recorded)")
        print(f"  walking: {steps}, fell: {walking['fell']}, ZMP RMS error "
              f"x {1e3 * walking['zmp_rms_x']:.1f} mm, y {1e3 * walking['zmp_rms_y']:.1f} mm, worst footprint "
              f"{1e3 * walking['worst_footprint_error']:.1f} mm / {walking['worst_footprint_yaw_error']:.3f} rad")
        for m in walking.get("modifications", [])[:8]:
            print(f"  footprint modification at t = {m['time']:.3f} s: {m['status']}, time shift "
                  f"{m['time_shift']:+.3f} s")
        if len(walking.get("modifications", [])) > 8:
            print(f"  ... {len(walking['modifications']) - 8} more footprint modifications (summary.json)")
        if walking.get("zmp_margin_min") is not None:
            margin = 1e3 * walking["zmp_margin_min"]
            print(f"  ZMP margin in the support polygon: at least {margin:+.2f} mm "
                  f"({'inside' if margin > 0 else 'on an edge or outside'}; over {walking['zmp_margin_window']})")
    led = result.summary.get("led_walk")
    if led is not None:
        print(f"  led walk ({led['led_hand']} hand): wrist force peak {led['wrist_force_peak']:.1f} N, RMS "
              f"{led['wrist_force_rms']:.1f} N; hand error RMS {1e3 * led['hand_error_rms']:.1f} mm; the base ends "
              f"{led['base_offset_error']:.3f} m / {led['base_yaw_offset_error']:.3f} rad from its offset to the "
              f"hand; steps decided {led.get('steps_decided', 0)} (accepted {led.get('steps_accepted', 0)}, "
              f"refused {led.get('steps_refused', 0)}, on the spot {led.get('steps_on_the_spot', 0)})")
    print(f"run folder: {out}")
    process, paths = getattr(result, "reports", (None, []))
    if process is not None:
        from ..reports.background import MARKER

        rrd = " ".join(str(p) for p in paths if p.suffix == ".rrd")
        when = "" if args.wait else f" (written in the background, done when {out / MARKER} exists)"
        print(f"report: {out / 'report.html'}{when}")
        if rrd:
            print(f"rerun recording: {rrd}  (open with: rerun {rrd})")
    if result.error is not None:
        print(f"cosot run: {result.error}", file=sys.stderr)
        return EXIT_STATUS.get(result.status, 1)
    return EXIT_STATUS.get(result.status, 0)


EXIT_STATUS = {"ok": 0, "error": 1, "fell": 3, "timeout": 124, "interrupted": 130, "terminated": 143}
"""`cosot run`'s exit status per run status (README, "Run folders"); 2 is a refused config or run folder"""


def _seconds(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"'{text}' is not a positive number of seconds")
    return value


def _cmd_graph(args: argparse.Namespace) -> int:
    import shutil
    import subprocess

    from .api import build_root, read_system
    from .graph import to_dot
    from .plan import build_plan, remove_dirs
    from .system import ConfigError

    fmt = args.format or (Path(args.output).suffix.lstrip(".").lower() if args.output else "dot")
    if fmt == "gv":
        fmt = "dot"
    if fmt not in ("dot", "svg", "png"):
        print(f"cosot graph: unknown format '{fmt}' (dot, svg or png)", file=sys.stderr)
        return 2
    if fmt == "png" and not args.output:
        print("cosot graph: a PNG needs -o FILE", file=sys.stderr)
        return 2
    try:
        from ..fmus.entities import COMMAND_PARSERS  # a pg's parsecmd is read to build its plan

        plan = build_plan(read_system(args.config), build_root(), COMMAND_PARSERS)
    except ConfigError as exc:
        print(f"cosot graph: {exc}", file=sys.stderr)
        return 2
    try:
        dot = to_dot(plan)
    finally:
        remove_dirs(plan.unzip_dirs)
    if fmt == "dot":
        data = dot.encode()
    else:
        exe = shutil.which("dot")
        if exe is None:
            print("cosot graph: Graphviz's `dot` is not installed (apt-get install graphviz); "
                  "--format dot writes the text", file=sys.stderr)
            return 2
        done = subprocess.run([exe, f"-T{fmt}"], input=dot.encode(), capture_output=True)
        if done.returncode:
            print(f"cosot graph: dot failed: {done.stderr.decode(errors='replace').strip()}", file=sys.stderr)
            return 1
        data = done.stdout
    if args.output:
        Path(args.output).write_bytes(data)
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(data.decode())
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    """One FMU alone, its inputs at their start values (or --set): what `fmpy simulate` does, through cosot's
    master; the outputs to a CSV file and a plot."""
    import math

    from .api import LoadedSystem
    from .fmu import FMUError, load_model
    from .system import Component, ConfigError, Origin, System
    from .values import format_value

    path = Path(args.fmu)
    try:
        md, unzipdir, owned = load_model(path, private=True)
    except FMUError as exc:
        print(f"cosot simulate: {exc}", file=sys.stderr)
        return 2
    if owned:
        import shutil

        shutil.rmtree(unzipdir, ignore_errors=True)
    exp = md.defaultExperiment
    step = args.step or (float(exp.stepSize) if exp is not None and exp.stepSize else None) or 0.01
    stop = args.stop_time if args.stop_time is not None else \
        (float(exp.stopTime) if exp is not None and exp.stopTime else 1.0)
    origin = Origin("command line")
    comp = Component(name=md.coSimulation.modelIdentifier, fmu=str(path.resolve()), origin=origin)
    system = System(name=comp.name, source=path.resolve(), components=[comp], connections=[], stop_time=stop,
                    step=step, settings_origin=origin)
    system.record.rerun = False
    overrides = _overrides(args.set, "cosot simulate", "name", prefix=f"{comp.name}.")
    if overrides is None:
        return 2
    try:
        result = LoadedSystem(system, {}).run(progress=not math.isinf(stop), set=overrides)
    except ConfigError as exc:
        print(f"cosot simulate: {exc}", file=sys.stderr)
        return 2
    outputs = [n for n in result.traces if n.split(".", 1)[1].split("[")[0] in
               {v.name.split("[")[0] for v in md.modelVariables if v.causality == "output"}]
    print(f"{comp.name}: {result.status} at t = {result.time[-1]:.6g} s ({len(result.time)} rows)")
    for name in outputs[:20]:
        last = result[name][-1].item()  # of the output's type: an integer, a Boolean as true/false
        print(f"  {name} = {last:.9g}" if isinstance(last, float) else f"  {name} = {format_value(last)}")
    if len(outputs) > 20:
        print(f"  ... {len(outputs) - 20} more")
    if args.output_file:
        import csv

        with open(args.output_file, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["time", *outputs])
            for k, t in enumerate(result.time):
                w.writerow([repr(float(t)), *(_csv_value(result[n][k].item()) for n in outputs)])
        print(f"wrote {args.output_file}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ports: dict[str, list[str]] = {}
        for name in outputs:
            ports.setdefault(name.split("[")[0], []).append(name)
        shown = list(ports.items())[:8]
        fig, axes = plt.subplots(len(shown), 1, sharex=True, figsize=(8, 1.8 * len(shown) + 0.6), squeeze=False)
        for ax, (port, names) in zip(axes[:, 0], shown):
            for name in names:
                ax.plot(result.time, result[name], label=name.split(".", 1)[1])
            ax.set_ylabel(port.split(".", 1)[1])
            if len(names) > 1:
                ax.legend(fontsize="x-small", ncol=4)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("time [s]")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"wrote {args.plot}")
    if result.error is not None:
        print(f"cosot simulate: {result.error}", file=sys.stderr)
        return 1
    return 0


def _csv_value(value) -> str:
    """A recorded value in `cosot simulate`'s CSV: a float round-trips (repr), an integer exactly, a Boolean 1/0."""
    return repr(value) if isinstance(value, float) else str(int(value))


def _cmd_info(args: argparse.Namespace) -> int:
    from .fmu import FMUError, load_model, read_ports
    from .values import format_value

    try:
        md, unzipdir, owned = load_model(Path(args.fmu), private=True)  # an FMU looked at, not run: no cache
    except FMUError as exc:
        print(f"cosot info: {exc}", file=sys.stderr)
        return 2
    if owned:
        import shutil

        shutil.rmtree(unzipdir, ignore_errors=True)
    print(f"{md.modelName}: FMI {md.fmiVersion} co-simulation, generated by {md.generationTool or '?'}")
    if md.description:
        print(f"  {md.description}")
    exp = md.defaultExperiment
    if exp is not None:
        print(f"  default experiment: start {exp.startTime}, stop {exp.stopTime}, step {exp.stepSize}")
    ports = read_ports(md)
    for causality in ("input", "output", "parameter"):
        group = [p for p in ports.values() if p.causality == causality]
        if not group:
            continue
        print(f"  {causality}s:")
        for p in group:
            size = f"[{p.size}]" if p.size > 1 else ""
            start = "" if causality == "output" or p.start[0] is None else f" = {format_value(p.start[0])}" + \
                ("..." if p.size > 1 else "")
            kind = "" if p.kind.code == 0 else f"{p.type}, "  # a port not of Float64 says its type
            print(f"    {p.name}{size} ({kind}{p.unit or '-'}){start}  {p.description}")
    return 0


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    """The system as an .ssp; warns about what other SSP runners will not do (events, FMI 3.0)."""
    from ..fmus.entities import COMMAND_PARSERS  # a pg's parsecmd is written as its parameter values
    from .api import build_root, read_system
    from .plan import resolve_fmu
    from .ssp import write_ssp
    from .system import ConfigError

    try:
        system = read_system(args.config)
        if args.fmi is not None:
            for comp in system.components:
                if not (comp.fmu.endswith(".fmu") or "/" in comp.fmu):
                    comp.fmi = args.fmi
        if not args.no_build:
            _build_entities(system)
        out = write_ssp(system, Path(args.output), fmi=args.fmi, command_parsers=COMMAND_PARSERS)
    except ConfigError as exc:
        print(f"cosot export-ssp: {exc}", file=sys.stderr)
        return 2
    if system.events:
        names = ", ".join(f"'{e.name}'" if e.name else f"'{e.when}'" for e in system.events)
        print(f"cosot export-ssp: warning: {len(system.events)} event(s) ({names}) are in cosot's own annotation "
              "(org.cosot): cosot runs them, other SSP tools (FMPy, libcosim, OMSimulator) will not fire them",
              file=sys.stderr)
    fmi3 = [c.name for c in system.components
            if _fmi_version(c.path or resolve_fmu(c, build_root(), system.source.parent)) == 3]
    if fmi3:
        print(f"cosot export-ssp: warning: FMI 3.0 components ({', '.join(fmi3)}): FMPy's SSP runner and libcosim "
              "load FMI 1.0/2.0 only; cosot runs them (--fmi 2 writes the FMI 2.0 builds)", file=sys.stderr)
    print(f"wrote {out}")
    return 0


def _fmi_version(path) -> int:
    import zipfile
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(path) as z:
        return int(ET.fromstring(z.read("modelDescription.xml")).get("fmiVersion", "2")[0])


def _cmd_report(args: argparse.Namespace) -> int:
    """The run folder's report.html (reports/report.py), from the folder alone."""
    folder = Path(args.run_dir)
    if not (folder / "summary.json").exists():
        print(f"cosot report: {folder}: not a run folder (no summary.json)", file=sys.stderr)
        return 2
    from ..reports.report import write_report

    print(f"wrote {write_report(folder, args.output)}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    """Variants of a system on Ray (orchestrator/sweep.py): one run folder each, one row each in sweep.parquet."""
    from .api import load_system
    from .sweep import SweepInterrupted, parse_param, run_sweep
    from .system import ConfigError

    overrides = _overrides(args.set, "cosot sweep", "component.parameter")
    if overrides is None:
        return 2
    try:
        params: dict = {}
        for item in args.param or []:
            name, values = parse_param(item)
            if name in params:
                raise ConfigError(None, f"--param {name} is given twice")
            params[name] = values
        if not args.no_build:
            _build_entities(load_system(args.config).system)
        run_sweep(args.config, params, samples=args.samples, seed=args.seed, workers=args.workers,
                  address=args.address, out=args.out, set=overrides or None, stop_time=args.stop_time,
                  step=args.step, master=args.master, timeout_step=args.timeout_step, force=args.force,
                  progress=not args.quiet, log=None if args.quiet else print, command_line=sys.argv[1:])
    except ConfigError as exc:
        print(f"cosot sweep: {exc}", file=sys.stderr)
        return 2
    except SweepInterrupted as exc:
        print(f"cosot sweep: {exc}", file=sys.stderr)
        return 130
    return 0


def _cmd_safe_area(args: argparse.Namespace) -> int:
    """The SafeArea study (orchestrator/safe_area.py): sweep, fit, re-check; or --check of the current one."""
    import json
    import time

    from . import safe_area
    from .api import load_system
    from .system import ConfigError

    log = (lambda *a, **k: None) if args.quiet else print
    try:
        if not args.no_build:
            _build_entities(load_system(safe_area.CONFIG).system)
        if args.check:
            out = Path(args.out or "runs/safe_area-check")
            report = safe_area.run_check(out, workers=args.workers, address=args.address, seed=args.seed)
            (out / "check.json").write_text(json.dumps(report, indent=1, default=str) + "\n")
            bad = [c for c in report["corners"] if not c["feasible"]]
            walk = report["walk"]
            log(f"corners feasible: {len(report['corners']) - len(bad)}/{len(report['corners'])}"
                + "".join(f"\n  corner {c['corner']} ({c['x']:.3f}, {c['y']:.3f}, {c['theta']:.2f}): {c['reason']}"
                          for c in bad))
            log(f"walk of {walk['steps']} random steps inside: {walk['status']}, fell: {walk['fell']}")
            log(f"wrote {out / 'check.json'}")
            return 0 if report["corners_feasible"] and not walk["fell"] and walk["status"] == "ok" else 1
        out = Path(args.out) if args.out else Path("runs") / f"safe_area-{time.strftime('%Y%m%d-%H%M%S')}"
        command = f"cosot safe-area --samples {args.samples} --seed {args.seed}" + (" --write" if args.write else "")
        box = safe_area.BOX
        if args.box:
            try:
                box = dict(zip(("x", "y", "theta"), (tuple(float(v) for v in part.split(":"))
                                                     for part in args.box.split(","))))
            except ValueError:
                box = {}
            if len(box) != 3 or any(len(r) != 2 or not r[0] < r[1] for r in box.values()):
                raise ConfigError(None, f"--box {args.box}: write xmin:xmax,ymin:ymax,thetamin:thetamax")
            command += f" --box {args.box}"
        record = safe_area.run_study(out, samples=args.samples, seed=args.seed, workers=args.workers,
                                     address=args.address, sweep_folder=args.sweep, progress=not args.quiet,
                                     log=log, command=command, box=box)
    except ConfigError as exc:
        print(f"cosot safe-area: {exc}", file=sys.stderr)
        return 2
    fit = record["fit"]
    if fit is None:
        print(f"cosot safe-area: no SafeArea fitted: {record['fit_error']} (wrote {out / 'study.json'})",
              file=sys.stderr)
        return 1
    log(f"SafeArea: {', '.join(f'({x:.3f}, {y:.3f})' for x, y in fit['polygon'])}; yaw "
        f"[{fit['theta_limits'][0]:.2f}, {fit['theta_limits'][1]:.2f}] rad; area {fit['area']:.4f} m2")
    log(f"wrote {out / 'safe_area.toml'}, {out / 'samples.csv'}, {out / 'study.json'}, {out / 'safe_area.png'}")
    if args.write:
        for path in safe_area.write_results(out):
            log(f"wrote {path}")
    return 0 if record["corners_feasible"] and not record["walk"]["fell"] else 1


def _cmd_validate(args: argparse.Namespace) -> int:
    """The validation suite (orchestrator/validate.py): real runs, one table, exit 1 if a row fails."""
    from .validate import run_validation

    only = [n.strip() for item in args.only or [] for n in item.split(",") if n.strip()] or None
    try:
        rows, index = run_validation(Path(args.out), only)
    except KeyError as exc:
        print(f"cosot validate: {exc.args[0]}", file=sys.stderr)
        return 2
    for r in rows:
        print(f"  {'pass' if r.passed else 'FAIL'}  {r.figure}: {r.cosot}  [{r.threshold}]")
    failed = sum(not r.passed for r in rows)
    print(f"{len(rows) - failed}/{len(rows)} rows pass; wrote {index}")
    return 1 if failed else 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(Path(args.out))


def parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = argparse.ArgumentParser(prog="cosot", description="co-simulation toolchain for whole-body humanoid control")
    p.add_argument("--version", action="version", version=f"cosot {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build entities into FMI 2.0 and 3.0 FMUs (only what changed)")
    b.add_argument("names", nargs="*", help="entities to build (default: all)")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    b.add_argument("--out", type=Path, default=None, help="build folder (default: fmus/build or $COSOT_BUILD_DIR)")
    b.set_defaults(run=_cmd_build)

    c = sub.add_parser("check", help="validate FMUs with FMPy and the project's own checks")
    c.add_argument("fmus", nargs="+", help=".fmu files")
    c.set_defaults(run=_cmd_check)

    r = sub.add_parser("run", help="run a co-simulation from a graph file (.toml) or an .ssp")
    r.add_argument("config", help="graph description file (.toml) or SSP (.ssp/.ssd)")
    r.add_argument("--set", action="append", metavar="COMP.PARAM=VALUE",
                   help="override a parameter or input start value (repeatable); VALUE a number or [list]")
    r.add_argument("--out", help="run folder (default: runs/<system>-<date>-<time>)")
    r.add_argument("--stop-time", type=float, help="stop time [s]")
    r.add_argument("--step", type=float, help="macro step [s]")
    r.add_argument("--master", choices=["gauss-seidel", "jacobi"], help="evaluation order")
    r.add_argument("--no-build", action="store_true", help="do not (re)build cosot's FMUs first")
    r.add_argument("--quiet", action="store_true", help="print nothing but errors (no progress bar, no summary)")
    r.add_argument("--log-fmu", action="store_true",
                   help="instantiate the FMUs with debug logging on; their messages go to stderr and fmu.log")
    r.add_argument("--force", action="store_true",
                   help="run into an existing non-empty run folder (the previous run's outputs are removed)")
    r.add_argument("--timeout-step", type=_seconds, metavar="SECONDS",
                   help="fail the run (status timeout) when one component's set/doStep/get takes longer")
    r.add_argument("--wait", action="store_true",
                   help="return once recording.rrd and scene.rrd are written (default: they are written in the "
                        "background, RUN_DIR/reports.json when done)")
    r.set_defaults(run=_cmd_run)

    g = sub.add_parser("graph", help="the system as a Graphviz graph: dot text, SVG or PNG")
    g.add_argument("config")
    g.add_argument("-o", "--output", help="write it to this file (its extension gives the format)")
    g.add_argument("--format", choices=["dot", "svg", "png"],
                   help="dot text (default), or SVG or PNG drawn by Graphviz's dot")
    g.set_defaults(run=_cmd_graph)

    m = sub.add_parser("simulate", help="simulate one FMU alone (inputs at their start values) and print, write "
                                        "or plot its outputs")
    m.add_argument("fmu", help="an .fmu file (FMI 2.0 or 3.0 co-simulation)")
    m.add_argument("--stop-time", type=float, help="stop time [s] (default: the FMU's default experiment, else 1)")
    m.add_argument("--step", type=float, help="communication step [s] (default: the FMU's, else 0.01)")
    m.add_argument("--set", action="append", metavar="NAME=VALUE", help="a parameter or input start value")
    m.add_argument("-o", "--output-file", help="write the outputs to this CSV file")
    m.add_argument("--plot", metavar="PNG", help="plot the outputs (8 ports at most) into this PNG file")
    m.set_defaults(run=_cmd_simulate)

    i = sub.add_parser("info", help="describe an FMU: ports, units, start values, default experiment")
    i.add_argument("fmu")
    i.set_defaults(run=_cmd_info)

    e = sub.add_parser("export-ssp", help="export a TOML system to an .ssp with its FMUs")
    e.add_argument("config")
    e.add_argument("output", help="the .ssp to write")
    e.add_argument("--no-build", action="store_true", help="do not (re)build cosot's FMUs first")
    e.add_argument("--fmi", type=int, choices=(2, 3), help="the FMI version of every cosot entity's build "
                   "(default: the graph file's, FMI 3.0; FMPy's SSP runner and libcosim need 2)")
    e.set_defaults(run=_cmd_export_ssp)

    rp = sub.add_parser("report", help="write a run folder's self-contained report.html")
    rp.add_argument("run_dir", help="a run folder (cosot run --out)")
    rp.add_argument("-o", "--output", help="the HTML file to write (default: RUN_DIR/report.html)")
    rp.set_defaults(run=_cmd_report)

    sw = sub.add_parser("sweep", help="run variants of a system on Ray: a run folder and a row of sweep.parquet "
                                      "each")
    sw.add_argument("config", help="graph description file (.toml) or SSP (.ssp/.ssd)")
    sw.add_argument("--param", action="append", metavar="COMP.PARAM=VALUES",
                    help="a swept parameter (repeatable): v1,v2,... or start:stop:n (a grid), or uniform:low:high "
                         "or normal:mean:std (drawn --samples times); COMP.PARAM[i] for one element")
    sw.add_argument("--samples", type=int, help="draws of the sampled parameters")
    sw.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    sw.add_argument("--workers", type=int, help="Ray workers, one CPU each (default: the machine's or the "
                                                "cluster's CPUs)")
    sw.add_argument("--address", help="an existing Ray cluster (ray start --head), e.g. 127.0.0.1:6379; default: "
                                      "a local Ray started for the sweep and stopped after it")
    sw.add_argument("--out", help="sweep folder (default: runs/<system>-sweep-<date>-<time>)")
    sw.add_argument("--set", action="append", metavar="COMP.PARAM=VALUE",
                    help="a parameter or input start value for every variant (repeatable)")
    sw.add_argument("--stop-time", type=float, help="stop time [s] of every variant")
    sw.add_argument("--step", type=float, help="macro step [s] of every variant")
    sw.add_argument("--master", choices=["gauss-seidel", "jacobi"], help="evaluation order")
    sw.add_argument("--timeout-step", type=_seconds, metavar="SECONDS",
                    help="a variant fails (status timeout) when one component's set/doStep/get takes longer")
    sw.add_argument("--no-build", action="store_true", help="do not (re)build cosot's FMUs first")
    sw.add_argument("--force", action="store_true", help="replace the sweep in a non-empty sweep folder")
    sw.add_argument("--quiet", action="store_true", help="print nothing but errors (no progress bar)")
    sw.set_defaults(run=_cmd_sweep)

    sa = sub.add_parser("safe-area", help="the SafeArea study: a sweep of two steps, the largest safe polygon, its "
                                          "re-check (paper 001 V-B, Fig. 4)")
    sa.add_argument("--samples", type=int, default=1000, help="variants (two steps each) to draw (default 1000)")
    sa.add_argument("--seed", type=int, default=17, help="seed of the draws, the fit and the walk (default 17)")
    sa.add_argument("--workers", type=int, help="Ray workers (default: the machine's CPUs)")
    sa.add_argument("--address", help="an existing Ray cluster (default: a local Ray for the study)")
    sa.add_argument("--out", help="output folder (default: runs/safe_area-<date>-<time>)")
    sa.add_argument("--box", metavar="X0:X1,Y0:Y1,T0:T1", help="where the right foot's footprints are drawn "
                                                              "(default -0.4:0.4,-0.4:-0.08,-0.5:0.5; the left "
                                                              "foot's mirrored)")
    sa.add_argument("--sweep", type=Path, metavar="DIR", help="analyse this finished sweep of "
                                                              "configs/safe_area/two_steps.toml instead of running one")
    sa.add_argument("--write", action="store_true", help="write the results where the repository keeps them: "
                                                         "configs/params/safe_area.toml, configs/safe_area/")
    sa.add_argument("--check", action="store_true", help="only re-check configs/params/safe_area.toml: its corners "
                                                         "and a walk of 20 random steps inside")
    sa.add_argument("--no-build", action="store_true", help="do not (re)build cosot's FMUs first")
    sa.add_argument("--quiet", action="store_true", help="print nothing but errors")
    sa.set_defaults(run=_cmd_safe_area)

    v = sub.add_parser("validate", help="run the validation suite: the papers' figures beside cosot's (index.html)")
    v.add_argument("--out", default="runs/validate", help="output folder (default: runs/validate)")
    v.add_argument("--only", action="append", metavar="NAME",
                   help="run only these parts (repeatable or comma-separated): fig2, fig3, zmp, task_switch, "
                        "priority, admittance, safe_area")
    v.set_defaults(run=_cmd_validate)

    d = sub.add_parser("demo", help="build every FMU and simulate each with FMPy")
    d.add_argument("--out", default="runs/demo", help="where the result CSV files go (default: runs/demo)")
    d.set_defaults(run=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print("cosot: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
