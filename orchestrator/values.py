"""FMI variable types as the orchestrator carries them: kinds, value slots, and values from graph files.

Every FMI 2.0 type (Real, Integer, Boolean, String, Enumeration) and FMI 3.0 type (Float32/64,
Int8..Int64, UInt8..UInt64, Boolean, String, Binary, Enumeration) maps onto a :class:`Kind`. The master moves
values between FMUs through one float64 vector V (plan.py); each slot of V holds one value:

* a Float64 or Float32 value as a double;
* every integer-like value (Int8..UInt64, FMI 2.0 Integer, Boolean as 0/1, an Enumeration's item value) as
  the 64-bit two's-complement pattern of the integer in the slot's eight bytes (``V.view(numpy.int64)``), so
  every width is carried exactly, a UInt64 above 2^63 included (its unsigned pattern);
* String and Binary values are not carried: they are parameters and start values only.

Only bytes move between slots (gathers are copies), so a pattern is never read as a double except where a
kind says so: the recorder, the event conditions and the fixed-point test convert by kind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .system import ConfigError, Origin


@dataclass(frozen=True)
class Kind:
    """One value type: ``name`` as FMI 3.0 spells it, ``family`` (float, int, bool, string, binary), the range
    of an integer kind, the numpy dtype of its values in traces (None: not carried in V), and its stepper.c
    ``cs_kind`` (0: Float64, moved by the fast path; -1: not carried)."""

    name: str
    family: str
    lo: int | float | None = None
    hi: int | float | None = None
    dtype: str | None = None
    code: int = -1

    @property
    def carried(self) -> bool:
        return self.dtype is not None

    @property
    def integer(self) -> bool:
        """Held in its slot as a 64-bit integer pattern (integers, Booleans, Enumerations)."""
        return self.family in ("int", "bool")


FLOAT32_MAX = float(np.finfo(np.float32).max)

KINDS: dict[str, Kind] = {k.name: k for k in (
    Kind("Float64", "float", None, None, "float64", 0),
    Kind("Float32", "float", -FLOAT32_MAX, FLOAT32_MAX, "float32", 1),
    Kind("Int8", "int", -2 ** 7, 2 ** 7 - 1, "int8", 2),
    Kind("UInt8", "int", 0, 2 ** 8 - 1, "uint8", 3),
    Kind("Int16", "int", -2 ** 15, 2 ** 15 - 1, "int16", 4),
    Kind("UInt16", "int", 0, 2 ** 16 - 1, "uint16", 5),
    Kind("Int32", "int", -2 ** 31, 2 ** 31 - 1, "int32", 6),
    Kind("UInt32", "int", 0, 2 ** 32 - 1, "uint32", 7),
    Kind("Int64", "int", -2 ** 63, 2 ** 63 - 1, "int64", 8),
    Kind("UInt64", "int", 0, 2 ** 64 - 1, "uint64", 9),
    Kind("Boolean", "bool", 0, 1, "bool", 10),  # stepper.c: 10 an FMI 3.0 bool, 11 an FMI 2.0 fmi2Boolean (int)
    Kind("String", "string"),
    Kind("Binary", "binary"),
)}

FMI2_KINDS = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32", "Boolean": "Boolean",
              "String": "String"}
"""An FMI 2.0 type -> its kind (an Enumeration is set and read as an Integer)."""

FMI3_KINDS = {**{name: name for name in KINDS}, "Enumeration": "Int64"}
"""An FMI 3.0 type -> its kind (an Enumeration is set and read as an Int64)."""


def kind_of(fmi_type: str, version: int) -> Kind | None:
    """The kind of an FMI type of FMI ``version`` (None: a type cosot does not handle, e.g. Clock)."""
    name = (FMI2_KINDS if version == 2 else FMI3_KINDS).get(fmi_type)
    return KINDS[name] if name else None


def parse_start(text: str, kind: Kind):
    """One start value from modelDescription.xml, typed; falsy values (false, 0, "") are values too. None when
    the text cannot be read as the kind."""
    try:
        if kind.family == "float":
            return float(text)
        if kind.family == "int":
            return int(text)
        if kind.family == "bool":
            word = text.strip()
            return {"true": True, "1": True, "false": False, "0": False}[word]
        if kind.family == "string":
            return text
        if kind.family == "binary":
            return bytes.fromhex(text)
    except (TypeError, ValueError, KeyError):
        return None
    return None


def type_label(port) -> str:
    """The port's type for messages: its FMI type name, an Enumeration with its declared type."""
    if port.items is not None:
        return f"Enumeration '{port.declared}'" if port.declared else "Enumeration"
    return port.type


def article(label: str) -> str:
    """'an Int16', 'a UInt8', 'an Enumeration ...', 'a Float64'."""
    return f"{'an' if label[:1] in 'AEIO' else 'a'} {label}"


def _items_text(port) -> str:
    return ", ".join(f"{name} = {value}" for name, value in port.items.items())


def coerce(port, value, label: str, origin: Origin | None):
    """``value`` (from TOML, ``--set`` or the Python API) as one value of ``port``'s kind, or a ConfigError
    naming ``label`` ("comp.key") and the type expected.

    Float: a number (integers too). Integer kinds: an integer (not a float, not a Boolean) within the kind's
    range. Boolean: true or false (and 0 or 1, which is what ``--set`` gives). Enumeration: an item's value or
    its name. String: a string (no NUL character). Binary: a hex string (two digits a byte, as FMI 3.0 writes
    binary start values; spaces between bytes allowed) or, from Python, bytes.
    """
    kind = port.kind
    what = article(type_label(port))
    if port.items is not None:
        if isinstance(value, str):
            if value in port.items:
                return port.items[value]
            raise ConfigError(origin, f"'{label}' is {what} (items {_items_text(port)}): '{value}' is not one of "
                                      "its items")
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(origin, f"'{label}' is {what}: give an item's name or value "
                                      f"({_items_text(port)}), got {value!r}")
        if value not in port.items.values():
            raise ConfigError(origin, f"'{label}' is {what} (items {_items_text(port)}): {value} is not the "
                                      "value of one of its items")
        return value
    if kind.family == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(origin, f"'{label}' is {what}: {value!r} is not a number")
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(origin, f"'{label}': values must be finite numbers, got {v}")
        if kind.lo is not None and not kind.lo <= v <= kind.hi:
            raise ConfigError(origin, f"'{label}': {v:g} is out of the range of {kind.name} "
                                      f"[{kind.lo:g}, {kind.hi:g}]")
        return v
    if kind.family == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(origin, f"'{label}' is {what}: give an integer, got {value!r}")
        if not kind.lo <= value <= kind.hi:
            raise ConfigError(origin, f"'{label}': {value} is out of the range of {kind.name} "
                                      f"[{kind.lo}, {kind.hi}]")
        return value
    if kind.family == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise ConfigError(origin, f"'{label}' is {what}: give true or false, got {value!r}")
    if kind.family == "string":
        if not isinstance(value, str):
            raise ConfigError(origin, f"'{label}' is {what}: give a string, got {value!r}")
        if "\0" in value:
            raise ConfigError(origin, f"'{label}' is {what}: a NUL character cannot be passed to an FMU")
        return value
    if kind.family == "binary":
        if isinstance(value, (bytes, bytearray)):
            return bytes(value)
        if isinstance(value, str):
            try:
                return bytes.fromhex(value)
            except ValueError:
                pass
        raise ConfigError(origin, f"'{label}' is {what}: give a hex string such as \"0a1bff\" (two hex digits a "
                                  f"byte), got {value!r}")
    raise ConfigError(origin, f"'{label}' is of type {port.type}, which cosot cannot set")


def format_value(value) -> str:
    """A value as a graph file would write it: 1.5, 3, true, "text", "0aff" (a Binary's hex)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (bytes, bytearray)):
        return f'"{bytes(value).hex()}"'
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return str(value)


# ---------------------------------------------------------------- slots of V

def store(V: np.ndarray, slot: int, kind: Kind, value) -> None:
    """Write one value of ``kind`` into V's ``slot`` (a double, or an integer's 64-bit pattern)."""
    if kind.integer:
        V.view(np.uint64)[slot] = int(value) & 0xFFFF_FFFF_FFFF_FFFF
    else:
        V[slot] = float(value)


def as_values(column: np.ndarray, kind: Kind) -> np.ndarray:
    """Slots of V (or a recorded column of them) as values of ``kind``, with its numpy dtype."""
    column = np.ascontiguousarray(column, dtype=np.float64)
    if kind.family == "bool":
        return column.view(np.int64) != 0
    if kind.family == "int":
        return column.view(np.uint64 if kind.name == "UInt64" else np.int64).astype(kind.dtype)
    return column.astype(kind.dtype)


def as_floats(column: np.ndarray, kind: Kind) -> np.ndarray:
    """Slots of V as float64 numbers (what an event condition compares)."""
    if kind.integer:
        return as_values(column, kind).astype(np.float64)
    return np.asarray(column, dtype=np.float64)
