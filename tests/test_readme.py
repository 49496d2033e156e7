"""The README and docs/example.ipynb run as they are written: their examples are extracted and executed here.

* every ```python block of README.md runs, in order, in a folder holding a copy
  of configs/ (the examples name configs by their paths from the checkout);
* the ```toml graph file of "Graph description files" loads, and runs for a
  short while;
* every `make X` the README's set-up block names is a Makefile target;
* the "Commands" table and the CLI agree: each `cosot SUB ...` row is a
  subcommand, each option the row lists is one the subcommand accepts, and
  every subcommand has a row;
* the code cells of docs/example.ipynb run in order.

The examples are read from the files at test time, so an edit of the README
that breaks an example fails here.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
from pathlib import Path

import pytest

from cosot.orchestrator import cli
from cosot.orchestrator.api import load_system

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
NOTEBOOK = ROOT / "docs" / "example.ipynb"


def blocks(text: str, language: str) -> list[tuple[int, str]]:
    """(line of the opening fence, code) of every fenced block in ``language``."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        if lines[i].strip() == f"```{language}":
            start, body = i + 1, []
            i += 1
            while i < len(lines) and lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            out.append((start, "\n".join(body) + "\n"))
        i += 1
    return out


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A folder with a copy of configs/, as the checkout the examples are written from."""
    shutil.copytree(ROOT / "configs", tmp_path / "configs")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return tmp_path


def run_code(code: str, where: str, namespace: dict) -> None:
    exec(compile(code, where, "exec"), namespace)  # noqa: S102 -- the README's own examples


def test_the_readme_has_examples():
    """The extraction below finds what it should (a README rewritten without fences would pass vacuously)."""
    text = README.read_text()
    assert blocks(text, "python"), "README.md has no ```python block"
    assert blocks(text, "toml"), "README.md has no ```toml block"
    assert blocks(text, "sh"), "README.md has no ```sh block"


def test_python_examples_run(workdir):
    namespace: dict = {"__name__": "__readme__"}
    for line, code in blocks(README.read_text(), "python"):
        run_code(code, f"README.md:{line}", namespace)
    result = namespace.get("result")
    assert result is not None and result.status == "ok", "the API example's run did not end ok"
    assert (workdir / "runs" / "mine" / "summary.json").is_file(), "run(out=...) wrote no summary.json"
    assert (workdir / "runs" / "mine" / "traces.parquet").is_file()


def test_graph_file_example_loads_and_runs(workdir):
    (line, toml), = [b for b in blocks(README.read_text(), "toml")
                     if "[[components]]" in b[1]][:1]
    path = workdir / "configs" / "readme_example.toml"
    path.write_text(toml)
    system = load_system(path)
    result = system.run()  # the whole run, through its event
    assert result.status == "ok", f"README.md:{line}: the graph file example ended {result.status}"


def test_make_targets_exist():
    targets = set(re.findall(r"^([A-Za-z][\w-]*):", (ROOT / "Makefile").read_text(), re.M))
    named = {m for _, code in blocks(README.read_text(), "sh") for m in re.findall(r"^make (\w+)", code, re.M)}
    assert named, "the set-up block names no make target"
    assert named <= targets, f"README names make targets the Makefile lacks: {sorted(named - targets)}"


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    p = cli.parser()
    action = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _table_rows() -> list[tuple[int, str]]:
    """(line, command cell) of each row of the README's "Commands" table."""
    lines = README.read_text().splitlines()
    start = lines.index("## Commands")
    rows = []
    for i in range(start + 1, len(lines)):
        if lines[i].startswith("## "):
            break
        m = re.match(r"^\| `(cosot [^`]*)` \|", lines[i])
        if m:
            rows.append((i + 1, m.group(1)))
    return rows


def test_commands_table_matches_the_cli():
    subs = _subcommands()
    rows = _table_rows()
    documented = set()
    for line, command in rows:
        words = command.split()
        if words[1].startswith("--"):  # cosot --version
            assert words[1] in {o for a in cli.parser()._actions for o in a.option_strings}, f"README.md:{line}"
            continue
        name = words[1]
        assert name in subs, f"README.md:{line}: `cosot {name}` is no subcommand (have {sorted(subs)})"
        documented.add(name)
        accepted = {o for a in subs[name]._actions for o in a.option_strings}
        listed = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", command))
        assert listed <= accepted, f"README.md:{line}: `cosot {name}` has no option {sorted(listed - accepted)}"
    assert set(subs) <= documented, f"subcommands without a README row: {sorted(set(subs) - documented)}"


def test_notebook_example_runs(workdir):
    cells = json.loads(NOTEBOOK.read_text())["cells"]
    code = [c for c in cells if c["cell_type"] == "code"]
    assert len(code) >= 3, "docs/example.ipynb lost its code cells"
    namespace: dict = {"__name__": "__notebook__"}
    for i, cell in enumerate(code):
        run_code("".join(cell["source"]), f"docs/example.ipynb:cell {i + 1}", namespace)
    assert namespace["frame"].shape[0] > 0
    assert (workdir / "figure.png").stat().st_size > 0
