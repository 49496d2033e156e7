"""The house (DESIGN.md §1, docs/architecture.md): which folder may import which, no import cycles, and Talos'
numbers in models/robot/ only.

The import graph is read from the sources (ast), so a test needs no import of the modules themselves; imports
inside functions count as well as those at the top of a module.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "fmus", "orchestrator", "reports")
"""The folders of the ``cosot`` package (pyproject maps cosot.<folder> onto <folder>/)."""


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["cosot", *parts])


def _sources() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if "build" in path.relative_to(ROOT).parts[1:2]:
                continue
            found[_module_name(path)] = path
    return found


def _imports(name: str, path: Path, top_level_only: bool = False) -> set[str]:
    """The cosot modules ``name`` imports (``from x import y`` counts y when y is a module)."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    nodes = tree.body if top_level_only else ast.walk(tree)
    out: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("cosot.")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("cosot"):
                if node.module or node.level == 0:
                    out.add(target)
                out |= {f"{target}.{a.name}" for a in node.names}
    # a module's own packages are imported first by Python's machinery anyway: no edge to them
    return {m for m in out if not name.startswith(m + ".")}


SOURCES = _sources()


def _graph(top_level_only: bool = False) -> dict[str, set[str]]:
    return {name: {m for m in _imports(name, path, top_level_only) if m in SOURCES and m != name}
            for name, path in SOURCES.items()}


def _folder(module: str) -> str:
    return module.split(".")[1] if module.count(".") else ""


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of nodes (first = last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def _subpackage(module: str) -> str:
    """The folder whose cycles the house forbids: cosot.models.walking.pg.kernel -> cosot.models.walking,
    cosot.models.entity -> cosot.models, cosot.orchestrator.api -> cosot.orchestrator."""
    three = ".".join(module.split(".")[:3])
    if three != module and three in SOURCES and SOURCES[three].name == "__init__.py":
        return three
    if module in SOURCES and SOURCES[module].name == "__init__.py" and module.count(".") == 2:
        return module
    return ".".join(module.split(".")[:2])


def test_the_graph_is_read():
    graph = _graph()
    assert len(SOURCES) > 100
    assert "cosot.models.entity" in graph["cosot.models.walking.footsteps"]
    assert "cosot.models.robot.talos" in graph["cosot.models.walking.footsteps"]


def test_no_import_cycle_between_modules():
    """Imports at the top of modules form no cycle (a cycle breaks an import depending on which module is first)."""
    assert _cycle(_graph(top_level_only=True)) is None, " -> ".join(_cycle(_graph(top_level_only=True)))


def test_no_import_cycle_between_folders():
    """Not even through imports inside functions: models/walking, models/sot, models/robot, models/modelica,
    fmus/plant, ... depend on each other one way (the sot <-> walking cycle of wave 1 is gone)."""
    coarse: dict[str, set[str]] = {}
    for module, targets in _graph().items():
        src = _subpackage(module)
        coarse.setdefault(src, set()).update(_subpackage(t) for t in targets if _subpackage(t) != src)
    cycle = _cycle(coarse)
    assert cycle is None, " -> ".join(cycle)


ALLOWED = {
    "models": {"models"},
    "fmus": {"fmus", "models"},
    "orchestrator": {"orchestrator", "fmus", "reports"},
    "reports": {"reports", "models"},
}
"""folder -> the folders it may import (DESIGN.md §1: fmus -> models; the orchestrator never imports models/;
reports/ reads run folders and imports nothing from orchestrator/)."""

ORCHESTRATOR_TIES = {"cosot.orchestrator.cli", "cosot.orchestrator.demo", "cosot.orchestrator.postrun",
                     "cosot.orchestrator.validate", "cosot.orchestrator.api", "cosot.orchestrator.safe_area"}
"""The modules that tie building, running and reporting together, the only orchestrator modules importing fmus/
or reports/: the CLI, the Python API it calls (cosot's command parsers by default), what they share (the
post-run steps, so that `run(out=...)` writes what `cosot run` writes), the validation suite, and the SafeArea
study (it runs a sweep and fits its polygon from the runs' traces with reports/safe_area.py, as validate measures
its rows with reports/)."""


def test_imports_go_one_way():
    bad = []
    for module, targets in _graph().items():
        folder = _folder(module)
        for t in targets:
            tf = _folder(t)
            if tf not in ALLOWED[folder]:
                bad.append(f"{module} imports {t}")
            elif folder == "orchestrator" and tf != "orchestrator" and module not in ORCHESTRATOR_TIES:
                bad.append(f"{module} imports {t} (only the CLI may)")
    assert not bad, "\n".join(bad)


def test_cycle_and_direction_checks_can_fail(tmp_path):
    """The checks above catch what they are for: a two-module cycle, and models/ importing fmus/."""
    assert _cycle({"a": {"b"}, "b": {"a"}}) == ["a", "b", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
    fake = ROOT / "models" / "walking" / "footsteps.py"
    text = "from ...fmus import build\nfrom ..sot import kernel\n"
    tree_path = tmp_path / "footsteps.py"
    tree_path.write_text(text)
    got = _imports("cosot.models.walking.footsteps", tree_path)
    assert {"cosot.fmus.build", "cosot.models.sot.kernel"} <= got
    assert fake.exists()


# ---- Talos in one place -------------------------------------------------------------------------------------

def _talos_numbers() -> dict[float, str]:
    """The robot's numbers that must come from models/robot/ (value -> what it is)."""
    from cosot.models.robot import talos

    numbers = {talos.GRAVITY: "gravity", talos.WALKING_FEET_Y: "the walking stance's feet y",
               talos.WALKING_COM_HEIGHT: "the walking stance's CoM height"}
    numbers.update({v: "the sole size" for v in talos.SOLE_SIZE})
    for name in ("RIGHT_HAND_REST_IN_LEFT_SOLE", "RIGHT_HAND_REST_IN_RIGHT_SOLE"):
        numbers.update({round(v, 5): "a hand rest pose" for v in getattr(talos, name)[:3]})
    half = talos.half_sitting()[7:]
    # the SRDF's angles have six decimals; short ones (0.1) are common numbers, not Talos' own
    numbers.update({round(float(v), 6): "a half-sitting joint angle" for v in half if round(float(v), 3) != v})
    return numbers


_NUMBER = re.compile(r"(?<![\w.])(\d+\.\d+)(?![\w.])")


def _literals(path: Path):
    """(line, value) of every float literal in a Python (ast) or C (regex, comments removed) source."""
    text = path.read_text()
    if path.suffix == ".py":
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Constant) and type(node.value) is float:
                yield node.lineno, node.value
            elif (isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
                  and type(node.value.value) is int and node.value.value in (32, 38, 39)
                  and any(isinstance(t, ast.Name) and t.id in ("NJ", "NQ", "NV") for t in node.targets)):
                yield node.lineno, float(node.value.value)
    else:
        text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
        for lineno, line in enumerate(text.splitlines(), start=1):
            line = line.split("//")[0]
            for m in _NUMBER.finditer(line):
                yield lineno, float(m.group(1))
            if re.match(r"\s*#define\s+N[JQV]\s+\d+", line):
                yield lineno, 32.0


def _sources_outside_robot():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*")):
            rel = path.relative_to(ROOT)
            if path.suffix not in (".py", ".c", ".h") or rel.parts[:2] in (("models", "robot"), ("fmus", "build")):
                continue
            yield path


def test_no_talos_number_outside_models_robot():
    numbers = _talos_numbers()
    found = []
    for path in _sources_outside_robot():
        for line, value in _literals(path):
            key = next((k for k in numbers if abs(k - value) < 1e-12), None)
            if key is not None:
                found.append(f"{path.relative_to(ROOT)}:{line}: {value} ({numbers[key]}; take it from "
                             "models/robot/talos.py)")
            elif value == 32.0:
                found.append(f"{path.relative_to(ROOT)}:{line}: a joint count (use talos.NJ or the layout's size)")
    assert not found, "\n".join(found)


def test_the_literal_check_finds_a_pasted_number(tmp_path):
    numbers = _talos_numbers()
    bad = tmp_path / "x.py"
    bad.write_text("G = 9.81\nSOLE = (0.205, 0.122)\nNJ = 32\n")
    values = [v for _, v in _literals(bad)]
    assert all(any(abs(k - v) < 1e-12 for k in numbers) or v == 32.0 for v in values) and len(values) == 4
    c = tmp_path / "x.c"
    c.write_text("/* 9.81 in a comment */\n#define NJ 32\ndouble g = 9.81;\n")
    assert [v for _, v in _literals(c)] == [32.0, 9.81]


@pytest.mark.parametrize("config", sorted((ROOT / "configs").glob("*.toml")), ids=lambda p: p.name)
def test_configs_paste_no_posture(config):
    """A joint vector (32 numbers) is included from a parameter file (configs/params/), never pasted."""
    import tomllib

    def lists(value):
        if isinstance(value, dict):
            for v in value.values():
                yield from lists(v)
        elif isinstance(value, list):
            if len(value) == 32 and all(isinstance(v, (int, float)) for v in value):
                yield value
            for v in value:
                yield from lists(v)

    assert not list(lists(tomllib.loads(config.read_text())))


# ---- the newcomer's walk-through ------------------------------------------------------------------------------

def _walkthrough_blocks() -> dict[str, str]:
    """The code blocks of docs/architecture.md marked ``<!-- walkthrough: FILE -->``, by file name."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    blocks = re.findall(r"<!-- walkthrough: (\S+) -->\n```\w*\n(.*?)```", text, flags=re.S)
    return dict(blocks)


def test_the_walkthrough_of_the_docs(tmp_path):
    """'How to add an entity', as written: the toy module in a temporary folder, registered, built (both FMI
    versions, into a temporary build root), named in a graph and run through the orchestrator."""
    import os
    import subprocess
    import sys

    blocks = _walkthrough_blocks()
    assert list(blocks) == ["toy_lag.py", "build.py", "toy.toml", "run.py"]
    for name, code in blocks.items():
        (tmp_path / name).write_text(code)
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "COSOT_BUILD_DIR": str(tmp_path / "build")}
    script = blocks["build.py"] + "\n" + blocks["run.py"]
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    fmi2, fmi3, status, y = done.stdout.split()
    assert Path(fmi2).is_file() and Path(fmi3).is_file() and Path(fmi3).parent.name == "fmi3"
    assert status == "ok"
    assert abs(float(y) - (1 - (1 - 0.01 / 0.5) ** 200)) < 1e-12   # explicit Euler, 200 steps of 10 ms
