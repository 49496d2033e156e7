"""`cosot validate`: the papers' figures beside cosot's, from real runs, on one page (``index.html``).

Each part of the suite (:data:`PARTS`) runs the configs it needs (configs/ and configs/validate/, each
run a run folder of its own under the output folder, with its report.html) and measures, from those
runs' traces and summary.json, the rows it adds to the table: paper figure | paper's value | cosot's
value | threshold | pass, each row linking to the report of the run it was measured on. The paper's
value is the paper's own words and numbers; everything in the cosot column comes from the runs.
``index.html`` and ``validate.json`` (the same rows with the raw numbers) go into the output folder;
the command exits 1 when a row fails.

Parts: ``fig2`` (paper 001 Fig. 2: a landing moved 15 cm forward at 2.4 s), ``fig3`` (paper 001 Fig. 3:
the orthogonal ZMP fluctuation with and without the preview correction), ``zmp`` (paper 001 Fig. 5e /
Fig. 6: the real ZMP against the reference on walk_forward), ``task_switch`` (paper 000 IV-D: a hand
task pushed and removed while standing), ``priority`` (paper 000 eq. 8-9 on the walking stack),
``admittance`` (paper 000 eq. 11 against its closed form) and ``safe_area`` (paper 001 Fig. 4: the SafeArea
the study of orchestrator/safe_area.py computed, its figure from the study's samples, its corners and a walk
of 20 random steps inside it run again).
"""

from __future__ import annotations

import html
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"


@dataclass
class Row:
    part: str
    figure: str
    paper: str
    cosot: str
    threshold: str
    passed: bool
    run: str                      # the run folder, relative to the output folder
    values: dict = field(default_factory=dict)
    image: str | None = None      # a figure shown below the table (relative to the output folder)


class Runs:
    """The suite's runs, each made once (a part reuses another's): name -> RunResult, into out/name."""

    def __init__(self, out: Path, log=print):
        self.out, self.log, self.done = out, log, {}

    def get(self, name: str, config: Path, **overrides):
        if name not in self.done:
            from ..fmus.entities import COMMAND_PARSERS
            from .api import load_system

            system = load_system(config, COMMAND_PARSERS)
            _build(system.system)
            folder = self.out / name
            if folder.exists():
                import shutil

                shutil.rmtree(folder)
            t0 = time.perf_counter()
            result = system.run(folder, reports="wait", **overrides)
            self.log(f"  ran {name}: {config.relative_to(ROOT) if config.is_relative_to(ROOT) else config} "
                     f"({result.status}, {time.perf_counter() - t0:.1f} s with its report)")
            if result.status not in ("ok", "fell"):  # a fall is a row that fails, not a broken suite
                raise RuntimeError(f"run {name} failed: {result.error}")
            self.done[name] = result
        return self.done[name]


def _build(system) -> None:
    from ..fmus import entities
    from ..fmus.stamp import build_entity

    for comp in system.components:
        if comp.fmu in entities.ENTITIES and not comp.fmu.endswith(".fmu"):
            build_entity(comp.fmu)


def _at(result, t: float) -> int:
    return int(np.searchsorted(result.time, t - 1e-9))


# ---------------------------------------------------------------------------------------------- parts


def part_fig2(runs: Runs) -> list[Row]:
    mod = runs.get("pg_fig2", CONFIGS / "validate" / "pg_fig2.toml")
    plain = runs.get("pg_fig2_plain", CONFIGS / "validate" / "pg_fig2_plain.toml")
    status = mod["pg.modification_status"]
    accepted = np.flatnonzero(status > 0.5)
    t_acc = float(mod.time[accepted[0]]) if len(accepted) else None
    requested = mod.summary["events"].get("move the landing 15 cm forward", [None])[0]
    moved = float(mod["pg.right_foot_ref[1]"][-1] - plain["pg.right_foot_ref[1]"][-1])
    moved_left = float(mod["pg.left_foot_ref[1]"][-1] - plain["pg.left_foot_ref[1]"][-1])
    shift = float(mod["pg.time_shift"][accepted[0]]) if len(accepted) else 0.0
    # the CoM stays continuous through the replan: each tick's move against the trapezoid of its velocity
    # (a jump of the trajectory would show as a residual of its size)
    def residual(r) -> float:
        com = np.column_stack([r[f"pg.com[{i}]"] for i in (1, 2)])
        vel = np.column_stack([r[f"pg.com_vel[{i}]"] for i in (1, 2)])
        dt = np.diff(r.time)[:, None]
        return float(np.max(np.linalg.norm(com[1:] - com[:-1] - 0.5 * (vel[1:] + vel[:-1]) * dt, axis=1)))

    jump, jump_plain = residual(mod), residual(plain)
    ok_land = t_acc is not None and abs(moved - 0.15) <= 1e-3 and abs(moved_left - 0.15) <= 1e-3 and \
        requested is not None and t_acc - requested <= 0.0051
    rows = [Row("fig2", "paper 001 Fig. 2: landing moved", "15 cm forward at t = 2.4 s",
                f"{100 * moved:.2f} cm forward (the later footprints {100 * moved_left:.2f} cm), requested at "
                f"{requested:.3f} s, accepted at {t_acc:.3f} s" if t_acc is not None else "not accepted",
                "15 cm within 1 mm, accepted within one tick", ok_land, "pg_fig2",
                {"moved": moved, "moved_later": moved_left, "requested": requested, "accepted": t_acc}),
            Row("fig2", "paper 001 Fig. 2: time shift", "ZMP and CoM reinitialized by an appropriate time shift",
                f"time shift {shift:.3f} s; CoM continuous: each tick's move is its velocity's integral to "
                f"{1e6 * jump:.2f} um (unmodified walk {1e6 * jump_plain:.2f} um)",
                "0 < shift <= 0.4 s, CoM residual <= 10 um", 0 < shift <= 0.4 and jump <= 1e-5, "pg_fig2",
                {"time_shift": shift, "com_residual": jump, "com_residual_plain": jump_plain})]
    return rows


def part_fig3(runs: Runs) -> list[Row]:
    on = runs.get("pg_fig2", CONFIGS / "validate" / "pg_fig2.toml")
    off = runs.get("pg_fig2_nocorrection", CONFIGS / "validate" / "pg_fig2.toml", set={"pg.preview_correction": 0.0})
    t0 = on.summary["events"].get("move the landing 15 cm forward", [2.4])[0]
    window = (on.time >= t0) & (on.time <= t0 + 1.2)
    peaks = {}
    for name, r in (("without", off), ("with", on)):
        fluct = r["pg.zmp_ref[2]"] - r["pg.zmp_ideal[2]"]
        peaks[name] = float(np.abs(fluct[window]).max())
    ok = peaks["without"] > 1e-3 and peaks["with"] < 0.9 * peaks["without"]
    return [Row("fig3", "paper 001 Fig. 3: orthogonal ZMP fluctuation",
                "the time shift makes the ZMP fluctuate in y; the preview correction compensates it",
                f"peak |ZMP_y - ZMP_ideal,y| in the 1.2 s after the change: {1e3 * peaks['without']:.2f} mm without, "
                f"{1e3 * peaks['with']:.2f} mm with the correction",
                "a fluctuation (> 1 mm) without, reduced by >= 10 % with", ok, "pg_fig2",
                {"peak_without": peaks["without"], "peak_with": peaks["with"]})]


def part_zmp(runs: Runs) -> list[Row]:
    r = runs.get("walk_forward", CONFIGS / "walk_forward.toml")
    w = r.summary["walking"]
    rows = []
    for axis in ("x", "y"):
        value = w[f"zmp_rms_{axis}"]
        rows.append(Row("zmp", f"paper 001 Fig. 5e / Fig. 6: real ZMP against the reference, {axis}",
                        "the real ZMP within about 2 cm of the reference (VI-B)",
                        f"RMS {1e3 * value:.2f} mm over {w['steps_taken']} steps taken (max {1e3 * w['zmp_max_error']:.1f} mm), "
                        f"fell: {str(w['fell']).lower()}",
                        "RMS <= 2 cm, no fall", value <= 0.02 and not w["fell"], "walk_forward",
                        {f"zmp_rms_{axis}": value, "zmp_max_error": w["zmp_max_error"], "fell": w["fell"]}))
    return rows


SUITE_BOUNDS = {"zmp_rms": 0.015, "zmp_max_error": 0.050, "footprint": 0.010}
"""[m] issue 12's bounds for every row of the walking suite (configs/suite): ZMP RMS per axis, largest ZMP
error, every footprint against its plan."""


def part_suite(runs: Runs) -> list[Row]:
    rows = []
    for config in sorted((CONFIGS / "suite").glob("*.toml")):
        r = runs.get(f"suite_{config.stem}", config)
        w = r.summary["walking"]
        ok = (not w["fell"] and w["zmp_rms_x"] <= SUITE_BOUNDS["zmp_rms"] and w["zmp_rms_y"] <= SUITE_BOUNDS["zmp_rms"]
              and w["zmp_max_error"] <= SUITE_BOUNDS["zmp_max_error"]
              and w["worst_footprint_error"] <= SUITE_BOUNDS["footprint"])
        rows.append(Row("suite", f"walking suite: {config.stem}", "the real ZMP within about 2 cm of the reference "
                        "(paper 001 VI-B); cosot's bounds are tighter",
                        f"ZMP RMS {1e3 * w['zmp_rms_x']:.1f} / {1e3 * w['zmp_rms_y']:.1f} mm, max "
                        f"{1e3 * w['zmp_max_error']:.0f} mm, worst footprint {1e3 * w['worst_footprint_error']:.1f} mm, "
                        f"{w['steps_taken']} steps taken, fell: {str(w['fell']).lower()}",
                        "no fall, RMS <= 15 mm per axis, max <= 50 mm, footprints <= 10 mm", ok, f"suite_{config.stem}",
                        {k: w[k] for k in ("zmp_rms_x", "zmp_rms_y", "zmp_max_error", "worst_footprint_error",
                                           "steps_taken", "fell")}))
    return rows


def part_task_switch(runs: Runs) -> list[Row]:
    r = runs.get("task_switch", CONFIGS / "validate" / "task_switch.toml")
    events = r.summary["events"]
    t_push = events["push the right-hand task"][0]
    t_rm = events["remove the right-hand task"][0]
    higher = [f"sot.task_errors[{i}]" for i in (1, 2, 3, 4)]
    jumps = {}
    for name, t in (("push", t_push), ("remove", t_rm)):
        before = _at(r, t)
        after = (r.time > t) & (r.time <= t + 0.5)
        jumps[name] = float(max(np.max(np.abs(r[c][after] - r[c][before])) for c in higher))
    hand = r["sot.task_errors[5]"]
    hand_push, hand_rm = float(hand[_at(r, t_push)]), float(hand[_at(r, t_rm)])
    fell = bool(np.max(r["robot.fallen"]) > 0.5)
    # the bound of the led-walk issue (#13): <= 1 mm. The SoT itself keeps higher tasks exactly (the priority
    # row); what moves them here is the closed loop: the feet and CoM references come through the stabilizer,
    # which answers the arm's weight moving
    ok = max(jumps.values()) <= 1e-3 and hand_rm < 0.5 * hand_push and not fell
    return [Row("task_switch", "paper 000 IV-D: task switch on a running robot",
                "tasks pushed and removed by the decision layer while the robot keeps its other tasks",
                f"feet, CoM, waist errors move by at most {1e3 * jumps['push']:.2f} mm at the push "
                f"({t_push:.2f} s), {1e3 * jumps['remove']:.2f} mm at the removal ({t_rm:.2f} s); the hand task's "
                f"error {1e3 * hand_push:.0f} -> {1e3 * hand_rm:.0f} mm; fell: {str(fell).lower()}",
                "higher tasks move <= 1 mm (0.5 s after each switch); the hand error halves; no fall", ok,
                "task_switch",
                {"jump_push": jumps["push"], "jump_remove": jumps["remove"], "hand_error_at_push": hand_push,
                 "hand_error_at_remove": hand_rm, "fell": fell})]


def part_priority(runs: Runs) -> list[Row]:
    config = CONFIGS / "validate" / "sot_priority.toml"
    a = runs.get("sot_priority", config)
    b = runs.get("sot_priority_posture", config, set={"sot.posture_gain": 5.0})
    change = {i: float(np.max(np.abs(a[f"sot.task_errors[{i}]"] - b[f"sot.task_errors[{i}]"]))) for i in range(1, 8)}
    worst_higher = max(change[i] for i in (1, 2, 3, 4))
    ok = worst_higher <= 1e-4 and change[7] > 10 * worst_higher
    return [Row("priority", "paper 000 eq. 8-9: priority on the walking stack",
                "a lower task does not disturb the higher ones (it acts in their null space)",
                f"posture gain x5: posture error changes by {change[7]:.2e}; feet {max(change[1], change[2]):.1e}, "
                f"CoM {change[3]:.1e}, waist {change[4]:.1e}",
                "higher tasks change <= 1e-4, the posture's change >= 10x theirs", ok, "sot_priority_posture",
                {f"level_{i}": v for i, v in change.items()})]


def part_admittance(runs: Runs) -> list[Row]:
    import tomllib

    config = CONFIGS / "validate" / "admittance_step.toml"
    r = runs.get("admittance_step", config)
    # the gains and the wrench from the run folder's copy of the config: what ran
    p = tomllib.loads((runs.out / "admittance_step" / config.name).read_text())["components"][0]["parameters"]
    M, B, f = (np.asarray(p[k], float) for k in ("M", "B", "wrench"))
    t = r.time - r.time[0]
    tau = M / B
    exact = f / B * (t[:, None] - tau * (1 - np.exp(-t[:, None] / tau)))
    got = np.column_stack([r[f"adm.displacement[{i}]"] for i in range(1, 7)])
    err = float(np.abs(got - exact).max())
    return [Row("admittance", "paper 000 eq. 11: admittance against its closed form",
                "M r'' + B r' = f", f"largest error {err:.1e} m / rad over {t[-1]:.1f} s "
                f"(displacement up to {np.abs(exact).max():.3f})", "<= 1e-9", err <= 1e-9, "admittance_step",
                {"max_error": err})]


def part_safe_area(runs: Runs) -> list[Row]:
    """The SafeArea of configs/params/safe_area.toml (the study's, the decider's default): the study's record
    and samples drawn in Fig. 4's view, each corner of the prism walked to again (a sweep, one run each), and
    a walk of 20 random steps inside it with its report."""
    from . import safe_area as sa

    polygon, theta = sa.read_params()
    record = json.loads((sa.RESULTS / "study.json").read_text())
    steps = sa.read_samples(sa.RESULTS / "samples.csv")
    out = runs.out / "safe_area"
    out.mkdir(parents=True, exist_ok=True)
    image = sa.figure(out / "safe_area.png", steps, record["fit"], record)
    t0 = time.perf_counter()
    checked = sa.check_corners(polygon, theta, out / "corners")
    runs.log(f"  ran the SafeArea's {len(checked)} corners ({time.perf_counter() - t0:.1f} s, a sweep on Ray)")
    for c in checked:
        runs.done[f"safe_area_corner{c['corner']}"] = c
    walk_steps = sa.random_steps(polygon, theta, sa.WALK_STEPS, record["seed"])
    walk = runs.get("safe_area_walk", sa.walk_config(walk_steps, out / "walk.toml"))
    w = walk.summary.get("walking") or {}
    bad = [c for c in checked if not c["feasible"]]
    same = np.allclose(np.array(record["fit"]["polygon"]), polygon, atol=5e-5) and \
        np.allclose(record["fit"]["theta_limits"], theta, atol=5e-5)
    rel = image.relative_to(runs.out).as_posix()
    fit = record["fit"]
    return [Row("safe_area", "paper 001 Fig. 4: the SafeArea",
                "a region built from an intensive generation of trajectories (self-collision, dynamic stability, "
                "joint limits): any step between two footprints in it is highly likely feasible",
                f"{record['steps']} steps of {record['samples']} runs (two steps each, full closed loop): "
                f"{record['feasible']} feasible; the largest hexagon with a {100 * fit['margin']:.0f} cm margin: "
                f"area {fit['area']:.3f} m2, yaw [{theta[0]:.2f}, {theta[1]:.2f}] rad, {fit['steps_inside']} "
                f"steps from and to it, all feasible; the decider's default: {'yes' if same else 'NO'}",
                ">= 500 steps simulated; every step from and to it feasible; configs/params/safe_area.toml is the fit",
                record["steps"] >= 500 and fit["steps_inside"] == fit["feasible_inside"] and same,
                "safe_area_walk", {"steps": record["steps"], "feasible": record["feasible"], "area": fit["area"],
                                   "theta_limits": list(theta)}, rel),
            Row("safe_area", "paper 001 Fig. 4: the SafeArea's corners", "(the paper tests its region offline)",
                f"{len(checked) - len(bad)}/{len(checked)} corners (6 vertices at both yaw limits) feasible when "
                f"walked to from the standing start, one run each" +
                "".join(f"; corner {c['corner']} ({c['x']:.3f}, {c['y']:.3f}, {c['theta']:.2f}): {c['reason']}"
                        for c in bad),
                "every corner feasible (no fall, ZMP margin, landing within 1 cm)", not bad, "safe_area_walk",
                {"corners": [{k: c[k] for k in ("x", "y", "theta", "feasible", "reason")} for c in checked]}),
            Row("safe_area", "paper 001 V-B: steps clipped into the SafeArea",
                "clipping steps into it is a stable strategy for footprint decisions",
                f"a walk of {len(walk_steps)} random steps drawn inside it: {walk.status}, {w.get('steps_taken')} "
                f"steps taken, fell: {str(bool(w.get('fell'))).lower()}, ZMP margin "
                f"{1e3 * (w.get('zmp_margin_min') or float('nan')):.1f} mm",
                "does not fall", walk.status == "ok" and not w.get("fell"), "safe_area_walk",
                {"fell": bool(w.get("fell")), "steps_taken": w.get("steps_taken")})]


PARTS = {"suite": part_suite, "fig2": part_fig2, "fig3": part_fig3, "zmp": part_zmp, "task_switch": part_task_switch,
         "priority": part_priority, "admittance": part_admittance, "safe_area": part_safe_area}


# ----------------------------------------------------------------------------------------------- page


def write_index(out: Path, rows: list[Row], seconds: float, runs: int) -> Path:
    from ..reports.report import CSS

    e = html.escape
    failed = sum(not r.passed for r in rows)
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>cosot validation</title>"
             f"<style>{CSS}</style></head><body><h1>cosot validation</h1>"
             f"<p>{len(rows)} figures, <b class='{'fail' if failed else 'pass'}'>{failed} failed</b>; "
             f"{runs} runs made by <code>cosot validate</code> in {seconds:.0f} s. "
             "Each row links to the report of the run it was measured on.</p>",
             "<table class='validate'><tr><th>paper figure</th><th>paper's value</th><th>cosot's value</th>"
             "<th>threshold</th><th>pass</th></tr>"]
    for r in rows:
        parts.append(f"<tr data-part='{e(r.part)}' data-values='{e(json.dumps(r.values))}'>"
                     f"<td><a href='{e(r.run)}/report.html'>{e(r.figure)}</a></td><td>{e(r.paper)}</td>"
                     f"<td>{e(r.cosot)}</td><td>{e(r.threshold)}</td>"
                     f"<td class='{'pass' if r.passed else 'fail'}'>{'pass' if r.passed else 'FAIL'}</td></tr>")
    parts.append("</table>")
    for r in rows:
        if r.image:
            parts.append(f"<figure data-part='{e(r.part)}'><img src='{e(r.image)}' alt='{e(r.figure)}' "
                         f"style='max-width: 100%'><figcaption>{e(r.figure)}</figcaption></figure>")
    parts.append("</body></html>\n")
    path = out / "index.html"
    path.write_text("".join(parts))
    (out / "validate.json").write_text(json.dumps({"rows": [asdict(r) for r in rows], "seconds": seconds},
                                                  indent=2) + "\n")
    return path


def run_validation(out: Path, only: list[str] | None = None, log=print) -> tuple[list[Row], Path]:
    names = only or list(PARTS)
    unknown = [n for n in names if n not in PARTS]
    if unknown:
        raise KeyError(f"unknown part {', '.join(unknown)} (known: {', '.join(PARTS)})")
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("MPLBACKEND", "Agg")
    runs = Runs(out, log)
    t0 = time.perf_counter()
    rows: list[Row] = []
    for name in names:
        log(f"{name}:")
        rows += PARTS[name](runs)
    return rows, write_index(out, rows, time.perf_counter() - t0, len(runs.done))
