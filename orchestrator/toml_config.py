"""Read a TOML graph description file into a :class:`System`, with file:line in every error."""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from pathlib import Path

from .limits import check_timing, read_text
from .system import Component, ConfigError, Connection, Event, Origin, PortRef, Record, System

SYSTEM_KEYS = {"name", "start_time", "stop_time", "step", "master", "order", "algebraic_loops", "tolerance",
               "max_iterations"}
COMPONENT_KEYS = {"name", "fmu", "fmi", "step", "parameters", "parsecmd", "include"}
CONNECTION_KEYS = {"from", "to"}
EVENT_KEYS = {"name", "when", "set", "plug", "unplug", "once"}
RECORD_KEYS = {"signals", "format", "interval", "rerun"}
TOP_KEYS = {"system", "components", "connections", "events", "record"}

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?")
_KEY = re.compile(r'^\s*("?)([A-Za-z0-9_\-.\[\]: ]+?)\1\s*=')


class Locator:
    """Line numbers of tables and keys in the raw TOML text (tomllib gives none)."""

    def __init__(self, text: str):
        self.tables: dict[tuple[str, int], int] = {}
        self.keys: dict[tuple[str, int, str], int] = {}
        counts: dict[str, int] = {}
        current = ("", 0)
        for lineno, line in enumerate(text.splitlines(), start=1):
            m = _HEADER.match(line)
            if m and not line.lstrip().startswith("#"):
                name = m.group(2).strip()
                if m.group(1) == "[[":
                    counts[name] = counts.get(name, 0) + 1
                    current = (name, counts[name] - 1)
                    self.tables[current] = lineno
                else:
                    root = name.split(".")[0]
                    if root in counts and name != root:  # [components.parameters] belongs to the last [[components]]
                        current = (root, counts[root] - 1)
                    else:
                        current = (name, 0)
                        self.tables[current] = lineno
                continue
            k = _KEY.match(line)
            if k:
                self.keys.setdefault((current[0], current[1], k.group(2).strip()), lineno)

    def origin(self, file: str, table: str, index: int = 0, key: str | None = None) -> Origin:
        line = self.keys.get((table, index, key)) if key else None
        return Origin(file, line or self.tables.get((table, index)))


def loc_keys(loc: Locator, index: int) -> set[str]:
    return {key for (table, i, key) in loc.keys if table == "components" and i == index}


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _check_keys(data: dict, allowed: set[str], origin: Origin, what: str, where=None) -> None:
    """where(key) -> the key's own Origin, when the locator knows it."""
    for key in data:
        if key not in allowed:
            at = where(key) if where else origin
            raise ConfigError(at, f"unknown key '{key}' in {what}{_suggest(key, allowed)}; "
                                  f"allowed: {', '.join(sorted(allowed))}")


def _number(value, origin: Origin, what: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(origin, f"{what} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(origin, f"{what} must be > 0, got {value!r}")
    return float(value)


def _boolean(value, origin: Origin, what: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(origin, f"{what} must be true or false (a TOML boolean, unquoted), got {value!r}")
    return value


def _connection(item, origin: Origin) -> Connection:
    """A connection written as {from = .., to = ..} or as the string 'a.b -> c.d'."""
    if isinstance(item, str):
        parts = item.split("->")
        if len(parts) != 2:
            raise ConfigError(origin, f"'{item}' is not a connection; write 'comp.out -> comp.in'")
        return Connection(PortRef.parse(parts[0], origin), PortRef.parse(parts[1], origin), origin)
    if not isinstance(item, dict):
        raise ConfigError(origin, f"a connection must be a table with 'from' and 'to', got {item!r}")
    _check_keys(item, CONNECTION_KEYS, origin, "a connection")
    for key in ("from", "to"):
        if key not in item:
            raise ConfigError(origin, f"the connection has no '{key}'")
    return Connection(PortRef.parse(item["from"], origin), PortRef.parse(item["to"], origin), origin)


def _read_toml(path: Path, at: Origin, what: str) -> tuple[dict, str]:
    """The parsed file and its text; a ConfigError names ``at`` when it cannot be read, the file's own line
    when it is not TOML."""
    text = read_text(path, at, what)
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column \d+\)", str(exc))
        line = int(m.group(1)) if m else None
        message = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
        raise ConfigError(Origin(str(path), line), f"invalid TOML: {message}") from None


def _included_parameters(value, base: Path, at: Origin, read: list[Path]) -> tuple[dict, dict[str, Origin]]:
    """A component's ``include``: parameter files (paths relative to the graph file), each a flat table of
    ``name = value``; a later file wins over an earlier one. Returns the values and each one's origin, and
    appends the files to ``read``."""
    files = [value] if isinstance(value, str) else value
    if not isinstance(files, list) or not files or not all(isinstance(f, str) and f for f in files):
        raise ConfigError(at, "include must be a parameter file or a list of them (paths relative to the graph file)")
    values: dict = {}
    origins: dict[str, Origin] = {}
    for name in files:
        path = (base / name) if not Path(name).is_absolute() else Path(name)
        data, text = _read_toml(path, at, "parameter file")
        if path not in read:
            read.append(path)
        lines = {}
        for lineno, line in enumerate(text.splitlines(), start=1):
            k = _KEY.match(line) or _HEADER.match(line)
            if k:
                lines.setdefault(k.group(2).strip().split(".")[0], lineno)
        for key, v in data.items():
            if isinstance(v, dict):
                raise ConfigError(Origin(str(path), lines.get(key)), f"'{key}' is a table; a parameter file holds "
                                                                     "only name = value lines")
            values[key] = v
            origins[key] = Origin(str(path), lines.get(key))
    return values, origins


def load_toml(path: str | Path) -> System:
    path = Path(path)
    file = str(path)
    data, text = _read_toml(path, Origin(file), "graph file")
    loc = Locator(text)
    _check_keys(data, TOP_KEYS, Origin(file), "the graph file", lambda k: loc.origin(file, k))

    settings = data.get("system", {})
    so = loc.origin(file, "system")
    if not isinstance(settings, dict):
        raise ConfigError(so, "[system] must be a table")
    _check_keys(settings, SYSTEM_KEYS, so, "[system]", lambda k: loc.origin(file, "system", 0, k))

    def skey(key):
        return loc.origin(file, "system", 0, key)

    system = System(name=str(settings.get("name", path.stem)), source=path, components=[], connections=[],
                    settings_origin=so)
    if "start_time" in settings:
        system.start_time = _number(settings["start_time"], skey("start_time"), "start_time")
    if "stop_time" in settings:
        system.stop_time = _number(settings["stop_time"], skey("stop_time"), "stop_time")
    if "step" in settings:
        system.step = _number(settings["step"], skey("step"), "step", positive=True)
    if system.stop_time <= system.start_time:
        raise ConfigError(skey("stop_time"), f"stop_time ({system.stop_time}) must be after start_time "
                                             f"({system.start_time})")
    check_timing(system.start_time, system.stop_time, system.step,
                 skey("step") if "step" in settings else skey("stop_time"))
    master = settings.get("master", "gauss-seidel")
    if master not in ("gauss-seidel", "jacobi"):
        raise ConfigError(skey("master"), f"master must be 'gauss-seidel' or 'jacobi', got {master!r}")
    system.master = master
    loops = settings.get("algebraic_loops", "error")
    if loops not in ("error", "iterate"):
        raise ConfigError(skey("algebraic_loops"), f"algebraic_loops must be 'error' or 'iterate', got {loops!r}")
    system.algebraic_loops = loops
    if "tolerance" in settings:
        system.tolerance = _number(settings["tolerance"], skey("tolerance"), "tolerance", positive=True)
    if "max_iterations" in settings:
        n = settings["max_iterations"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ConfigError(skey("max_iterations"), f"max_iterations must be a positive integer, got {n!r}")
        system.max_iterations = n
    if "order" in settings:
        order = settings["order"]
        if not isinstance(order, list) or not all(isinstance(o, str) for o in order):
            raise ConfigError(skey("order"), "order must be a list of component names")
        system.order = order

    components = data.get("components", [])
    if not isinstance(components, list) or not components:
        raise ConfigError(Origin(file), "the graph file has no [[components]]")
    seen: dict[str, Origin] = {}
    for i, item in enumerate(components):
        origin = loc.origin(file, "components", i)
        if not isinstance(item, dict):
            raise ConfigError(origin, f"each [[components]] entry must be a table, got {item!r}")
        _check_keys(item, COMPONENT_KEYS, origin, "[[components]]", lambda k: loc.origin(file, "components", i, k))
        for key in ("name", "fmu"):
            if not isinstance(item.get(key), str) or not item.get(key):
                raise ConfigError(origin, f"the component has no '{key}' (a non-empty string)")
        name = item["name"]
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name):
            raise ConfigError(loc.origin(file, "components", i, "name"),
                              f"component name '{name}' must be an identifier (letters, digits, _)")
        if name in seen:
            raise ConfigError(loc.origin(file, "components", i, "name"),
                              f"component name '{name}' is used twice (first at {seen[name]})")
        seen[name] = origin
        comp = Component(name=name, fmu=item["fmu"], origin=origin)
        if "fmi" in item:
            if type(item["fmi"]) is not int or item["fmi"] not in (2, 3):
                raise ConfigError(loc.origin(file, "components", i, "fmi"), f"fmi must be 2 or 3, got {item['fmi']!r}")
            comp.fmi = item["fmi"]
        if "step" in item:
            comp.step = _number(item["step"], loc.origin(file, "components", i, "step"), "step", positive=True)
        if "parsecmd" in item:
            if not isinstance(item["parsecmd"], str):
                raise ConfigError(loc.origin(file, "components", i, "parsecmd"),
                                  "parsecmd must be a command string such as \":singlesupporttime 0.78\"")
            comp.commands = item["parsecmd"]
            comp.commands_origin = loc.origin(file, "components", i, "parsecmd")
        params = item.get("parameters", {})
        if not isinstance(params, dict):
            raise ConfigError(origin, "parameters must be a table of name = value")
        comp.parameters, comp.parameter_origins = {}, {}
        if "include" in item:
            comp.parameters, comp.parameter_origins = _included_parameters(
                item["include"], path.parent, loc.origin(file, "components", i, "include"), system.includes)
        comp.parameters.update(params)  # the component's own values win over its included files
        comp.parameter_origins.update(
            {k: loc.origin(file, "components", i, k if k in loc_keys(loc, i) else "parameters") for k in params})
        system.components.append(comp)

    connections = data.get("connections", [])
    if not isinstance(connections, list):
        raise ConfigError(Origin(file), "connections must be an array of tables [[connections]]")
    for i, item in enumerate(connections):
        system.connections.append(_connection(item, loc.origin(file, "connections", i)))

    events = data.get("events", [])
    if not isinstance(events, list):
        raise ConfigError(Origin(file), "events must be an array of tables [[events]]")
    for i, item in enumerate(events):
        origin = loc.origin(file, "events", i)
        if not isinstance(item, dict):
            raise ConfigError(origin, f"each [[events]] entry must be a table, got {item!r}")
        _check_keys(item, EVENT_KEYS, origin, "[[events]]", lambda k: loc.origin(file, "events", i, k))
        if not isinstance(item.get("when"), str):
            raise ConfigError(origin, "the event has no 'when' condition (a string such as \"pg.walking < 0.5\")")
        ev = Event(when=item["when"], origin=loc.origin(file, "events", i, "when"), name=str(item.get("name", "")),
                   once=_boolean(item.get("once", True), loc.origin(file, "events", i, "once"), "once"))
        sets = item.get("set", {})
        if not isinstance(sets, dict):
            raise ConfigError(origin, "set must be a table of \"comp.variable\" = value")
        ev.set = dict(sets)
        for key in ("plug", "unplug"):
            items = item.get(key, [])
            if not isinstance(items, list):
                raise ConfigError(loc.origin(file, "events", i, key), f"{key} must be a list of connections")
            getattr(ev, key).extend(_connection(c, loc.origin(file, "events", i, key)) for c in items)
        system.events.append(ev)

    rec = data.get("record", {})
    ro = loc.origin(file, "record")
    if not isinstance(rec, dict):
        raise ConfigError(ro, "[record] must be a table")
    _check_keys(rec, RECORD_KEYS, ro, "[record]", lambda k: loc.origin(file, "record", 0, k))
    record = Record()
    if "signals" in rec:
        if not isinstance(rec["signals"], list) or not all(isinstance(s, str) for s in rec["signals"]):
            raise ConfigError(loc.origin(file, "record", 0, "signals"), "signals must be a list of patterns")
        record.signals = rec["signals"]
        record.signals_origin = loc.origin(file, "record", 0, "signals")
    if "format" in rec:
        if rec["format"] not in ("parquet", "csv"):
            raise ConfigError(loc.origin(file, "record", 0, "format"), "format must be 'parquet' or 'csv'")
        record.format = rec["format"]
    if "interval" in rec:
        record.interval = _number(rec["interval"], loc.origin(file, "record", 0, "interval"), "interval",
                                  positive=True)
    if "rerun" in rec:
        record.rerun = _boolean(rec["rerun"], loc.origin(file, "record", 0, "rerun"), "rerun")
    system.record = record
    return system
