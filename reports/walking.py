"""Walking figures of a run, from its traces: steps, fall, ZMP tracking, footprint errors (paper 001 VI-B).

The pattern generator is the component with ``zmp_ref``, ``left_foot_ref``,
``right_foot_ref`` and ``support_phase``; the robot the one with ``zmp``,
``left_foot_pose``, ``right_foot_pose`` and ``fallen`` (cosot's ``pg`` and
``robot`` FMUs).
"""

from __future__ import annotations

import re

import numpy as np

from ..models.robot import talos


def _find(columns: list[str], ports: tuple[str, ...]) -> str | None:
    """The first component (in column order) with a column starting with "comp.port" for every port."""
    components = []
    for c in columns:
        m = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)\.", c)
        if m and m.group(1) not in components:
            components.append(m.group(1))
    for comp in components:  # each component once, not once per column
        if all(any(col.startswith(f"{comp}.{p}") for col in columns) for p in ports):
            return comp
    return None


def _get(traces: dict[str, np.ndarray], comp: str, port: str, size: int) -> np.ndarray:
    if size == 1 and f"{comp}.{port}" in traces:
        return np.asarray(traces[f"{comp}.{port}"])[:, None]
    return np.column_stack([traces[f"{comp}.{port}[{i}]"] for i in range(1, size + 1)])


def _yaw(quat_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


TALOS_SOLE = talos.SOLE_SIZE
"""Talos' sole (length, width) [m]: the collision boxes of the MJCF (models/robot/talos.py)."""


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _margin(point: np.ndarray, hull: np.ndarray) -> float:
    """Signed distance from point to the boundary of a CCW convex polygon: > 0 inside."""
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    depth = -float(np.max(np.einsum("ij,ij->i", point - hull, normals)))
    if depth >= 0:
        return depth
    t = np.clip(np.einsum("ij,ij->i", point - hull, edges) / np.einsum("ij,ij->i", edges, edges), 0, 1)
    return -float(np.min(np.linalg.norm(hull + t[:, None] * edges - point, axis=1)))


def support_margin(zmp: np.ndarray, feet: list[np.ndarray], contacts: np.ndarray,
                   sole: tuple[float, float] = TALOS_SOLE) -> np.ndarray:
    """Per sample, the ZMP's signed distance to the edge of the support polygon (the convex hull of
    the soles in contact, each a sole-sized rectangle at the measured foot pose, yawed); NaN with no
    foot in contact."""
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * np.array(sole) / 2
    corners = []                                   # per foot: [samples, 4 corners, xy]
    for foot in feet:
        c, s = np.cos(_yaw(foot[:, 3:])), np.sin(_yaw(foot[:, 3:]))
        corners.append(foot[:, None, :2] + np.stack([c[:, None] * half[:, 0] - s[:, None] * half[:, 1],
                                                     s[:, None] * half[:, 0] + c[:, None] * half[:, 1]], axis=2))
    out = np.full(len(zmp), np.nan)
    on = np.asarray(contacts) > 0.5
    # one sole: its rectangle is the polygon (its corners are counter-clockwise already), every such
    # sample at once; the same edges as _hull gives, so the same numbers bit for bit
    for f, c in enumerate(corners):
        alone = on[:, f] & (on.sum(axis=1) == 1)
        if alone.any():
            out[alone] = _margins(zmp[alone], c[alone])
    for touching in {tuple(row) for row in on[on.sum(axis=1) > 1]}:   # several soles: the hull of their corners
        rows = np.flatnonzero(np.all(on == touching, axis=1))
        points = np.concatenate([c[rows] for c, o in zip(corners, touching) if o], axis=1)
        out[rows] = _hull_margins(zmp[rows], points)
    return out


def _hull_margins(points: np.ndarray, sets: np.ndarray) -> np.ndarray:
    """_margin(points[k], _hull(sets[k])) for every k ([samples, n, xy] point sets), at once.

    An edge i -> j of the hull has every other point strictly on its left; with no orientation closer
    to zero than 1e-12 (the rounding of one is about 1e-17 here), that is exactly the hull _hull finds,
    and each edge gives _margin's numbers. A sample closer to degenerate (collinear corners) goes
    through _hull and _margin themselves."""
    n = sets.shape[1]
    o, a, b = sets[:, :, None, None, :], sets[:, None, :, None, :], sets[:, None, None, :, :]
    turn = (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])
    i, j, k = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    others = (k != i) & (k != j) & (i != j)
    edge = np.all((turn > 0) | ~others, axis=3) & (i[..., 0] != j[..., 0])
    robust = np.all((np.abs(turn) > 1e-12) | ~others, axis=(1, 2, 3))
    start = np.broadcast_to(sets[:, :, None, :], turn.shape[:3] + (2,))
    edges = sets[:, None, :, :] - sets[:, :, None, :]                  # [sample, i, j, xy]: point j - point i
    with np.errstate(invalid="ignore", divide="ignore"):               # i == j: masked out below
        normals = np.stack([edges[..., 1], -edges[..., 0]], axis=3) / np.linalg.norm(edges, axis=3)[..., None]
        rel = points[:, None, None, :] - start
        depth = -np.max(np.where(edge, np.einsum("kabi,kabi->kab", rel, normals), -np.inf), axis=(1, 2))
        t = np.clip(np.einsum("kabi,kabi->kab", rel, edges) / np.einsum("kabi,kabi->kab", edges, edges), 0, 1)
        gap = np.linalg.norm(start + t[..., None] * edges - points[:, None, None, :], axis=3)
    out = np.where(depth >= 0, depth, -np.min(np.where(edge, gap, np.inf), axis=(1, 2)))
    for k in np.flatnonzero(~robust):
        out[k] = _margin(points[k], _hull(sets[k]))
    return out


def _margins(points: np.ndarray, polygons: np.ndarray) -> np.ndarray:
    """_margin of points[k] to polygons[k] (CCW, [samples, vertices, xy]), all samples at once."""
    edges = np.roll(polygons, -1, axis=1) - polygons
    normals = np.stack([edges[..., 1], -edges[..., 0]], axis=2) / np.linalg.norm(edges, axis=2)[..., None]
    rel = points[:, None, :] - polygons
    depth = -np.max(np.einsum("kij,kij->ki", rel, normals), axis=1)
    t = np.clip(np.einsum("kij,kij->ki", rel, edges) / np.einsum("kij,kij->ki", edges, edges), 0, 1)
    outside = -np.min(np.linalg.norm(polygons + t[..., None] * edges - points[:, None, :], axis=2), axis=1)
    return np.where(depth >= 0, depth, outside)


MARGIN_WINDOW = "every sample of the run with a sole in contact"
"""Where ``zmp_margin_min`` is taken: the one definition of the ZMP margin, printed with it."""

AIRBORNE = 0.2
"""[s] how long a sole must have been off the ground for its landing to count as a step: a swing lasts the
single support (0.6 s or more in cosot's plans), a sole that unloads under its contact threshold during a weight
transfer, or bounces on landing, is off for 0.1 s or less (walk_forward's first landing)."""


def steps_taken(time: np.ndarray, contacts: np.ndarray, fallen: np.ndarray) -> int:
    """The steps the robot took: landings of a sole that had been off the ground for AIRBORNE or more, from the
    plant's contacts (one column per sole), before it fell."""
    n = int(np.argmax(fallen)) if fallen.any() else len(time)
    count = 0
    for k in range(contacts.shape[1]):
        c = contacts[:n, k] > 0.5
        lifted = None
        for i in range(1, len(c)):
            if c[i - 1] and not c[i]:
                lifted = time[i]
            elif not c[i - 1] and c[i] and lifted is not None:
                count += time[i] - lifted >= AIRBORNE - 1e-9
                lifted = None
    return int(count)


def walking_figures(time: np.ndarray, traces: dict[str, np.ndarray], settle: float = 0.1) -> dict | None:
    """The figures, or None when the traces hold no pattern generator and robot.

    settle [s]: a footprint is compared once the planned foot has rested that long on the ground.
    ``steps_taken`` counts the landings the plant's contacts show (:func:`steps_taken`; None without
    contacts in the traces), ``steps_planned`` the single supports the pattern generator planned;
    ``fell_at`` [s] is when the robot fell. ``zmp_margin_min`` is the smallest distance of the measured
    ZMP inside the support polygon of the soles in contact (negative: outside), over
    :data:`MARGIN_WINDOW`.
    """
    columns = list(traces)
    pg = _find(columns, ("zmp_ref", "left_foot_ref", "right_foot_ref", "support_phase"))
    robot = _find(columns, ("zmp", "left_foot_pose", "right_foot_pose", "fallen"))
    if pg is None or robot is None or pg == robot:
        return None
    phase = _get(traces, pg, "support_phase", 1)[:, 0]
    planned = int(np.sum((phase[1:] > 0.5) & (np.abs(phase[1:] - phase[:-1]) > 0.5)))
    fallen = _get(traces, robot, "fallen", 1)[:, 0] > 0.5
    fell = bool(fallen.any())
    has_contacts = all(f"{robot}.contacts[{i}]" in traces for i in (1, 2))
    taken = steps_taken(time, _get(traces, robot, "contacts", 2), fallen) if has_contacts else None
    error = _get(traces, robot, "zmp", 2) - _get(traces, pg, "zmp_ref", 2)
    out = {
        "pattern_generator": pg,
        "robot": robot,
        "steps_taken": taken,
        "steps_planned": planned,
        "fell": fell,
        "fell_at": float(time[np.argmax(fallen)]) if fell else None,
        "zmp_rms_x": float(np.sqrt(np.mean(error[:, 0] ** 2))),
        "zmp_rms_y": float(np.sqrt(np.mean(error[:, 1] ** 2))),
        "zmp_max_error": float(np.max(np.linalg.norm(error, axis=1))),
    }
    if all(f"{robot}.contacts[{i}]" in traces for i in (1, 2)):
        margin = support_margin(_get(traces, robot, "zmp", 2),
                                [_get(traces, robot, f"{side}_foot_pose", 7) for side in ("left", "right")],
                                _get(traces, robot, "contacts", 2))
        out["zmp_margin_min"] = float(np.nanmin(margin)) if np.isfinite(margin).any() else None
        out["zmp_margin_window"] = MARGIN_WINDOW
    dt = float(np.median(np.diff(time))) if len(time) > 1 else 0.0
    worst_pos = worst_yaw = 0.0
    for side in ("left", "right"):
        planned = _get(traces, pg, f"{side}_foot_ref", 7)
        actual = _get(traces, robot, f"{side}_foot_pose", 7)
        grounded = planned[:, 2] < 1e-6
        # how long the planned foot has rested where it is: dt added once per sample it stays (the sums
        # of a cumsum, as a loop adding dt would make them)
        still = np.zeros(len(time), dtype=bool)
        still[1:] = grounded[1:] & np.all(np.abs(planned[1:, :2] - planned[:-1, :2]) < 1e-9, axis=1)
        index = np.arange(len(time))
        samples = index - np.maximum.accumulate(np.where(still, 0, index))
        rest = np.concatenate([[0.0], np.cumsum(np.full(len(time), dt))])[samples]
        check = rest >= settle
        if check.any():
            worst_pos = max(worst_pos, float(np.max(np.linalg.norm(actual[check, :2] - planned[check, :2], axis=1))))
            dyaw = np.angle(np.exp(1j * (_yaw(actual[check, 3:]) - _yaw(planned[check, 3:]))))
            worst_yaw = max(worst_yaw, float(np.max(np.abs(dyaw))))
    out["worst_footprint_error"] = worst_pos
    out["worst_footprint_yaw_error"] = worst_yaw
    out["modifications"] = modifications(time, traces, pg)
    return out


MODIFICATION_STATUS = {1: "accepted", -1: "refused: less than half the single support left",
                       -2: "refused: not in the first single support of the window"}
"""The pattern generator's ``modification_status`` (models/walking/pg/modification.py)."""


def modifications(time: np.ndarray, traces: dict[str, np.ndarray], pg: str) -> list[dict]:
    """The pattern generator's on-line modifications (paper 001 III-B) as its outputs report them: one
    ``{"time", "status", "time_shift"}`` per change of its ``modification_status`` or ``time_shift`` (a new
    answer; the time shift [s] is the one applied to the single support), [] without those outputs."""
    if f"{pg}.modification_status" not in traces or f"{pg}.time_shift" not in traces:
        return []
    status = np.asarray(traces[f"{pg}.modification_status"], float)
    shift = np.asarray(traces[f"{pg}.time_shift"], float)
    changed = np.flatnonzero((status[1:] != status[:-1]) | ((shift[1:] != shift[:-1]) & (shift[1:] != 0.0))) + 1
    return [{"time": float(time[i]), "status": MODIFICATION_STATUS.get(int(status[i]), str(int(status[i]))),
             "time_shift": float(shift[i])} for i in changed if status[i] != 0]
