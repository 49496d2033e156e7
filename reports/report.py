"""A run folder's validation report: one self-contained HTML file (``report.html``) and PNG copies of its
figures (``figures/*.png``), written from the run folder alone (traces, ``summary.json``, ``graph.dot``).

The page opens from ``file://`` with no network and no server: the figures are matplotlib's SVG inlined
(text kept as text, each figure's ids salted by its name so that several SVGs share one page), the system
graph is Graphviz' ``dot -Tsvg`` of the ``graph.dot`` the run wrote (orchestrator/graph.py), and the only
script is a few lines that mark each figure with how much it drew (``data-drawn``), for the browser tests.

Sections: what ran (system, status, master, step, versions), the system graph, the time per component,
the events on a timeline, the table of figures (summary.json's ``walking`` figures, each with its
threshold and pass or fail: :data:`WALKING_CHECKS`), then the figures the traces allow: ZMP measured and
reference in x and y with the support polygon, CoM against its reference, the footprints planned and
achieved seen from above, the swing-foot height, each task's error by priority level, wrist or hand
forces and the admittance's displacement, the plant's contacts; with none of those, every recorded port.
"""

from __future__ import annotations

import html
import io
import json
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..models.robot import talos

REPORT = "report.html"
FIGURES = "figures"
GRAPH = "graph.dot"
MAX_POINTS = 1500
"""a plotted line keeps at most this many samples (every k-th): the page stays small"""


@dataclass(frozen=True)
class Check:
    key: str            # in summary.json's "walking"
    label: str
    op: str             # "<=", ">=", "=="
    threshold: object
    unit: str           # how it is shown: "mm", "rad", "" (as is)
    why: str

    def passed(self, value) -> bool:
        if value is None:
            return False
        if self.op == "==":
            return value == self.threshold
        return value <= self.threshold if self.op == "<=" else value >= self.threshold


WALKING_CHECKS = (
    Check("fell", "the robot fell", "==", False, "", "a walk ends standing"),
    Check("steps_taken", "steps taken (landings the contacts show)", ">=", 1, "", "it walked"),
    Check("zmp_rms_x", "ZMP RMS error x (measured - reference)", "<=", 0.02, "mm",
          "paper 001 VI-B, Fig. 5e/6: the real ZMP within about 2 cm of the reference"),
    Check("zmp_rms_y", "ZMP RMS error y (measured - reference)", "<=", 0.02, "mm", "paper 001 VI-B, Fig. 5e/6"),
    Check("zmp_margin_min", "smallest ZMP margin inside the support polygon (every sample with a sole in "
          "contact)", ">=", 0.005, "mm",
          "at least 5 mm inside the soles in contact at all times (the walking issue's bound, #12)"),
    Check("worst_footprint_error", "worst footprint position error", "<=", 0.01, "mm", "feet land within 1 cm"),
    Check("worst_footprint_yaw_error", "worst footprint yaw error", "<=", 0.01, "rad", "feet land within 10 mrad"),
)
"""the table of figures: each walking figure of summary.json with its threshold"""


def show(value, unit: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value).lower() if isinstance(value, bool) else str(value)
    if unit == "mm":
        return f"{1e3 * value:.2f} mm"
    if unit == "rad":
        return f"{value:.4f} rad"
    if isinstance(value, int):
        return str(value)
    return f"{value:.4g}"


# ---------------------------------------------------------------------------------------------- traces


class Traces:
    """The traces of a run folder as columns: ``t["robot.zmp[1]"]``, ``t.port("robot", "zmp", 2)``."""

    def __init__(self, folder: Path, table=None):
        if table is None:
            from .traces import read_table

            table = read_table(folder)
        if table is not None:
            self.columns = {n: table.column(n).to_numpy() for n in table.column_names}
        else:
            self.columns = {"time": np.empty(0)}
        self.time = self.columns.get("time", np.empty(0))

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def has(self, comp: str, port: str, size: int = 1) -> bool:
        if size == 1 and f"{comp}.{port}" in self.columns:
            return True
        return all(f"{comp}.{port}[{i}]" in self.columns for i in range(1, size + 1))

    def port(self, comp: str, port: str, size: int = 1) -> np.ndarray:
        if size == 1 and f"{comp}.{port}" in self.columns:
            return self.columns[f"{comp}.{port}"][:, None]
        return np.column_stack([self.columns[f"{comp}.{port}[{i}]"] for i in range(1, size + 1)])

    def components_with(self, port: str, size: int = 1) -> list[str]:
        comps = sorted({n.partition(".")[0] for n in self.columns if "." in n})
        return [c for c in comps if self.has(c, port, size)]

    def ports(self) -> dict[str, list[str]]:
        """'comp.port' -> its columns, in the traces' order."""
        out: dict[str, list[str]] = {}
        for n in self.columns:
            if n != "time":
                out.setdefault(re.sub(r"\[\d+\]$", "", n), []).append(n)
        return out


def _stride(n: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / MAX_POINTS))))


def _yaw(q_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = q_wxyz.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _soles(feet: np.ndarray, sole=talos.SOLE_SIZE) -> np.ndarray:
    """[samples, 4, xy] corners of sole rectangles at foot poses [samples, 7]."""
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * np.array(sole) / 2
    yaw = _yaw(feet[:, 3:7])
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    return feet[:, None, :2] + np.stack([c * half[:, 0] - s * half[:, 1], s * half[:, 0] + c * half[:, 1]], axis=2)


# --------------------------------------------------------------------------------------------- figures


def _figure(rows: int = 1, cols: int = 1, height: float = 2.6, width: float = 9.0, left: float = 0.85, **kw):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=(width, height * rows), squeeze=False, **kw)
    # margins in inches, set once: a tight layout would draw every figure once more (a third of the time)
    total = height * rows
    fig.subplots_adjust(left=left / width, right=1 - 0.2 / width, bottom=0.5 / total, top=1 - 0.15 / total,
                        hspace=0.35 * 2.6 / height if rows > 1 else 0.2)
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    return fig, axes


def _walkers(t: Traces) -> tuple[str | None, str | None]:
    pg = next(iter(t.components_with("zmp_ref", 2)), None)
    robot = next((c for c in t.components_with("zmp", 2) if t.has(c, "left_foot_pose", 7)), None) or \
        next(iter(t.components_with("zmp", 2)), None)
    return pg, robot


def fig_zmp(t: Traces):
    pg, robot = _walkers(t)
    if pg is None and robot is None:
        return None
    s = _stride(len(t.time))
    time = t.time[s]
    fig, axes = _figure(2, 1, sharex=True)
    band = None
    if robot is not None and t.has(robot, "left_foot_pose", 7) and t.has(robot, "right_foot_pose", 7) \
            and t.has(robot, "contacts", 2):
        corners = [_soles(t.port(robot, f"{side}_foot_pose", 7)) for side in ("left", "right")]
        on = t.port(robot, "contacts", 2) > 0.5
        band, what = (corners, on), "support polygon (soles in contact)"
    elif pg is not None and t.has(pg, "left_foot_ref", 7) and t.has(pg, "right_foot_ref", 7):
        feet = [t.port(pg, f"{side}_foot_ref", 7) for side in ("left", "right")]
        band = ([_soles(f) for f in feet], np.column_stack([f[:, 2] < 1e-6 for f in feet]))
        what = "support polygon (planned soles on the ground)"
    for k, (ax, axis) in enumerate(zip(axes[:, 0], "xy")):
        if band is not None:
            corners, on = band
            lo = np.full(len(t.time), np.inf)
            hi = np.full(len(t.time), -np.inf)
            for c, o in zip(corners, on.T):
                lo = np.where(o, np.minimum(lo, c[:, :, k].min(axis=1)), lo)
                hi = np.where(o, np.maximum(hi, c[:, :, k].max(axis=1)), hi)
            ok = np.isfinite(lo) & np.isfinite(hi)
            ax.fill_between(time, np.where(ok, lo, np.nan)[s], np.where(ok, hi, np.nan)[s], color="tab:green",
                            alpha=0.18, lw=0, label=what)
        if pg is not None:
            ax.plot(time, t.port(pg, "zmp_ref", 2)[s, k], color="tab:blue", lw=1.2, label=f"{pg}.zmp_ref (reference)")
            if t.has(pg, "zmp_ideal", 2):
                ax.plot(time, t.port(pg, "zmp_ideal", 2)[s, k], color="tab:gray", lw=0.8, ls="--",
                        label=f"{pg}.zmp_ideal")
        if robot is not None:
            ax.plot(time, t.port(robot, "zmp", 2)[s, k], color="tab:red", lw=0.9, label=f"{robot}.zmp (measured)")
        ax.set_ylabel(f"ZMP {axis} [m]")
    axes[0, 0].legend(loc="upper left", fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def fig_com(t: Traces):
    pg, robot = _walkers(t)
    refs = [c for c in (pg,) if c is not None and t.has(c, "com", 3)]
    meas = [c for c in t.components_with("com", 3) if c not in refs]
    if not refs and not meas:
        return None
    s = _stride(len(t.time))
    fig, axes = _figure(3, 1, height=1.9, sharex=True)
    for k, ax in enumerate(axes[:, 0]):
        for c in refs:
            ax.plot(t.time[s], t.port(c, "com", 3)[s, k], color="tab:blue", lw=1.2, label=f"{c}.com (reference)")
        for c in t.components_with("com_cmd", 3):
            ax.plot(t.time[s], t.port(c, "com_cmd", 3)[s, k], color="tab:orange", lw=0.8, ls="--",
                    label=f"{c}.com_cmd")
        for c in meas:
            ax.plot(t.time[s], t.port(c, "com", 3)[s, k], color="tab:red", lw=0.9, label=f"{c}.com (measured)")
        ax.set_ylabel(f"CoM {'xyz'[k]} [m]")
    axes[0, 0].legend(loc="upper left", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def _rests(feet: np.ndarray) -> list[int]:
    """The last sample of each stretch where a planned foot rests on the ground at one place."""
    grounded = feet[:, 2] < 1e-6
    out = []
    for i in range(len(feet)):
        last = i == len(feet) - 1 or not grounded[i + 1] or np.any(np.abs(feet[i + 1, :2] - feet[i, :2]) > 1e-9)
        if grounded[i] and last:
            out.append(i)
    return out


def fig_footprints(t: Traces):
    pg, robot = _walkers(t)
    if pg is None or not (t.has(pg, "left_foot_ref", 7) and t.has(pg, "right_foot_ref", 7)):
        return None
    from matplotlib.patches import Polygon

    fig, axes = _figure(1, 1, height=4.2)
    ax = axes[0, 0]
    ax.set_aspect("equal", adjustable="datalim")
    for side, color in (("left", "tab:blue"), ("right", "tab:orange")):
        planned = t.port(pg, f"{side}_foot_ref", 7)
        rests = _rests(planned)
        for n, i in enumerate(rests):
            ax.add_patch(Polygon(_soles(planned[i:i + 1])[0], closed=True, fill=False, ec=color, lw=1.2,
                                 label=f"{side} planned" if n == 0 else None))
        if robot is not None and t.has(robot, f"{side}_foot_pose", 7):
            actual = t.port(robot, f"{side}_foot_pose", 7)
            for n, i in enumerate(rests):
                ax.add_patch(Polygon(_soles(actual[i:i + 1])[0], closed=True, fill=True, fc=color, alpha=0.25,
                                     ec="none", label=f"{side} achieved" if n == 0 else None))
    s = _stride(len(t.time))
    ax.plot(t.port(pg, "zmp_ref", 2)[s, 0], t.port(pg, "zmp_ref", 2)[s, 1], color="tab:gray", lw=0.7,
            label="ZMP reference")
    if robot is not None and t.has(robot, "com", 3):
        ax.plot(t.port(robot, "com", 3)[s, 0], t.port(robot, "com", 3)[s, 1], color="tab:red", lw=0.9,
                label="CoM measured")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper left", fontsize=7, ncol=3)
    return fig


def fig_swing(t: Traces):
    pg, robot = _walkers(t)
    if pg is None or not t.has(pg, "left_foot_ref", 7):
        return None
    s = _stride(len(t.time))
    fig, axes = _figure(1, 1)
    ax = axes[0, 0]
    for side, color in (("left", "tab:blue"), ("right", "tab:orange")):
        ax.plot(t.time[s], t.port(pg, f"{side}_foot_ref", 7)[s, 2], color=color, lw=1.2, label=f"{side} planned")
        if robot is not None and t.has(robot, f"{side}_foot_pose", 7):
            ax.plot(t.time[s], t.port(robot, f"{side}_foot_pose", 7)[s, 2], color=color, lw=0.8, ls="--",
                    label=f"{side} achieved")
    ax.set_ylabel("sole height [m]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper left", fontsize=7, ncol=4)
    return fig


def fig_modification(t: Traces):
    """A pattern generator's on-line modification (paper 001 III-B): its status and time shift, when one
    happened."""
    pg, _ = _walkers(t)
    if pg is None or not (t.has(pg, "time_shift") and t.has(pg, "modification_status")):
        return None
    shift, status = t.port(pg, "time_shift")[:, 0], t.port(pg, "modification_status")[:, 0]
    if not (np.any(shift != 0) or np.any(status != 0)):
        return None
    s = _stride(len(t.time))
    fig, axes = _figure(2, 1, height=2.0, sharex=True)
    axes[0, 0].step(t.time[s], status[s], where="post", color="tab:purple", lw=1.0)
    axes[0, 0].set_ylabel(f"{pg}.modification_status", fontsize=7)
    axes[1, 0].step(t.time[s], shift[s], where="post", color="tab:purple", lw=1.0)
    axes[1, 0].set_ylabel("time shift [s]")
    if t.has(pg, "zmp_ideal", 2):
        ax = axes[1, 0].twinx()
        ax.plot(t.time[s], (t.port(pg, "zmp_ref", 2) - t.port(pg, "zmp_ideal", 2))[s, 1], color="tab:gray", lw=0.8)
        ax.set_ylabel("ZMP_y - ZMP_ideal,y [m]", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def fig_tasks(t: Traces):
    comps = [c for c in t.components_with("task_errors[1]") if True] or \
        sorted({n.partition(".")[0] for n in t.columns if ".task_errors[" in n})
    if not comps:
        return None
    s = _stride(len(t.time))
    fig, axes = _figure(len(comps), 1, height=3.0)
    for ax, comp in zip(axes[:, 0], comps):
        n = 1
        while f"{comp}.task_errors[{n}]" in t:
            values = np.abs(t[f"{comp}.task_errors[{n}]"][s])
            ax.plot(t.time[s], np.maximum(values, 1e-12), lw=1.0, label=f"level {n}")
            n += 1
        ax.set_yscale("log")
        ax.set_ylabel(f"{comp}: |e_i|")
        ax.legend(loc="upper right", fontsize=7, ncol=7, title="priority (1 highest)", title_fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def fig_forces(t: Traces):
    wrenches = [p for p in t.ports() if re.search(r"(hand|wrist)_wrench$|^[^.]+\.wrench$", p)
                and f"{p}[3]" in t]
    moves = [p for p in t.ports() if p.endswith(".displacement") and f"{p}[3]" in t]
    if not wrenches and not moves:
        return None
    s = _stride(len(t.time))
    fig, axes = _figure(2 if wrenches and moves else 1, 1, sharex=True)
    row = 0
    if wrenches:
        ax = axes[row, 0]
        for p in wrenches:
            for k in range(3):
                ax.plot(t.time[s], t[f"{p}[{k + 1}]"][s], lw=0.9, label=f"{p} f{'xyz'[k]}")
        ax.set_ylabel("force [N]")
        ax.legend(loc="upper left", fontsize=7, ncol=3)
        row += 1
    if moves:
        ax = axes[row, 0]
        for p in moves:
            for k in range(3):
                ax.plot(t.time[s], t[f"{p}[{k + 1}]"][s], lw=0.9, label=f"{p} {'xyz'[k]}")
        ax.set_ylabel("displacement [m]")
        ax.legend(loc="upper left", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def fig_contacts(t: Traces):
    robots = t.components_with("contacts", 2)
    if not robots:
        return None
    robot = robots[0]
    s = _stride(len(t.time))
    forces = [side for side in ("left", "right") if t.has(robot, f"{side}_foot_wrench", 6)]
    fig, axes = _figure(2 if forces else 1, 1, height=2.2, sharex=True)
    ax = axes[0, 0]
    for k, (side, color) in enumerate((("left", "tab:blue"), ("right", "tab:orange"))):
        ax.step(t.time[s], t.port(robot, "contacts", 2)[s, k] + 1.2 * k, where="post", color=color, lw=1.0,
                label=f"{side} sole in contact")
    ax.set_yticks([0, 1, 1.2, 2.2], ["off", "on", "off", "on"])
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    if forces:
        ax = axes[1, 0]
        for side, color in zip(forces, ("tab:blue", "tab:orange")):
            ax.plot(t.time[s], t.port(robot, f"{side}_foot_wrench", 6)[s, 2], color=color, lw=0.9,
                    label=f"{side} ankle fz")
        ax.set_ylabel("normal force [N]")
        ax.legend(loc="upper left", fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def fig_signals(t: Traces, limit: int = 8):
    """Every recorded port (the first ``limit``), when no other figure applies."""
    ports = list(t.ports().items())[:limit]
    if not ports or len(t.time) == 0:
        return None
    s = _stride(len(t.time))
    fig, axes = _figure(len(ports), 1, height=1.8, sharex=True)
    for ax, (port, cols) in zip(axes[:, 0], ports):
        for c in cols[:8]:
            ax.plot(t.time[s], t[c][s], lw=0.9, label=c.rpartition(".")[2])
        ax.set_ylabel(port, fontsize=7)
        ax.legend(loc="upper right", fontsize=6, ncol=4)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


FIGURE_KINDS = (
    ("zmp", "ZMP: measured and reference, with the support polygon", fig_zmp),
    ("com", "CoM against its reference", fig_com),
    ("footprints", "Footprints seen from above: planned and achieved", fig_footprints),
    ("swing", "Swing-foot height", fig_swing),
    ("modification", "On-line footprint modification: status, time shift and the orthogonal ZMP", fig_modification),
    ("tasks", "Task errors by priority level", fig_tasks),
    ("forces", "Wrist forces and the admittance's displacement", fig_forces),
    ("contacts", "Plant contacts", fig_contacts),
)


def fig_timing(summary: dict):
    per = summary.get("wall_time_per_component") or {}
    if not per:
        return None
    fig, axes = _figure(1, 1, height=0.45 * len(per) + 1.0, width=7.0, left=1.3)
    ax = axes[0, 0]
    names = list(per)[::-1]
    ax.barh(names, [per[n] for n in names], color="tab:blue")
    ax.set_xlabel("wall time in the step loop (set + doStep + get) [s]")
    return fig


def fig_events(summary: dict):
    events = summary.get("events") or {}
    start = summary.get("start_time", 0.0)
    stop = start + summary.get("simulated_time", 0.0)
    fig, axes = _figure(1, 1, height=0.5 * max(1, len(events)) + 1.0, left=2.2)
    ax = axes[0, 0]
    for k, (name, times) in enumerate(events.items()):
        ax.plot(times, [k] * len(times), "v", color="tab:red", ms=9)
        for x in times:
            ax.annotate(f"{x:.3f} s", (x, k), textcoords="offset points", xytext=(6, 4), fontsize=7)
    ax.set_yticks(range(len(events)), list(events) or [])
    ax.set_ylim(-0.7, max(1, len(events)) - 0.3)
    ax.set_xlim(start, max(stop, start + 1e-9))
    ax.set_xlabel("simulated time [s]")
    return fig


# ------------------------------------------------------------------------------------------------ page


def _svg(fig, name: str, png: Path | None) -> str:
    import matplotlib
    import matplotlib.pyplot as plt

    with matplotlib.rc_context({"svg.hashsalt": name, "svg.fonttype": "none"}):
        buf = io.StringIO()
        fig.savefig(buf, format="svg")
    if png is not None:
        fig.savefig(png, format="png", dpi=90)
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg"):]


def graph_svg(folder: Path) -> str | None:
    """The system graph (``graph.dot`` of the run folder) as SVG through Graphviz' dot; None without one."""
    dot = folder / GRAPH
    if not dot.exists():
        return None
    binary = shutil.which("dot")
    if binary is None:
        return f"<pre class='dot'>{html.escape(dot.read_text())}</pre><p>(Graphviz' dot is not installed)</p>"
    out = subprocess.run([binary, "-Tsvg", str(dot)], capture_output=True, text=True, timeout=30)
    if out.returncode != 0:
        return f"<pre class='dot'>{html.escape(dot.read_text())}</pre><p>dot: {html.escape(out.stderr)}</p>"
    return out.stdout[out.stdout.index("<svg"):]


CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1000px;padding:1em 2em;
color:#222}
h1{font-size:1.5em;margin-bottom:0.2em} h2{font-size:1.15em;border-bottom:1px solid #ddd;padding-bottom:0.2em;
margin-top:1.6em}
table{border-collapse:collapse;font-size:0.9em} td,th{border:1px solid #ddd;padding:0.25em 0.6em;text-align:left}
th{background:#f4f4f4} td.num{text-align:right;font-variant-numeric:tabular-nums}
.pass{color:#18794e;font-weight:600} .fail{color:#c0262d;font-weight:600}
figure{margin:0.8em 0} figure svg{max-width:100%;height:auto} figcaption{font-size:0.85em;color:#555}
.graph svg{max-width:100%;height:auto} .status-ok{color:#18794e} .status-error,.status-interrupted,.status-fell{color:#c0262d}
pre{background:#f7f7f7;padding:0.5em;overflow:auto;font-size:0.8em}
"""

SCRIPT = """
for (const f of document.querySelectorAll('figure.plot, div.graph')) {
  const svg = f.querySelector('svg');
  let n = 0;
  if (svg) for (const e of svg.querySelectorAll('path, polygon, polyline, line, rect, ellipse, text')) {
    const b = e.getBBox(); if (b.width > 0 || b.height > 0) n++; }
  f.dataset.drawn = String(n);
}
document.body.dataset.ready = '1';
"""


def _row(cells: list[str], tag: str = "td") -> str:
    return "<tr>" + "".join(c if c.startswith("<t") else f"<{tag}>{c}</{tag}>" for c in cells) + "</tr>"


def checks_rows(walking: dict) -> list[tuple[Check, object, bool]]:
    return [(c, walking.get(c.key), c.passed(walking.get(c.key))) for c in WALKING_CHECKS if c.key in walking]


def write_report(folder: str | Path, out: str | Path | None = None, table=None, pngs: bool = True) -> Path:
    """Write ``report.html`` (or ``out``) for a run folder, and its figures as ``figures/<name>.png``."""
    import matplotlib

    matplotlib.use("Agg")
    folder = Path(folder)
    out = Path(out) if out is not None else folder / REPORT
    summary = json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").exists() else {}
    t = Traces(folder, table)
    png_dir = folder / FIGURES
    if pngs:
        png_dir.mkdir(exist_ok=True)
    e = html.escape
    name = summary.get("system", folder.name)
    status = summary.get("status", "?")
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>cosot report: {e(name)}</title>"
             f"<style>{CSS}</style></head><body>",
             f"<h1>{e(name)}</h1><p>run folder <code>{e(str(folder))}</code>, status "
             f"<b class='status-{e(status)}'>{e(status)}</b>" +
             (f" (FELL at t = {summary['fell']['time']:.3f} s)" if summary.get("fell") else "") +
             (f": {e(str(summary.get('error')))}"
                                                                   if summary.get("error") else "") + "</p>"]
    # what ran
    ran = [("config", summary.get("config")), ("master", summary.get("master")), ("macro step [s]", summary.get("step")),
           ("order", ", ".join(summary.get("order") or [])), ("step loop", summary.get("step_loop")),
           ("start, stop [s]", f"{summary.get('start_time')}, {summary.get('stop_time')}"),
           ("simulated [s]", summary.get("simulated_time")), ("wall time [s]", summary.get("wall_time")),
           ("real-time factor", summary.get("real_time_factor")), ("recording id", summary.get("recording_id"))]
    ran += [(f"version: {k}", v) for k, v in (summary.get("versions") or {}).items()]
    parts.append("<h2 id='ran'>What ran</h2><table class='ran'>" +
                 "".join(_row([e(k), e(show(v, "") if isinstance(v, float) else str(v))]) for k, v in ran
                         if v is not None) + "</table>")
    graph = graph_svg(folder)
    parts.append("<h2 id='graph'>System graph</h2>" +
                 (f"<div class='graph'>{graph}</div>" if graph else "<p>no graph.dot in the run folder</p>"))
    # time per component
    per = summary.get("wall_time_per_component") or {}
    parts.append("<h2 id='timing'>Time per component</h2><table class='timing'>" + _row(
        ["component", "wall time [s]", "share of the step loop"], "th") + "".join(
        _row([e(k), f"<td class='num'>{v:.4f}</td>",
              f"<td class='num'>{100 * v / summary['wall_time_loop']:.1f} %</td>" if summary.get("wall_time_loop")
              else "-"]) for k, v in per.items()) + "</table>")
    for key, label in (("wall_time_master", "the master itself in the loop"), ("wall_time_setup", "set-up")):
        if summary.get(key) is not None:
            parts.append(f"<p>{label}: {summary[key]:.4f} s</p>")
    fig = fig_timing(summary)
    if fig is not None:
        parts.append(_plot("timing", "Wall time per component", fig, png_dir if pngs else None))
    # events
    events = summary.get("events") or {}
    parts.append("<h2 id='events'>Events</h2>")
    if events:
        parts.append("<table class='events'>" + _row(["event", "fired at [s]"], "th") + "".join(
            _row([e(k), ", ".join(f"{x:.4f}" for x in v) or "never"]) for k, v in events.items()) + "</table>")
    else:
        parts.append("<p>no events in this system</p>")
    parts.append(_plot("events", "Events on the simulated timeline", fig_events(summary), png_dir if pngs else None))
    # the table of figures
    walking = summary.get("walking")
    if walking:
        parts.append("<h2 id='checks'>Figures and thresholds</h2><table class='checks'>" + _row(
            ["figure", "value", "threshold", "pass", "why"], "th"))
        for c, value, ok in checks_rows(walking):
            raw = json.dumps(value)
            parts.append(_row([e(c.label), f"<td class='num value' data-key='{e(c.key)}' data-value='{e(raw)}'>"
                               f"{e(show(value, c.unit))}</td>",
                               e(f"{c.op} {show(c.threshold, c.unit)}"),
                               f"<td class='{'pass' if ok else 'fail'}'>{'pass' if ok else 'FAIL'}</td>", e(c.why)]))
        parts.append("</table>")
        extra = {k: v for k, v in walking.items() if k not in {c.key for c in WALKING_CHECKS}}
        if extra:
            parts.append("<p>" + ", ".join(f"{e(k)}: <span data-key='{e(k)}' data-value='{e(json.dumps(v))}'>"
                                           f"{e(show(v, 'mm' if isinstance(v, float) else ''))}</span>"
                                           for k, v in extra.items()) + "</p>")
    # figures
    parts.append("<h2 id='figures'>Figures</h2>")
    drawn = 0
    for key, title, make in FIGURE_KINDS:
        fig = make(t)
        if fig is not None:
            parts.append(_plot(key, title, fig, png_dir if pngs else None))
            drawn += 1
    if drawn == 0:
        fig = fig_signals(t)
        if fig is not None:
            parts.append(_plot("signals", "Recorded signals", fig, png_dir if pngs else None))
        else:
            parts.append("<p>nothing recorded</p>")
    if summary.get("status") not in (None, "ok") and summary.get("log"):
        parts.append(f"<h2>FMU log</h2><pre>{e(str(summary.get('log')))}</pre>")
    parts.append(f"<script>{SCRIPT}</script></body></html>\n")
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text("".join(parts))
    tmp.replace(out)
    return out


def _plot(key: str, title: str, fig, png_dir: Path | None) -> str:
    svg = _svg(fig, key, None if png_dir is None else png_dir / f"{key}.png")
    return f"<figure class='plot' id='fig-{key}'>{svg}<figcaption>{html.escape(title)}</figcaption></figure>"


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m cosot.reports.report", description="write a run folder's report")
    p.add_argument("folder", type=Path)
    p.add_argument("-o", "--output", type=Path)
    args = p.parse_args(argv)
    print(write_report(args.folder, args.output))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
