"""Named slices of a flat state (or parameter) vector, for SX/MX and numpy alike."""

from __future__ import annotations

from typing import Iterable

import casadi as ca
import numpy as np


class Layout:
    """An ordered list of named fields of fixed sizes packed into one column vector."""

    def __init__(self, fields: Iterable[tuple[str, int, str]]):
        self.fields: list[tuple[str, int, str]] = list(fields)
        self.slices: dict[str, slice] = {}
        offset = 0
        for name, size, _ in self.fields:
            if name in self.slices:
                raise ValueError(f"field '{name}' declared twice")
            self.slices[name] = slice(offset, offset + size)
            offset += size
        self.size = offset

    def view(self, x) -> dict:
        """name -> sub-vector of ``x`` (casadi slices or numpy views)."""
        return {name: x[s] for name, s in self.slices.items()}

    def pack(self, view: dict, **changes):
        """A new vector: every field from ``changes`` when given there, else from ``view``."""
        unknown = set(changes) - set(self.slices)
        if unknown:
            raise KeyError(f"unknown fields {sorted(unknown)}")
        parts = []
        for name, size, _ in self.fields:
            v = changes.get(name, view[name])
            if isinstance(v, (list, tuple)):
                v = ca.vertcat(*v) if any(isinstance(e, (ca.SX, ca.MX)) for e in v) else np.asarray(v, float)
            parts.append(v)
        if any(isinstance(p, (ca.SX, ca.MX)) for p in parts):
            return ca.vertcat(*[p if isinstance(p, (ca.SX, ca.MX)) else ca.DM(np.ravel(p)) for p in parts])
        return np.concatenate([np.ravel(p) for p in parts])

    def describe(self) -> str:
        """One line per field: offset, size, name, meaning."""
        return "\n".join(f"{self.slices[n].start:4d} [{s:3d}] {n}: {d}" for n, s, d in self.fields)
