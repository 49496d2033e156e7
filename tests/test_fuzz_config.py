"""Fuzzing the TOML loader and the SSP reader (hypothesis): whatever the input, a ConfigError or a System.

Three targets: structured TOML graph files (random tables, keys and values of every TOML type), byte-level
mutations of the corpus in tests/fuzz_corpus/ (TOML files and SSD/SSV documents), and random .ssp archives
(hostile entry names, damaged and generated SystemStructure.ssd). A crash is any other exception, a
hang past the deadline, or a file written outside the case's folder.

Each target runs for ``COSOT_FUZZ_SECONDS`` seconds (default 3 in the suite; ``COSOT_FUZZ_SECONDS=120``
for the long local run), in rounds of hypothesis examples with fresh random seeds.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
import warnings
import zipfile
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cosot.orchestrator.api import read_system  # noqa: E402
from cosot.orchestrator.system import ConfigError  # noqa: E402

CORPUS = Path(__file__).resolve().parent / "fuzz_corpus"
SECONDS = float(os.environ.get("COSOT_FUZZ_SECONDS", "3"))
STATS: dict[str, int] = {}

KEYS = ["name", "start_time", "stop_time", "step", "master", "order", "algebraic_loops", "tolerance",
        "max_iterations", "fmu", "fmi", "parameters", "parsecmd", "include", "from", "to", "when", "set", "plug",
        "unplug", "once", "signals", "format", "interval", "rerun", "B[2]", "x", ""]
TABLES = ["system", "components", "connections", "events", "record", "components.parameters", "other"]
WORDS = ["a", "b", "a.y", "a.y[1]", "a.y[0:2]", "a.y -> b.u", "gauss-seidel", "jacobi", "iterate", "csv", "parquet",
         "*", "time > 0.5", "9 ** 9 ** 9 > 1", "-" * 300 + "1", "../../x", "/dev/zero", "C:/x", "\x00", "é", "B[0]"]


def _toml_value(draw, depth: int = 0):
    kinds = ["int", "float", "bool", "str", "word"] + (["list", "table"] if depth < 3 else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "int":
        return draw(st.integers(min_value=-(2 ** 63), max_value=2 ** 63 - 1))
    if kind == "float":
        return draw(st.floats(allow_nan=True, allow_infinity=True))
    if kind == "bool":
        return draw(st.booleans())
    if kind == "str":
        return draw(st.text(max_size=30))
    if kind == "word":
        return draw(st.sampled_from(WORDS))
    if kind == "list":
        return [_toml_value(draw, depth + 1) for _ in range(draw(st.integers(0, 4)))]
    return {draw(st.sampled_from(KEYS)): _toml_value(draw, depth + 1) for _ in range(draw(st.integers(0, 3)))}


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{ " + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + " }"


@st.composite
def toml_documents(draw) -> str:
    lines = [f"{json.dumps(draw(st.sampled_from(TABLES[:5] + KEYS)))} = {_toml(_toml_value(draw))}"
             for _ in range(draw(st.integers(0, 3)))]  # top-level keys, tables given as values included
    for _ in range(draw(st.integers(0, 8))):
        table = draw(st.sampled_from(TABLES))
        array = table in ("components", "connections", "events") and draw(st.booleans()) or \
            (table not in ("system", "record", "components.parameters") and draw(st.booleans()))
        lines.append(f"[[{table}]]" if array else f"[{table}]")
        for _ in range(draw(st.integers(0, 6))):
            lines.append(f"{json.dumps(draw(st.sampled_from(KEYS)))} = {_toml(_toml_value(draw))}")
    return "\n".join(lines) + "\n"


@st.composite
def mutated(draw, suffixes) -> tuple[str, bytes]:
    files = sorted(p for p in CORPUS.iterdir() if p.suffix in suffixes)
    source = draw(st.sampled_from(files))
    data = bytearray(source.read_bytes())
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "duplicate", "token"]))
        at = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip" and data:
            data[at] = draw(st.integers(0, 255))
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del data[at: at + draw(st.integers(1, 64))]
        elif op == "duplicate":
            n = draw(st.integers(1, 200))
            data[at:at] = data[at: at + n] * draw(st.integers(1, 5))
        else:
            token = draw(st.sampled_from(["<!DOCTYPE x>", "nan", "1e308", "-1", '"', "[", "]]", "..", "\\u0000",
                                          "\xff", "0", "inf", "<", "&amp;", "&e;", "=", "\n[[components]]\n"]))
            data[at:at] = token.encode("utf-8", "surrogateescape") if isinstance(token, str) else token
    return source.suffix, bytes(data)


def _expect_config_error(path: Path) -> None:
    try:
        read_system(path)
    except ConfigError as exc:
        assert "\n" not in str(exc), str(exc)


def _run_for(name: str, strategy, body) -> None:
    """Rounds of hypothesis examples, each round with a fresh seed, until SECONDS have passed."""
    count = [0]

    @settings(max_examples=100, deadline=2000, database=None, suppress_health_check=list(HealthCheck))
    @given(strategy)
    def round_(case):
        count[0] += 1
        with tempfile.TemporaryDirectory(prefix="cosot-fuzz-") as d:
            before = set(os.listdir(tempfile.gettempdir()))
            body(Path(d), case)
            left = set(os.listdir(tempfile.gettempdir())) - before
            assert not left, left

    end = time.monotonic() + SECONDS
    while True:
        round_()
        if time.monotonic() >= end:
            break
    STATS[name] = count[0]
    print(f"fuzz {name}: {count[0]} examples in {SECONDS:g} s, 0 crashes")


def test_fuzz_toml_documents():
    def body(folder: Path, text: str):
        path = folder / "case.toml"
        path.write_text(text, errors="surrogateescape")
        _expect_config_error(path)

    _run_for("toml documents", toml_documents(), body)


def test_fuzz_mutated_corpus():
    def body(folder: Path, case):
        suffix, data = case
        path = folder / ("case" + (".ssd" if suffix in (".ssd", ".ssv") else suffix))
        path.write_bytes(data)
        if suffix == ".ssv":  # a parameter file, bound from a bare .ssd next to it
            (folder / "p.ssv").write_bytes(data)
            path.write_text((CORPUS / "ssd_simple.ssd").read_text().replace("resources/root.ssv", "p.ssv"))
        _expect_config_error(path)

    _run_for("mutated corpus", mutated({".toml", ".ssd", ".ssv"}), body)


ENTRY_NAMES = ["SystemStructure.ssd", "resources/a.fmu", "resources/root.ssv", "../evil", "/abs", "C:/x", "a\\b",
               "resources/../../x", "resources/", "x" * 300, "resources/a.fmu/"]


@st.composite
def ssp_archives(draw):
    entries = []
    for _ in range(draw(st.integers(0, 5))):
        name = draw(st.sampled_from(ENTRY_NAMES))
        kind = draw(st.sampled_from(["corpus", "mutated", "bytes"]))
        if kind == "corpus":
            data = (CORPUS / "ssd_simple.ssd").read_bytes()
        elif kind == "mutated":
            data = draw(mutated({".ssd"}))[1]
        else:
            data = draw(st.binary(max_size=64))
        entries.append((name, data))
    return entries


def test_fuzz_ssp_archives():
    def body(folder: Path, entries):
        path = folder / "case.ssp"
        with zipfile.ZipFile(path, "w") as z, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # duplicate names, on purpose
            for name, data in entries:
                z.writestr(name, data)
        old = os.environ.get("COSOT_CACHE_DIR")
        os.environ["COSOT_CACHE_DIR"] = str(folder / "cache")
        try:
            _expect_config_error(path)
        finally:
            if old is None:
                del os.environ["COSOT_CACHE_DIR"]
            else:
                os.environ["COSOT_CACHE_DIR"] = old

    _run_for("ssp archives", ssp_archives(), body)
