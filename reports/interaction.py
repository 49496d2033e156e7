"""Interaction figures of a run, from its traces: the wrench a follower feels and how its admittance moves
(paper 000 IV-C, eq. 11).

The wrench comes from the component with a 6-element ``wrench`` output (cosot's ``coupling``: force in N
then torque in N.m, world frame); the admittance is the component with 6-element ``displacement`` and
``velocity`` outputs (cosot's ``admittance``: translation in m then rotation in rad, and their rates). A run
with neither has no interaction figures.
"""

from __future__ import annotations

import re

import numpy as np


def component_with(columns, port: str, size: int) -> str | None:
    """The first component whose traces hold ``port[1..size]``."""
    for c in columns:
        m = re.match(rf"^([A-Za-z_][A-Za-z0-9_]*)\.{port}\[1\]$", c)
        if m and all(f"{m.group(1)}.{port}[{i}]" in columns for i in range(1, size + 1)):
            return m.group(1)
    return None


def vector(traces: dict[str, np.ndarray], comp: str, port: str, first: int, last: int) -> np.ndarray:
    return np.column_stack([np.asarray(traces[f"{comp}.{port}[{i}]"], float) for i in range(first, last + 1)])


def interaction_figures(time: np.ndarray, traces: dict[str, np.ndarray]) -> dict | None:
    """Peak and RMS force [N] and peak torque [N.m] of the wrench; the admittance's largest and final
    translation [m] and rotation [rad] and its peak linear speed [m/s]; None without either component."""
    columns = list(traces)
    wrench = component_with(columns, "wrench", 6)
    adm = component_with(columns, "displacement", 6)
    if adm is not None and not all(f"{adm}.velocity[{i}]" in traces for i in range(1, 7)):
        adm = None
    if (wrench is None and adm is None) or len(time) == 0:
        return None
    out: dict = {}
    if wrench is not None:
        force = np.linalg.norm(vector(traces, wrench, "wrench", 1, 3), axis=1)
        torque = np.linalg.norm(vector(traces, wrench, "wrench", 4, 6), axis=1)
        out.update({"wrench": wrench, "force_max": float(force.max()),
                    "force_rms": float(np.sqrt(np.mean(force ** 2))), "torque_max": float(torque.max())})
    if adm is not None:
        translation = np.linalg.norm(vector(traces, adm, "displacement", 1, 3), axis=1)
        rotation = np.linalg.norm(vector(traces, adm, "displacement", 4, 6), axis=1)
        speed = np.linalg.norm(vector(traces, adm, "velocity", 1, 3), axis=1)
        out.update({"admittance": adm, "displacement_max": float(translation.max()),
                    "displacement_final": float(translation[-1]), "rotation_max": float(rotation.max()),
                    "rotation_final": float(rotation[-1]), "speed_max": float(speed.max())})
    return out
