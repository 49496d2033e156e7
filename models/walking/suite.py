"""The walking suite (issue 12): walk_forward's loop on other plans, and pushes, one graph file each in configs/suite.

Each file is configs/walk_forward.toml (or configs/stand.toml, for the standing pushes) with its plan, its
timing or its push changed and nothing else, so that a row of the suite differs from the shipped walk by
what its name says. ``python -m cosot.models.walking.suite --write configs`` writes them;
tests/test_walking_suite.py checks that the committed files are what this writes, and runs every one.

The plans: footprints relative to the support foot (x, y, theta), the first step the right foot's
(:mod:`.parsecmd`). The generator's queue holds 64 footprints (``pg`` NQ); a longer walk needs
footprints fed while it walks (the on-line decision of configs/follow_human.toml). A row without footprints
keeps walk_forward's own plan.
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass
from pathlib import Path

from ..robot import talos

FEET = 2 * talos.WALKING_FEET_Y          # [m] between the soles of the stance
SINGLE, DOUBLE = 0.78, 0.1                # [s] walk_forward's support times
FIRST = 0.8                               # [s] the generator's first double support
STAND_AFTER = 4.0                         # [s] standing after the last step, part of every walking row


@dataclass(frozen=True)
class Row:
    name: str
    what: str
    footprints: tuple | None = None       # None: walk_forward's own plan
    single: float = SINGLE
    double: float = DOUBLE
    push: tuple | None = None             # (time [s], force x [N], force y [N]), 0.1 s long
    standing: bool = False


def _forward(n: int, step: float) -> tuple:
    return tuple((step, -FEET if i % 2 == 0 else FEET, 0.0) for i in range(n))


def _sideways(n: int, step: float) -> tuple:
    """n side steps of each foot to the left: the right foot steps in place first, the left one steps out."""
    return ((0.0, -FEET, 0.0), (0.0, FEET + step, 0.0)) * n


def _turn(n: int, angle: float) -> tuple:
    return ((0.0, -FEET, angle), (0.0, FEET, angle)) * n


MIXED = _forward(4, 0.2) + _turn(1, 0.2) + _sideways(1, 0.1) + _forward(4, -0.15) + _turn(1, -0.2) \
    + ((0.0, -FEET, 0.0), (0.0, FEET, 0.0))


def _push(angle_deg: float, force: float, at: float) -> tuple:
    a = math.radians(angle_deg)
    return (at, round(force * math.cos(a), 6) + 0.0, round(force * math.sin(a), 6) + 0.0)


# mid single support of the third step: 0.8 s first double support, then 0.88 s steps, single support first
MID_SINGLE = FIRST + 2 * (SINGLE + DOUBLE) + SINGLE / 2

ROWS = (
    Row("forward_025", "ten 0.25 m steps forward", _forward(10, 0.25)),
    Row("forward_030", "ten 0.30 m steps forward", _forward(10, 0.30)),
    Row("backward_020", "ten 0.20 m steps backward", _forward(10, -0.20)),
    Row("sideways_015", "four 0.15 m side steps of each foot to the left", _sideways(4, 0.15)),
    Row("turn_030", "six steps on the spot turning 0.3 rad each (1.8 rad)", _turn(3, 0.3)),
    Row("forward_16", "sixteen 0.20 m steps forward", _forward(16, 0.20)),
    Row("forward_50", "fifty 0.20 m steps forward: a 10 m walk", _forward(50, 0.20)),
    Row("mixed", "forward, a turn, a side step, backward, a turn back, feet together", MIXED),
    Row("single_support_060", "walk_forward's plan with 0.6 s single supports", single=0.6),
    Row("single_support_090", "walk_forward's plan with 0.9 s single supports", single=0.9),
    Row("double_support_020", "walk_forward's plan with 0.2 s double supports", double=0.2),
) + tuple(
    Row(f"push_stand_{angle:03d}", f"standing, pushed at the base with 200 N for 0.1 s at {angle} deg (0: +x, 90: +y)",
        push=_push(angle, 200.0, 2.0), standing=True) for angle in (0, 45, 90, 135, 180, 270)
) + tuple(
    Row(f"push_walk_{angle:03d}", f"walk_forward pushed with 100 N for 0.1 s at {angle} deg at mid single support "
        f"({MID_SINGLE:.2f} s)", push=_push(angle, 100.0, MID_SINGLE)) for angle in (0, 90, 180, 270)
)


def _stepseq(footprints) -> str:
    lines, words = [], []
    for k, (x, y, theta) in enumerate(footprints):
        words.append(f"{x:g} {y:g} {theta:g}")
        if len(words) == 5 or k == len(footprints) - 1:
            lines.append("  ".join(words))
            words = []
    return "\n         ".join(lines)


def _stop_time(row: Row, steps: int) -> float:
    if row.standing:
        return 6.0
    return math.ceil(2 * (FIRST + (steps + 1) * (row.single + row.double) + STAND_AFTER)) / 2


def _plan(walk_forward: str) -> tuple:
    """walk_forward.toml's :stepseq as footprints (x, y, theta)."""
    match = re.search(r":stepseq([-0-9.\s]+)", walk_forward)
    assert match, "walk_forward.toml has no :stepseq"
    values = [float(v) for v in match.group(1).split()]
    return tuple(tuple(values[i:i + 3]) for i in range(0, len(values), 3))


def graph_text(row: Row, walk_forward: str, stand: str) -> str:
    """The row's graph file: walk_forward's (stand's for a standing push) with its header, name, stop time,
    plan and push changed."""
    base = stand if row.standing else walk_forward
    footprints = _plan(walk_forward) if row.footprints is None else row.footprints
    body = base[base.index("[system]"):]
    body = re.sub(r'name = "(walk_forward|stand)"', f'name = "{row.name}"', body, count=1)
    body = re.sub(r"stop_time = [0-9.]+", f"stop_time = {_stop_time(row, len(footprints)):g}", body, count=1)
    if not row.standing:
        command = (f'parsecmd = """\n:singlesupporttime {row.single:g} :doublesupporttime {row.double:g} '
                   f':stepheight 0.05\n:stepseq {_stepseq(footprints)}\n"""')
        body, n = re.subn(r'parsecmd = """.*?"""', command, body, count=1, flags=re.S)
        assert n == 1, "walk_forward.toml has no parsecmd"
        # the stop request as walk_forward's (13.2 s for its 16 footprints): the queue empties when the last
        # footprint enters the window, 3 steps before the end; the request waits for the step after that
        stop = FIRST + (len(footprints) - 2) * (row.single + row.double) + 0.1
        body, n = re.subn(r'when = "time >= [0-9.]+ and pg.queue_size < 0.5"',
                          f'when = "time >= {stop:.2f} and pg.queue_size < 0.5"', body, count=1)
        assert n == 1, "walk_forward.toml has no stop event"
    if row.push is not None:
        at, fx, fy = row.push
        body = body.replace("\n[record]", f'''
[[events]]
name = "push"
when = "time >= {at:g}"
set = {{ "robot.push_force[1]" = {fx:g}, "robot.push_force[2]" = {fy:g} }}
[[events]]
name = "push ends"
when = "time >= {at + 0.1:g}"
set = {{ "robot.push_force[1]" = 0.0, "robot.push_force[2]" = 0.0 }}

[record]''', 1)
    source = "configs/stand.toml" if row.standing else "configs/walk_forward.toml"
    head = (f"# The walking suite (issue 12): {row.what}.\n"
            f"# {source} with only that changed. Generated by python -m cosot.models.walking.suite --write configs;\n"
            f"# do not edit, regenerate. Run by tests/test_walking_suite.py.\n")
    return head + body.replace('include = "params/', 'include = "../params/')


def graph_files(configs: Path) -> dict[str, str]:
    """suite file name -> text, from configs/walk_forward.toml and configs/stand.toml."""
    walk, stand = (configs / "walk_forward.toml").read_text(), (configs / "stand.toml").read_text()
    return {f"{row.name}.toml": graph_text(row, walk, stand) for row in ROWS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosot.models.walking.suite", description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", metavar="CONFIGS", type=Path, help="write CONFIGS/suite/*.toml (default: list them)")
    args = ap.parse_args(argv)
    if args.write is None:
        for row in ROWS:
            print(f"{row.name:20s} {row.what}")
        return 0
    folder = args.write / "suite"
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in graph_files(args.write).items():
        (folder / name).write_text(text)
        print(f"wrote {folder / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
