"""SI unit strings -> FMI <BaseUnit> exponents.

A unit string is a product of factors separated by '.', optionally divided
by a second product after one '/': ``N.m.s/rad``, ``m/s2``, ``kg.m2``. A factor
is a symbol followed by an optional integer exponent (``s-2``, ``m2``).
"""

from __future__ import annotations

import re

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# symbol -> exponents over BASE
_SYMBOLS: dict[str, dict[str, int]] = {
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "A": {"A": 1},
    "K": {"K": 1},
    "mol": {"mol": 1},
    "cd": {"cd": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "Hz": {"s": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
}

_FACTOR = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


class UnitError(ValueError):
    pass


def base_exponents(unit: str) -> dict[str, int]:
    """Exponents over the SI base units (and rad) of a unit string; "1" is dimensionless."""
    if unit in ("", "1"):
        return {}
    parts = unit.split("/")
    if len(parts) > 2:
        raise UnitError(f"unit '{unit}': at most one '/' is allowed")
    total: dict[str, int] = {}
    for sign, product in zip((1, -1), parts):
        for factor in product.split("."):
            if factor == "1" and sign == 1:
                continue
            m = _FACTOR.match(factor)
            if not m or m.group(1) not in _SYMBOLS:
                raise UnitError(f"unit '{unit}': unknown factor '{factor}' (known: {', '.join(_SYMBOLS)})")
            power = int(m.group(2) or 1) * sign
            for base, e in _SYMBOLS[m.group(1)].items():
                total[base] = total.get(base, 0) + e * power
    return {b: e for b, e in total.items() if e}
