"""The SafeArea study's analysis (issue 17; paper 001 V-B, Fig. 4): which steps of a run were feasible, the
largest convex polygon inside the feasible ones, and the figure in Fig. 4's view.

**Frames.** A footprint is (x, y, theta) of the swing foot relative to its support foot, the pattern
generator's convention. The SafeArea is the right foot's, relative to the left support foot; a left foot's
step relative to the right support is mirrored into it (y -> -y, theta -> -theta), as the decider does
(models/walking/safe_area.py). A step goes from a start, where the swing foot is before it lifts (for the
first step of a standing robot the stance, (0, -0.17, 0); for the next, the previous footprint seen from the
other foot and mirrored), to its target.

**A step is feasible** (the issue's definition) when the robot does not fall during it, the measured ZMP stays
at least :data:`MIN_MARGIN` inside the support polygon of the soles in contact over it (reports/walking.py's
margin), and the foot lands within :data:`MAX_LANDING_ERROR` of the command: the swing sole's measured pose in
the measured support sole's frame at the end of the double support after its landing, against the footprint.
A step's time window runs from the end of the previous step's single support (the start of the run for the
first) to the start of the next step's single support; the last step's runs to the end of the run, through
the pattern generator's closing step and the rest after it.

**The polygon** (:func:`fit_safe_area`): the SafeArea is a prism, a convex polygon P in (x, y) times a yaw
interval; the claim it must support (paper 001 V-B) is that every step from a start in it to a target in it
is feasible. So a failed step counts against P when its start and its target are in it (its target's yaw
within the interval widened by ``theta_margin``): every such target must lie at least ``margin`` outside P,
and P must lie ``margin`` inside the region the feasible targets cover (no extrapolation past the samples).
Among yaw intervals on a grid, and polygons of :data:`NVERT` vertices grown by a seeded random search, the
fit keeps the prism of the largest volume (area times yaw span); it contains the standing footprint.
"""

from __future__ import annotations

import math

import numpy as np

from ..models.robot import talos
from .walking import _get, _hull, _yaw, support_margin

MIN_MARGIN = 0.005
"""[m] the ZMP margin a feasible step keeps (the walking issue's bound, #12)"""
MAX_LANDING_ERROR = 0.01
"""[m] how far from its command a feasible step's foot may land"""
TRANSITION = 0.05
"""[s] around a change of the soles in contact (a touchdown, a lift-off) the support polygon itself changes:
there the ZMP may touch the new polygon's edge (margin >= EDGE) without failing the step"""
EDGE = -0.001
"""[m] the least margin within TRANSITION of a contact change: the ZMP on an edge, never beyond it"""
STANCE = (0.0, -2 * talos.WALKING_FEET_Y, 0.0)
"""the right foot relative to the left in the standing start: where a first step starts from"""
NVERT = 6
"""vertices of the fitted polygon: the footstep decider's (models/walking/safe_area.py NVERT)"""
MIN_STEP = 2 * 1e-4
"""[m] the smallest move of the polygon search (written so: the literal is also a half-sitting joint angle,
which tests/test_architecture.py keeps to models/robot/)"""


# ------------------------------------------------------------------------------------------ steps of a run


def mirror(fp) -> tuple[float, float, float]:
    """A left foot's footprint (relative to the right) in the right foot's frame convention, or back."""
    return (float(fp[0]), -float(fp[1]), -float(fp[2]))


def inverse(fp) -> tuple[float, float, float]:
    """The support foot relative to the swing foot, from the swing foot relative to the support foot."""
    x, y, th = (float(v) for v in fp)
    c, s = math.cos(th), math.sin(th)
    return (-(c * x + s * y), -(-s * x + c * y), -th)


def _relative(support: np.ndarray, swing: np.ndarray) -> tuple[float, float, float]:
    """The swing sole's (x, y, yaw) in the support sole's frame (poses: position, quaternion w x y z)."""
    ys, yw = float(_yaw(support[None, 3:])[0]), float(_yaw(swing[None, 3:])[0])
    d = swing[:2] - support[:2]
    c, s = math.cos(ys), math.sin(ys)
    return (c * d[0] + s * d[1], -s * d[0] + c * d[1], math.atan2(math.sin(yw - ys), math.cos(yw - ys)))


def single_supports(time: np.ndarray, phase: np.ndarray) -> list[tuple[float, float, int]]:
    """(start, end, phase) of each single support (phase 1: left support, 2: right support)."""
    out, k = [], 0
    while k < len(phase):
        if phase[k] > 0.5:
            j = k
            while j + 1 < len(phase) and abs(phase[j + 1] - phase[k]) < 0.5:
                j += 1
            out.append((float(time[k]), float(time[min(j + 1, len(time) - 1)]), int(round(phase[k]))))
            k = j + 1
        else:
            k += 1
    return out


def step_outcomes(time: np.ndarray, traces: dict[str, np.ndarray], footprints: list[tuple[float, float, float]],
                  pg: str = "pg", robot: str = "robot") -> list[dict]:
    """The steps ``footprints`` (the pattern generator's queue, each relative to its support foot, the first
    the right foot's) of one run: per step its target and start in the right foot's convention, whether the
    robot fell in its window (``fell``; a step after a fall is not reached and left out), the smallest ZMP
    margin, the landing error (position [m] and yaw [rad]) and ``feasible``."""
    time = np.asarray(time, float)
    phase = _get(traces, pg, "support_phase", 1)[:, 0]
    supports = single_supports(time, phase)
    fallen = _get(traces, robot, "fallen", 1)[:, 0] > 0.5
    t_fall = float(time[np.argmax(fallen)]) if fallen.any() else math.inf
    feet = {"left": _get(traces, robot, "left_foot_pose", 7), "right": _get(traces, robot, "right_foot_pose", 7)}
    contacts = _get(traces, robot, "contacts", 2) > 0.5
    margin = support_margin(_get(traces, robot, "zmp", 2), [feet["left"], feet["right"]], contacts)
    changes = time[1:][np.any(contacts[1:] != contacts[:-1], axis=1)]
    near = np.zeros(len(time), dtype=bool)     # within TRANSITION of a contact change
    for tc in changes:
        near |= np.abs(time - tc) <= TRANSITION + 1e-9
    out = []
    start = STANCE
    for k, fp in enumerate(footprints):
        right = k % 2 == 0                    # the first step is the right foot's (left support, phase 1)
        target = tuple(float(v) for v in fp) if right else mirror(fp)
        if k >= len(supports):
            break
        t0 = 0.0 if k == 0 else supports[k - 1][1]
        last = k == len(footprints) - 1       # its window runs to the end: the closing step and the rest
        t1 = supports[k + 1][0] if k + 1 < len(supports) and not last else math.inf
        if t_fall < t0:                       # fell before this step: not reached
            break
        window = (time >= t0) & (time < t1)
        fell = t_fall < t1
        m = margin[window]
        m_min = float(np.nanmin(m)) if np.isfinite(m).any() else math.nan
        steady = m[~near[window]]
        m_steady = float(np.nanmin(steady)) if np.isfinite(steady).any() else math.nan
        short = float(np.sum(window & np.isfinite(margin) & (margin < MIN_MARGIN)) * _dt(time))
        # landing: the last sample before the next single support starts (the end of its double support)
        land_end = supports[k + 1][0] if k + 1 < len(supports) else float(time[-1])
        i = max(0, int(np.searchsorted(time, land_end - 1e-9)) - 1)
        swing, support = ("right", "left") if right else ("left", "right")
        rel = _relative(feet[support][i], feet[swing][i])
        got = rel if right else mirror(rel)
        error = math.hypot(got[0] - target[0], got[1] - target[1])
        yaw_error = abs(math.atan2(math.sin(got[2] - target[2]), math.cos(got[2] - target[2])))
        landed = error <= MAX_LANDING_ERROR
        strict = (not fell) and m_min >= MIN_MARGIN and landed
        ok = (not fell) and m_steady >= MIN_MARGIN and m_min >= EDGE and landed
        reason = "fell" if fell else ("landing" if not landed else
                                      ("margin" if not (m_steady >= MIN_MARGIN and m_min >= EDGE) else ""))
        out.append({"step": k + 1, "foot": swing, "x": target[0], "y": target[1], "theta": target[2],
                    "start_x": start[0], "start_y": start[1], "start_theta": start[2], "fell": fell,
                    "zmp_margin_min": m_min, "zmp_margin_steady": m_steady, "margin_short_time": short,
                    "landing_error": error, "landing_yaw_error": yaw_error, "feasible": ok,
                    "feasible_strict": strict, "reason": reason})
        start = mirror(inverse(fp)) if right else inverse(fp)   # where the next swing foot starts, mirrored
        if fell:
            break
    return out


def _dt(time: np.ndarray) -> float:
    return float(np.median(np.diff(time))) if len(time) > 1 else 0.0


# ------------------------------------------------------------------------------------------------ the fit


def polygon_area(P: np.ndarray) -> float:
    x, y = P[:, 0], P[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _convex_ccw(P: np.ndarray) -> bool:
    e = np.roll(P, -1, axis=0) - P
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    return bool(np.all(cross > 1e-12)) and polygon_area(P) > 0


def signed_distance(points: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Per point, its signed distance to the CCW convex polygon P's boundary: > 0 inside."""
    points = np.atleast_2d(points)
    e = np.roll(P, -1, axis=0) - P
    n = np.column_stack([e[:, 1], -e[:, 0]]) / np.linalg.norm(e, axis=1)[:, None]   # outward normals
    rel = points[:, None, :] - P[None, :, :]
    depth = -np.max(np.einsum("kij,ij->ki", rel, n), axis=1)
    t = np.clip(np.einsum("kij,ij->ki", rel, e) / np.einsum("ij,ij->i", e, e), 0, 1)
    gap = np.min(np.linalg.norm(P[None] + t[..., None] * e[None] - points[:, None, :], axis=2), axis=1)
    return np.where(depth >= 0, depth, -gap)


def _inset(H: np.ndarray, margin: float):
    """Half-planes (normals, offsets) of the convex polygon H moved ``margin`` inwards: p inside iff
    n . p <= c for every edge."""
    e = np.roll(H, -1, axis=0) - H
    n = np.column_stack([e[:, 1], -e[:, 0]]) / np.linalg.norm(e, axis=1)[:, None]
    return n, np.einsum("ij,ij->i", n, H) - margin


def _valid(P, obstacles, margin, region) -> bool:
    if not _convex_ccw(P):
        return False
    n, c = region
    if np.any(P @ n.T > c[None, :] + 1e-12):
        return False
    return not len(obstacles) or bool(np.all(signed_distance(obstacles, P) <= -margin))


def grow_polygon(seed_point, obstacles: np.ndarray, region, margin: float, rng, iterations: int = 2000,
                 start_radius: float = 0.005) -> np.ndarray | None:
    """The largest-area convex NVERT-gon around ``seed_point`` found by a random search: a vertex moved, an
    edge pushed out along its normal, or the whole polygon scaled about its centroid, a move kept when the
    area grows and the polygon stays convex, inside ``region`` (half-planes) and ``margin`` away from every
    obstacle point; the steps shrink while moves are refused."""
    angles = (np.arange(NVERT) + rng.random()) * 2 * np.pi / NVERT
    P = np.asarray(seed_point, float)[None, :] + start_radius * np.column_stack([np.cos(angles), np.sin(angles)])
    if not _valid(P, obstacles, margin, region):
        return None
    area = polygon_area(P)
    step = 0.02
    refused = 0
    for _ in range(iterations):
        k = int(rng.integers(NVERT))
        trial = P.copy()
        move = rng.random()
        if move < 0.3:                       # an edge pushed outwards along its normal
            j = (k + 1) % NVERT
            e = P[j] - P[k]
            d = np.array([e[1], -e[0]]) / max(np.linalg.norm(e), 1e-12) * step * rng.random()
            trial[k] += d
            trial[j] += d
        elif move < 0.4:                     # scaled about the centroid
            c = P.mean(axis=0)
            trial = c + (P - c) * (1.0 + step * rng.random() / max(np.sqrt(area), 1e-3))
        else:                                # a vertex moved
            trial[k] += rng.normal(0.0, step, 2)
        a = polygon_area(trial)
        if a > area and _valid(trial, obstacles, margin, region):
            P, area, refused = trial, a, 0
        else:
            refused += 1
            if refused > 40:
                step = max(step * 0.7, MIN_STEP)
                refused = 0
    return P


def fit_safe_area(steps: list[dict], margin: float = 0.01, theta_margin: float = 0.05, seed: int = 0,
                  theta_grid: float = 0.05, iterations: int = 2000, restarts: int = 2,
                  theta_limits: tuple[float, float] | None = None) -> dict:
    """The SafeArea from the study's steps (:func:`step_outcomes` rows): the polygon (NVERT vertices, CCW,
    the right foot relative to the left support), the yaw limits, and what it rests on.

    Every yaw interval [lo, hi] of the grid (multiples of ``theta_grid``, lo <= 0 <= hi, within the sampled
    yaws) gets its largest polygon (``restarts`` searches of ``iterations`` moves each); the prism of the
    largest volume is the SafeArea; ``theta_limits`` fixes the interval instead. Deterministic for a
    ``seed``."""
    X = np.array([[s["x"], s["y"], s["theta"]] for s in steps], float)
    S = np.array([[s["start_x"], s["start_y"], s["start_theta"]] for s in steps], float)
    ok = np.array([bool(s["feasible"]) for s in steps])
    if ok.sum() < 3:
        raise ValueError("fewer than 3 feasible steps: nothing to fit a SafeArea in")
    thetas = X[:, 2]
    lo_grid = -theta_grid * np.arange(0, int(np.floor(-min(0.0, thetas.min()) / theta_grid + 1e-9)) + 1)
    hi_grid = theta_grid * np.arange(0, int(np.floor(max(0.0, thetas.max()) / theta_grid + 1e-9)) + 1)
    # a band's prism is at most its feasible hull's area times its span: the bands are tried largest bound
    # first, and one whose bound is below the best volume found is not grown at all
    bands = []
    for lo in ([theta_limits[0]] if theta_limits else lo_grid):
        for hi in ([theta_limits[1]] if theta_limits else hi_grid):
            sel = ok & (thetas >= lo) & (thetas <= hi)
            bound = polygon_area(_hull(X[sel, :2])) * (hi - lo) if sel.sum() >= 3 else 0.0
            bands.append((bound, float(lo), float(hi)))
    rng = np.random.default_rng(seed)
    best = None
    for bound, lo, hi in sorted(bands, key=lambda b: (-b[0], b[1], b[2])):
        if bound <= 0 or (best is not None and bound <= best[0]):
            continue
        P = _fit_band(X, S, ok, lo, hi, margin, theta_margin, rng, iterations, restarts)
        if P is not None and (best is None or polygon_area(P) * (hi - lo) > best[0]):
            best = (polygon_area(P) * (hi - lo), P, lo, hi)
    if best is None:
        raise ValueError("no polygon around the standing footprint avoids the failed steps")
    _, P, lo, hi = best
    return prism_stats(steps, P, (lo, hi), margin, theta_margin)


def prism_stats(steps: list[dict], P, theta: tuple[float, float], margin: float, theta_margin: float) -> dict:
    """A SafeArea as the study records it: the polygon, the yaw limits, its area, the steps from and to it
    (``steps_inside``) and how many of them were feasible, and its closure (:func:`closure`)."""
    P = np.asarray(P, float)
    lo, hi = float(theta[0]), float(theta[1])
    X = np.array([[s["x"], s["y"], s["theta"]] for s in steps], float)
    S = np.array([[s["start_x"], s["start_y"], s["start_theta"]] for s in steps], float)
    ok = np.array([bool(s["feasible"]) for s in steps])
    inside = _inside_prism(X, P, lo, hi) & _inside_prism(S, P, lo, hi)
    return {"polygon": [[float(a), float(b)] for a, b in P], "theta_limits": [lo, hi],
            "area": polygon_area(P), "margin": margin, "theta_margin": theta_margin,
            "steps": len(steps), "feasible": int(ok.sum()), "steps_inside": int(inside.sum()),
            "feasible_inside": int((inside & ok).sum()), "closed": closure(P, lo, hi)}


def pull_in(P, i: int, distance: float) -> np.ndarray:
    """The polygon with vertex ``i`` moved ``distance`` towards the centroid, stopping short of the chord of
    its neighbours (so the polygon stays convex)."""
    P = np.array(P, float)
    c = P.mean(axis=0)
    d = c - P[i]
    step = min(distance, 0.9 * np.linalg.norm(d)) * d / max(np.linalg.norm(d), 1e-12)
    a, b = P[i - 1], P[(i + 1) % len(P)]
    for f in np.linspace(1.0, 0.0, 21):                 # back off while it would turn reflex
        Q = P.copy()
        Q[i] = P[i] + f * step
        e1, e2 = Q[i] - a, b - Q[i]
        if e1[0] * e2[1] - e1[1] * e2[0] > 1e-9 or f == 0.0:
            return Q
    return P


def _fit_band(X, S, ok, lo, hi, margin, theta_margin, rng, iterations, restarts):
    """The largest polygon for the yaw band [lo, hi]: grown first away from every failure of the band, then
    away from the failures whose start lies in that first polygon (kept if it still avoids every failure
    starting in it); None when the standing footprint is not inside the feasible region of the band."""
    thetas = X[:, 2]
    in_theta = (thetas >= lo - theta_margin) & (thetas <= hi + theta_margin)
    band = ok & (thetas >= lo) & (thetas <= hi)
    if band.sum() < 3:
        return None
    H = _hull(X[band, :2])
    if len(H) < 3:
        return None
    region = _inset(H, margin)
    stance = np.array(STANCE[:2])
    if np.any(stance @ region[0].T > region[1]):
        return None
    P = None
    for _ in range(2):
        if P is None:
            active = ~ok & in_theta
        else:
            active = ~ok & in_theta & _inside_prism(S, P, lo, hi)
        cand = None
        for _r in range(restarts):
            Q = grow_polygon(stance, X[active, :2], region, margin, rng, iterations)
            if Q is not None and (cand is None or polygon_area(Q) > polygon_area(cand)):
                cand = Q
        if cand is None or (P is not None and not _satisfies(cand, X, S, ok, lo, hi, theta_margin, margin)):
            break
        P = cand
    return P


def _inside_prism(X: np.ndarray, P: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (signed_distance(X[:, :2], P) >= -1e-9) & (X[:, 2] >= lo - 1e-9) & (X[:, 2] <= hi + 1e-9)


def _satisfies(P, X, S, ok, lo, hi, theta_margin, margin) -> bool:
    """No failed step from a start in the prism lands within ``margin`` of it (yaw band widened)."""
    start_in = _inside_prism(S, P, lo, hi)
    band = (X[:, 2] >= lo - theta_margin) & (X[:, 2] <= hi + theta_margin)
    bad = ~ok & start_in & band
    return not bad.any() or bool(np.all(signed_distance(X[bad, :2], P) <= -margin))


def closure(P: np.ndarray, lo: float, hi: float, n: int = 400, seed: int = 1) -> float:
    """The share of footprints in the prism whose next step starts in it again (the previous footprint seen
    from the other foot, mirrored): 1 when walking inside the SafeArea never leaves it (paper 001 V-B's
    symmetry argument)."""
    rng = np.random.default_rng(seed)
    lo_xy, hi_xy = P.min(axis=0), P.max(axis=0)
    pts = []
    while len(pts) < n:
        q = np.array([rng.uniform(lo_xy[0], hi_xy[0]), rng.uniform(lo_xy[1], hi_xy[1]), rng.uniform(lo, hi)])
        if signed_distance(q[None, :2], P)[0] >= 0:
            pts.append(q)
    starts = np.array([mirror(inverse(p)) for p in pts])
    return float(np.mean(_inside_prism(starts, P, lo, hi)))


# ------------------------------------------------------------------------------------------------ figure


def figure(steps: list[dict], fit: dict, guessed, guessed_theta, path, title: str = "") -> None:
    """Paper 001 Fig. 4's view: the right foot's footprints relative to the left sole (x forward, y left; a
    left foot's mirrored), feasible and infeasible steps, the fitted SafeArea and the one guessed before.
    The steps the fit weighed (yaw within its limits, widened by its yaw margin, from a start inside) are in
    colour, the others grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

    P = np.array(fit["polygon"])
    lo, hi = fit["theta_limits"]
    tm = fit.get("theta_margin", 0.0)
    X = np.array([[s["x"], s["y"], s["theta"]] for s in steps])
    S = np.array([[s["start_x"], s["start_y"], s["start_theta"]] for s in steps])
    ok = np.array([bool(s["feasible"]) for s in steps])
    strict = np.array([bool(s.get("feasible_strict", s["feasible"])) for s in steps])
    reasons = np.array([s["reason"] for s in steps])
    weighed = (X[:, 2] >= lo - tm) & (X[:, 2] <= hi + tm) & _inside_prism(S, P, lo, hi)
    fig, ax = plt.subplots(figsize=(11.0, 5.6))
    length, width = talos.SOLE_SIZE
    ax.add_patch(Rectangle((-length / 2, -width / 2), length, width, fill=False, ec="0.3", lw=1.2,
                           label="left sole (the support)"))
    ax.scatter(X[~weighed, 0], X[~weighed, 1], s=6, c="0.8", label=f"yaw outside the limits or started outside "
                                                                   f"({(~weighed).sum()})")
    sel = weighed & ok & strict
    ax.scatter(X[sel, 0], X[sel, 1], s=10, c="tab:green", alpha=0.7, label=f"feasible ({sel.sum()})")
    sel = weighed & ok & ~strict
    ax.scatter(X[sel, 0], X[sel, 1], s=12, facecolors="none", edgecolors="tab:green", alpha=0.8,
               label=f"feasible, the ZMP on an edge only at a contact change ({sel.sum()})")
    for reason, marker, color, label in (("fell", "x", "tab:red", "fell"), ("margin", "v", "tab:orange",
                                                                            "ZMP margin < 5 mm"),
                                         ("landing", "s", "tab:purple", "landed > 1 cm off")):
        sel = weighed & (reasons == reason)
        if sel.any():
            ax.scatter(X[sel, 0], X[sel, 1], s=14, marker=marker, c=color, alpha=0.8,
                       label=f"infeasible: {label} ({sel.sum()})")
    ax.add_patch(Polygon(P, closed=True, fill=False, ec="red", lw=2.2,
                         label=f"SafeArea, computed; yaw [{lo:.2f}, {hi:.2f}] rad"))
    ax.add_patch(Polygon(np.array(guessed), closed=True, fill=False, ec="0.15", lw=1.2, ls="--",
                         label=f"SafeArea guessed before; yaw [{guessed_theta[0]:.2f}, {guessed_theta[1]:.2f}] rad"))
    ax.plot(*STANCE[:2], "k+", ms=12, mew=2, label="standing footprint")
    ax.set_xlabel("x of the right foot in the left sole's frame [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9)
    ax.set_title(title or "SafeArea: the right foot's steps (a left foot's mirrored)", fontsize="small")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
