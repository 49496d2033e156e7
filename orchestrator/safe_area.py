"""The SafeArea study (issue 17; paper 001 V-B, Fig. 4): `cosot safe-area`.

Paper 001 built its SafeArea by "an intensive generation of trajectories based on different steps
configuration" and kept the region where they were stable. This is that generation, through cosot's full
walking loop (pg -> stabilizer -> sot -> robot in MuJoCo, configs/safe_area/two_steps.toml):

1. **Sweep.** From a standing double support the robot makes two steps whose footprints are drawn uniformly
   from :data:`BOX` (``samples`` variants, ``seed``): the right foot's (x, y, theta) relative to the left
   sole, then the left foot's relative to the right (its y and theta mirrored, the same box), then the
   pattern generator's closing step and rest. One `cosot sweep` (orchestrator/sweep.py) on Ray.
2. **Steps.** Each variant's run folder gives two steps, each feasible or not (reports/safe_area.py:
   no fall, the ZMP margin, the landing within 1 cm), the second one's start being where the first put
   the feet; ``samples.csv``.
3. **Fit.** The largest convex hexagon and yaw interval around the standing footprint such that no failed
   step from a start inside lands within the margin of it (reports/safe_area.py, ``fit_safe_area``).
4. **Re-check.** Each of the prism's 12 corners (6 vertices at both yaw limits) is walked to by a run of its
   own; the vertex of a corner that fails is pulled :data:`PULL_IN` towards the centroid and its corners run
   again, until every corner passes (at most :data:`ROUNDS` rounds; the polygon only shrinks, so it keeps
   clear of every failed sample). The samples are sparse in three dimensions (2000 steps leave about 1 cm
   between two in (x, y) and 0.5 rad in yaw), so the largest polygon reaches between failures into regions
   where steps fail now and then; its corners are where that shows. The failed corner runs join the
   samples (``variant`` < 0).
5. **Walk.** 20 random steps drawn inside the SafeArea (each from a start inside it, as the decider's
   clipping keeps them), one run: it must not fall.

The results: ``safe_area.toml`` (a parameter file for a ``footsteps`` component: ``safe_area``,
``theta_limits``), ``samples.csv``, ``study.json`` (what was run, the fit, the checks, the wall time) and
``safe_area.png`` (Fig. 4's view) in the output folder; ``--write`` puts the first three where the repository
keeps them (configs/params/safe_area.toml, configs/safe_area/). ``--check`` re-checks the SafeArea of
configs/params/safe_area.toml alone (the corners and the walk).
"""

from __future__ import annotations

import csv
import datetime
import json
import math
import shutil
import time
from pathlib import Path

import numpy as np

from ..reports import safe_area as analysis
from .sweep import Uniform, sweep

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "safe_area" / "two_steps.toml"
PARAMS_FILE = ROOT / "configs" / "params" / "safe_area.toml"
RESULTS = ROOT / "configs" / "safe_area"
BOX = {"x": (-0.40, 0.40), "y": (-0.40, -0.08), "theta": (-0.50, 0.50)}
"""the right foot's footprint relative to the left sole, sampled uniformly; the left foot's is mirrored"""
SAMPLES, SEED = 1000, 17
ROUNDS = 12
PULL_IN = 0.01
"""[m] how far a vertex whose corner failed is moved towards the centroid before the next round"""
DECIMALS = 4
"""the SafeArea's numbers are rounded to this many decimals (0.1 mm, 0.1 mrad) before they are checked and
written"""
WALK_STEPS = 20
QUEUE = 64
"""footprints the pattern generator's queue holds (models/walking/pg/declaration.py NQ): the size of its
``initial_footprints`` (3 QUEUE values) and how many a walk queues at the start"""


def study_params(box: dict = BOX) -> dict:
    """The sweep's six parameters: the two queued footprints (the second one's y and theta mirrored)."""
    (x0, x1), (y0, y1), (t0, t1) = box["x"], box["y"], box["theta"]
    return {"pg.initial_footprints[1]": Uniform(x0, x1), "pg.initial_footprints[2]": Uniform(y0, y1),
            "pg.initial_footprints[3]": Uniform(t0, t1), "pg.initial_footprints[4]": Uniform(x0, x1),
            "pg.initial_footprints[5]": Uniform(-y1, -y0), "pg.initial_footprints[6]": Uniform(-t1, -t0)}


def _footprints(row) -> list[tuple[float, float, float]]:
    v = [float(row[f"pg.initial_footprints[{i}]"]) for i in range(1, 7)]
    return [(v[0], v[1], v[2]), (v[3], v[4], v[5])]


def analyse(folder: Path, table) -> list[dict]:
    """Every step of a sweep of the two-step config, from its variants' run folders."""
    from ..reports.traces import read_table

    steps = []
    for _, row in table.iterrows():
        base = {"variant": int(row["variant"]), "status": row["status"]}
        traces = read_table(folder / row["run"]) if row["status"] in ("ok", "fell") else None
        if traces is None:
            continue
        data = traces.to_pydict()
        t = np.asarray(data.pop("time"))
        for s in analysis.step_outcomes(t, {k: np.asarray(v) for k, v in data.items()}, _footprints(row)):
            steps.append({**base, **s})
    return steps


FIELDS = ("variant", "status", "step", "foot", "x", "y", "theta", "start_x", "start_y", "start_theta", "fell",
          "zmp_margin_min", "zmp_margin_steady", "margin_short_time", "landing_error", "landing_yaw_error",
          "feasible", "feasible_strict", "reason")


def write_samples(steps: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(FIELDS)
        for s in steps:
            w.writerow([_cell(s.get(k)) for k in FIELDS])


def _cell(v):
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


def read_samples(path: Path) -> list[dict]:
    out = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            s = {}
            for k, v in row.items():
                if k in ("status", "foot", "reason"):
                    s[k] = v
                elif k in ("fell", "feasible", "feasible_strict"):
                    s[k] = v == "1"
                elif k in ("variant", "step"):
                    s[k] = int(v)
                else:
                    s[k] = float(v) if v not in ("", "nan") else math.nan
            out.append(s)
    return out


def read_params(path: Path = PARAMS_FILE) -> tuple[np.ndarray, tuple[float, float]]:
    """(polygon [6, 2], yaw limits) of a SafeArea parameter file."""
    import tomllib

    data = tomllib.loads(Path(path).read_text())
    return np.reshape(np.asarray(data["safe_area"], float), (-1, 2)), tuple(float(v) for v in data["theta_limits"])


def params_text(fit: dict, header: list[str]) -> str:
    poly = ", ".join(f"{v:.{DECIMALS}f}" for xy in fit["polygon"] for v in xy)
    lo, hi = fit["theta_limits"]
    return "".join(f"# {line}\n" for line in header) + \
        f"safe_area = [{poly}]\ntheta_limits = [{lo:.{DECIMALS}f}, {hi:.{DECIMALS}f}]\n"


# ----------------------------------------------------------------------------------------------- the checks


def corners(polygon: np.ndarray, theta: tuple[float, float]) -> list[tuple[float, float, float]]:
    """The prism's corners: every vertex at both yaw limits."""
    return [(float(x), float(y), float(t)) for x, y in polygon for t in theta]


def _key(point) -> tuple:
    return tuple(round(v, 6) for v in point)


def check_points(points: list[tuple[float, float, float]], out: Path, workers=None, address=None,
                 progress=False) -> list[dict]:
    """A run per footprint: the right foot to it from the standing start, then the left foot beside it; the
    first step's outcome (and whether it is feasible) per footprint."""
    if not points:
        return []
    stance = analysis.STANCE
    variants = [{"pg.initial_footprints[1]": x, "pg.initial_footprints[2]": y, "pg.initial_footprints[3]": t,
                 "pg.initial_footprints[4]": 0.0, "pg.initial_footprints[5]": -stance[1],
                 "pg.initial_footprints[6]": 0.0} for x, y, t in points]
    table = sweep(CONFIG, variants=variants, workers=workers, address=address, out=out, force=True,
                  progress=progress)
    steps = {s["variant"]: s for s in analyse(out, table) if s["step"] == 1}
    results = []
    for k, (x, y, t) in enumerate(points):
        s = steps.get(k)
        results.append({"x": x, "y": y, "theta": t, "status": table["status"][k],
                        "feasible": bool(s and s["feasible"]), "reason": s["reason"] if s else "not run",
                        "zmp_margin_min": s["zmp_margin_min"] if s else None,
                        "landing_error": s["landing_error"] if s else None, "step": s})
    return results


def check_corners(polygon, theta, out: Path, workers=None, address=None, progress=False) -> list[dict]:
    """:func:`check_points` of the prism's corners, numbered as :func:`corners` gives them."""
    return [{"corner": k, **c} for k, c in enumerate(check_points(corners(polygon, theta), out, workers, address,
                                                                 progress))]


def random_steps(polygon, theta, n: int = WALK_STEPS, seed: int = 0) -> list[tuple[float, float, float]]:
    """``n`` footprints for the pattern generator's queue (right foot first, each relative to its support
    foot), each drawn uniformly inside the SafeArea (a left foot's mirrored into it) from a start inside it."""
    rng = np.random.default_rng(seed)
    P = np.asarray(polygon, float)
    lo_xy, hi_xy = P.min(axis=0), P.max(axis=0)
    lo, hi = theta
    out = []
    for k in range(n):
        while True:
            q = (float(rng.uniform(lo_xy[0], hi_xy[0])), float(rng.uniform(lo_xy[1], hi_xy[1])),
                 float(rng.uniform(lo, hi)))
            if analysis.signed_distance(np.array([q[:2]]), P)[0] < 0:
                continue
            nxt = analysis.mirror(analysis.inverse(q))  # where the next swing foot starts, in its own frame
            if analysis.signed_distance(np.array([nxt[:2]]), P)[0] >= 0 and lo <= nxt[2] <= hi:
                break
        out.append(q if k % 2 == 0 else analysis.mirror(q))
    return out


def walk_config(steps: list[tuple[float, float, float]], path: Path) -> Path:
    """The two-step config turned into a walk of ``steps``: the first QUEUE queued at the start, the others
    pushed into the queue by events (next_footprint, a rising step_request) while it has room; a stop once
    the queue has emptied; the include paths made absolute. Written to ``path``."""
    text = CONFIG.read_text()
    head, sep, _ = text.partition("# Both footprints enter")
    assert sep, "configs/safe_area/two_steps.toml lost the comment its [[events]] start with"
    first, rest = steps[:QUEUE], steps[QUEUE:]
    flat = ", ".join(f"{v:.6f}" for fp in first + [(0.0, 0.0, 0.0)] * (QUEUE - len(first)) for v in fp)
    block_start = head.index("initial_footprint_count = 2")
    block_end = head.index('"initial_footprints[6]" = 0.0') + len('"initial_footprints[6]" = 0.0')
    head = head[:block_start] + f"initial_footprint_count = {len(first)}\ninitial_footprints = [{flat}]" + \
        head[block_end:]
    n = len(steps)
    # the initial double support, the steps and the closing one, the final double support and 1 s at rest
    stop = round((0.8 + (n + 1) * 0.88 + 1.2 + 1.0) / 0.005) * 0.005
    head = head.replace('name = "safe_area_two_steps"', 'name = "safe_area_walk"')
    start = head.index("stop_time = ")
    head = head[:start] + f"stop_time = {stop:.3f}" + head[head.index("\n", start):]
    head = head.replace('include = "../params/', f'include = "{(CONFIG.parent.parent / "params").as_posix()}/')
    events = []
    for j, fp in enumerate(rest):
        t = 1.0 + 0.5 * j
        events.append(f'[[events]]\nname = "footprint {QUEUE + j + 1} into the queue"\nwhen = "time >= {t:.3f}"\n'
                      f'set = {{ "pg.next_footprint" = [{fp[0]:.6f}, {fp[1]:.6f}, {fp[2]:.6f}], '
                      f'"pg.step_request" = 1.0 }}\n\n'
                      f'[[events]]\nname = "request {QUEUE + j + 1} released"\nwhen = "time >= {t + 0.1:.3f}"\n'
                      f'set = {{ "pg.step_request" = 0.0 }}\n\n')
    last_push = 1.0 + 0.5 * len(rest)
    events.append(f'[[events]]\nname = "stop once the queue is empty"\n'
                  f'when = "time >= {last_push:.3f} and pg.queue_size < 0.5"\nset = {{ "pg.stop_request" = 1.0 }}\n\n')
    record = text[text.index("[record]"):]
    path.write_text(f"# {n} random steps inside the SafeArea (orchestrator/safe_area.py); generated, not edited\n" +
                    head + "".join(events) + record)
    return path


def check_walk(polygon, theta, out: Path, n: int = WALK_STEPS, seed: int = 0, reports: str = "none") -> dict:
    """The walk of ``n`` random steps inside the SafeArea, one run into ``out``: its status, fall, steps taken
    and each step's outcome."""
    from .api import load_system

    steps = random_steps(polygon, theta, n, seed)
    out.mkdir(parents=True, exist_ok=True)
    config = walk_config(steps, out.parent / f"{out.name}.toml")
    if any(out.iterdir()):
        shutil.rmtree(out)
    result = load_system(config).run(out, reports=reports)
    w = result.summary.get("walking") or {}
    outcomes = analysis.step_outcomes(result.time, result.traces, steps) if len(result.time) else []
    return {"config": str(config), "status": result.status, "fell": bool(w.get("fell")),
            "fell_at": w.get("fell_at"), "steps": n, "steps_taken": w.get("steps_taken"),
            "zmp_margin_min": w.get("zmp_margin_min"), "worst_footprint_error": w.get("worst_footprint_error"),
            "feasible_steps": sum(bool(s["feasible"]) for s in outcomes), "footprints": steps}


# ------------------------------------------------------------------------------------------------- the study


def run_study(out: Path, samples: int = SAMPLES, seed: int = SEED, workers=None, address=None,
              sweep_folder: Path | None = None, progress=True, log=print, command: str = "",
              box: dict = BOX) -> dict:
    """Steps 1-5 of the module's docstring into ``out``; the study's record (also ``out/study.json``). When
    no polygon fits (too few samples around the standing footprint) the record's ``fit`` is None, with why
    in ``fit_error``, and nothing is checked."""
    import ray

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    own_ray = False
    if not ray.is_initialized() and address is None:
        import logging
        import os

        ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False,
                 logging_level=logging.WARNING)
        own_ray = True
    try:
        if sweep_folder is None:
            sweep_folder = out / "sweep"
            table = sweep(CONFIG, study_params(box), samples=samples, seed=seed, workers=workers,
                          address=address, out=sweep_folder, force=True, progress=progress)
        else:
            import pandas as pd

            sweep_folder = Path(sweep_folder)
            table = pd.read_parquet(sweep_folder / "sweep.parquet")
        spec = json.loads((sweep_folder / "sweep.json").read_text())
        t_sweep = spec.get("wall_time")
        steps = analyse(sweep_folder, table)
        log(f"{len(table)} variants, {len(steps)} steps simulated, {sum(s['feasible'] for s in steps)} feasible "
            f"({sum(s['feasible_strict'] for s in steps)} by the strict margin)")
        rounds = []
        fit = walk = None
        fit_error = None
        failed: list = []
        try:
            fit = analysis.fit_safe_area(steps, seed=seed)
        except ValueError as exc:
            fit_error = str(exc)
            log(f"no SafeArea: {exc}")
        if fit is not None:  # what is checked is what the parameter file holds: 4 decimals
            polygon = np.round(np.array(fit["polygon"]), DECIMALS)
            theta = tuple(round(v, DECIMALS) for v in fit["theta_limits"])
            done: dict = {}   # corner (rounded) -> its run's outcome: a corner that did not move is not run again
            for r in range(ROUNDS):
                todo = [c for c in corners(polygon, theta) if _key(c) not in done]
                for c, result in zip(todo, check_points(todo, out / f"corners{r + 1}", workers, address)):
                    done[_key(c)] = result
                checked = [{"corner": k, **done[_key(c)]} for k, c in enumerate(corners(polygon, theta))]
                failed = [c for c in checked if not c["feasible"]]
                rounds.append({"fit": analysis.prism_stats(steps, polygon, theta, fit["margin"], fit["theta_margin"]),
                               "ran": len(todo), "corners": [{k: v for k, v in c.items() if k != "step"}
                                                            for c in checked]})
                log(f"round {r + 1}: polygon area {analysis.polygon_area(polygon):.4f} m2, yaw [{theta[0]:.2f}, "
                    f"{theta[1]:.2f}] rad; corners feasible {len(checked) - len(failed)}/{len(checked)}")
                if not failed:
                    break
                for i in sorted({c["corner"] // 2 for c in failed}):
                    polygon = np.round(analysis.pull_in(polygon, i, PULL_IN), DECIMALS)
            fit = rounds[-1]["fit"]
            fit["first"] = rounds[0]["fit"]["polygon"]
            extra = [{**c["step"], "variant": -1 - i, "status": c["status"]}
                     for i, c in enumerate(v for v in done.values() if v["step"] and not v["feasible"])]
        else:
            extra = []
        corners_ok = fit is not None and not failed
        if fit is not None:
            walk = check_walk(polygon, theta, out / "walk", seed=seed)
            log(f"walk of {walk['steps']} random steps inside: {walk['status']}, fell: {walk['fell']}, "
                f"{walk['feasible_steps']} steps feasible")
    finally:
        if own_ray:
            ray.shutdown()
    write_samples(steps + extra, out / "samples.csv")
    wall = time.perf_counter() - t0
    record = {
        "command": command, "date": datetime.date.today().isoformat(), "config": str(CONFIG.relative_to(ROOT)),
        "box": box, "samples": int(len(table)), "seed": seed, "steps": len(steps),
        "steps_rechecked": len(extra), "feasible": int(sum(s["feasible"] for s in steps)),
        "feasible_strict": int(sum(s["feasible_strict"] for s in steps)),
        "criterion": {"min_margin": analysis.MIN_MARGIN, "transition": analysis.TRANSITION, "edge": analysis.EDGE,
                      "max_landing_error": analysis.MAX_LANDING_ERROR},
        "fit": fit, "fit_error": fit_error, "rounds": rounds, "corners_feasible": corners_ok, "walk": walk,
        "wall_time": wall, "wall_time_sweep": t_sweep,
    }
    (out / "study.json").write_text(json.dumps(record, indent=1, default=str) + "\n")
    if fit is None:
        return record
    header = [f"The SafeArea of paper 001 V-B (Fig. 4) for Talos in cosot's walking loop, computed by the",
              f"SafeArea study (orchestrator/safe_area.py, issue 17) on {record['date']}:",
              f"  {command or 'cosot safe-area'}",
              f"{record['samples']} variants of {record['config']}, {record['steps']} steps simulated, "
              f"{record['feasible']} feasible; margins {fit['margin']} m and {fit['theta_margin']} rad;",
              f"its {len(corners(polygon, theta))} corners re-checked feasible: {corners_ok}; "
              f"a {walk['steps']}-step random walk inside: {walk['status']}.",
              "The right foot relative to the left support foot (x, y pairs, counter-clockwise) and its yaw",
              "limits [rad]; the footsteps decider mirrors both for the left foot. A footsteps component",
              'takes it with include = "params/safe_area.toml" (models/walking/safe_area.py has it as default).']
    (out / "safe_area.toml").write_text(params_text(fit, header))
    (out / "study.json").write_text(json.dumps(record, indent=1, default=str) + "\n")
    figure(out / "safe_area.png", steps + extra, fit, record)
    return record


def figure(path: Path, steps: list[dict], fit: dict, record: dict | None = None) -> Path:
    guessed, guessed_theta = GUESSED
    title = "SafeArea (paper 001 Fig. 4's view)"
    if record:
        title += f": {record['steps']} steps of {record['samples']} runs, seed {record['seed']}"
    analysis.figure(steps, fit, guessed, guessed_theta, path, title)
    return path


GUESSED = (((-0.05, -0.30), (0.15, -0.30), (0.25, -0.24), (0.25, -0.16), (-0.15, -0.16), (-0.15, -0.26)),
           (-0.35, 0.15))
"""the SafeArea the decider had before the study (a guess: sagittal steps up to 0.25 m forward, 0.15 m back,
lateral 0.16..0.30 m, corners cut), kept to be drawn beside the computed one"""


def write_results(out: Path) -> list[Path]:
    """The study's parameter file, samples and record to where the repository keeps them."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    pairs = [(out / "safe_area.toml", PARAMS_FILE), (out / "samples.csv", RESULTS / "samples.csv"),
             (out / "study.json", RESULTS / "study.json")]
    for src, dst in pairs:
        shutil.copyfile(src, dst)
    return [dst for _, dst in pairs]


def run_check(out: Path, params: Path = PARAMS_FILE, workers=None, address=None, seed: int = SEED,
              reports: str = "none") -> dict:
    """The checks of an existing SafeArea: its corners and the random walk."""
    polygon, theta = read_params(params)
    out.mkdir(parents=True, exist_ok=True)
    checked = check_corners(polygon, theta, out / "corners", workers=workers, address=address)
    walk = check_walk(polygon, theta, out / "walk", seed=seed, reports=reports)
    return {"params": str(params), "corners": [{k: v for k, v in c.items() if k != "step"} for c in checked],
            "corners_feasible": all(c["feasible"] for c in checked), "walk": walk}
