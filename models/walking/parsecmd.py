"""``parse_pg_commands``: the pattern generator's command strings, in the spirit of paper 000's
``pg.parsecmd :singlesupporttime 0.780``.

A command string is a sequence of ``:command value...``; the result maps the
pattern generator's parameter names to values, ready for
:func:`~cosot.models.walking.pattern_generator.pg_parameter_values`:

>>> parse_pg_commands(":singlesupporttime 0.780 :doublesupporttime 0.1")
{'single_support_time': 0.78, 'double_support_time': 0.1}
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .pg.declaration import NQ


@dataclass(frozen=True)
class _Command:
    parameter: str
    arity: int | None          # None: any number of values (a multiple of 3 for stepseq)
    help: str
    convert: Callable | None = None


def _on_off(word: str) -> float:
    w = word.lower()
    if w in ("on", "true", "1", "1.0"):
        return 1.0
    if w in ("off", "false", "0", "0.0"):
        return 0.0
    raise ValueError(f"expected on/off, got '{word}'")


COMMANDS: dict[str, _Command] = {
    "singlesupporttime": _Command("single_support_time", 1, "single support duration [s]"),
    "doublesupporttime": _Command("double_support_time", 1, "double support duration [s]"),
    "initialdoublesupporttime": _Command("initial_double_support_time", 1, "double support before the first step [s]"),
    "finaldoublesupporttime": _Command("final_double_support_time", 1, "double support of the stop [s]"),
    "comheight": _Command("com_height", 1, "CoM height z_c [m]"),
    "gravity": _Command("gravity", 1, "gravity [m/s^2]"),
    "stepheight": _Command("step_height", 1, "swing foot apex height [m]"),
    "stepwidth": _Command("step_width", 1, "lateral distance of a step on the spot [m]"),
    "samplingperiod": _Command("tick", 1, "control period [s]"),
    "previewcorrection": _Command("preview_correction", 1, "orthogonal ZMP correction on|off", _on_off),
    "timeshiftmin": _Command("time_shift_min", 1, "lowest time shift [s]"),
    "timeshiftmax": _Command("time_shift_max", 1, "highest time shift [s]"),
    "stepseq": _Command("initial_footprints", None, "queued footprints: x y theta triples, each relative to its "
                        "support foot"),
}


def _number(word: str, command: str, position: int) -> float:
    try:
        return float(word)
    except ValueError:
        raise ValueError(f"pattern generator command ':{command}' (word {position}): '{word}' is not a number") from None


def parse_pg_commands(text: str) -> dict:
    """Parameter values from a command string such as ``":singlesupporttime 0.780 :stepheight 0.05"``.

    Raises ValueError naming the command and the word position when a command is
    unknown, misses values or has values that are not numbers.
    """
    words = text.split()
    out: dict = {}
    i = 0
    while i < len(words):
        word = words[i]
        if not word.startswith(":"):
            raise ValueError(f"pattern generator commands start with ':'; word {i + 1} is '{word}' "
                             f"(in '{text.strip()}')")
        name = word[1:].lower()
        if name not in COMMANDS:
            known = " ".join(f":{c}" for c in COMMANDS)
            raise ValueError(f"unknown pattern generator command '{word}' (word {i + 1}); known commands: {known}")
        cmd = COMMANDS[name]
        j = i + 1
        values = []
        while j < len(words) and not words[j].startswith(":") and (cmd.arity is None or len(values) < cmd.arity):
            values.append(words[j])
            j += 1
        if cmd.arity is not None and len(values) != cmd.arity:
            raise ValueError(f"pattern generator command '{word}' (word {i + 1}) takes {cmd.arity} value(s): "
                             f"{cmd.help}")
        if cmd.arity is None:
            if not values or len(values) % 3:
                raise ValueError(f"pattern generator command '{word}' (word {i + 1}) takes x y theta triples; "
                                 f"got {len(values)} value(s)")
            if len(values) // 3 > NQ:
                raise ValueError(f"pattern generator command '{word}' (word {i + 1}): at most {NQ} footprints "
                                 f"can be queued, got {len(values) // 3}")
            out[cmd.parameter] = [_number(v, name, i + 2 + k) for k, v in enumerate(values)]
        else:
            conv = cmd.convert
            try:
                v = conv(values[0]) if conv else _number(values[0], name, i + 2)
            except ValueError as err:
                raise ValueError(f"pattern generator command '{word}' (word {i + 2}): {err}") from None
            out[cmd.parameter] = v
        i = j
    return out


def pg_commands(text: str) -> dict[str, list[float]]:
    """``parsecmd`` of the pattern generator entity: the commands' parameters, with the preview gains and the
    footprint count recomputed for the new height and tick (name -> values, for the orchestrator to set)."""
    from .pg import pg_parameter_values

    changed = parse_pg_commands(text)
    values = pg_parameter_values(**changed)
    derived = {"preview_gain_integral", "preview_gain_state", "preview_moments", "initial_footprint_count"}
    return {k: v.tolist() for k, v in values.items() if k in changed or k in derived}
