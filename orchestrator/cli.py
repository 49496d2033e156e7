"""The `cosot` command: the one place that ties building, checking and running together.

Commands import what they need when they run, so `cosot --help` stays quick.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _cmd_build(args: argparse.Namespace) -> int:
    from ..fmus import entities
    from ..fmus.build import BuildError, build

    names = args.names or sorted(entities.ENTITIES)
    unknown = [n for n in names if n not in entities.ENTITIES]
    if unknown:
        print(f"cosot build: unknown entity {', '.join(unknown)} (known: {', '.join(sorted(entities.ENTITIES))})",
              file=sys.stderr)
        return 2
    for name in names:
        try:
            result = build(entities.spec(name), root=args.out, force=args.force, log=print)
        except BuildError as exc:
            print(f"cosot build: {exc}", file=sys.stderr)
            return 1
        if result.rebuilt:
            print(f"  {result.fmi2}\n  {result.fmi3}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from ..fmus.check import check_fmu, report

    status = 0
    for path in args.fmus:
        if not Path(path).is_file():
            print(f"cosot check: {path}: no such file", file=sys.stderr)
            status = 2
            continue
        ok, text = report(path, check_fmu(path))
        print(text)
        status = status or (0 if ok else 1)
    return status


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    return run_demo(Path(args.out))


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosot", description="co-simulation toolchain for whole-body humanoid control")
    sub = p.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build entities into FMI 2.0 and 3.0 FMUs (only what changed)")
    b.add_argument("names", nargs="*", help="entities to build (default: all)")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    b.add_argument("--out", type=Path, default=None, help="build folder (default: fmus/build or $COSOT_BUILD_DIR)")
    b.set_defaults(run=_cmd_build)

    c = sub.add_parser("check", help="validate FMUs with FMPy and the project's own checks")
    c.add_argument("fmus", nargs="+", help=".fmu files")
    c.set_defaults(run=_cmd_check)

    d = sub.add_parser("demo", help="build every FMU and simulate each with FMPy")
    d.add_argument("--out", default="runs/demo", help="where the result CSV files go (default: runs/demo)")
    d.set_defaults(run=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print("cosot: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
