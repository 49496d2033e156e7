"""Every FMI variable type in foreign FMUs (issue 18, part 5): read, set, connected, recorded.

Four FMUs are built here, each with an input, a parameter and an output of every type it has (output =
f(input, parameter)), a step counter ``n`` and its parity ``odd``:

* ``Types2``: pythonfmu, FMI 2.0 (Real, Integer, Boolean, String), tests/foreign_types/Types2.py;
* ``Types3``: pythonfmu3, FMI 3.0 (Float64, Int32, Int64, UInt64, Boolean, String, an Enumeration),
  tests/foreign_types/Types3.py;
* ``AllTypes2`` and ``AllTypes3``: C (tests/foreign_types/typed_fmu.c), for what the Python exporters lack: an
  FMI 2.0 Enumeration and Integer vector; FMI 3.0 Float32, Int8..UInt64, Binary, an Int16 array.

f is: a sum for numbers (integers wrap at their width), xor for Booleans, p then in for Strings and Binaries,
max for an Enumeration.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from cosot.orchestrator.api import load_system
from cosot.orchestrator.fmu import read_ports
from cosot.orchestrator.system import ConfigError

HERE = Path(__file__).resolve().parent / "foreign_types"
MODE = {"off": 1, "slow": 2, "fast": 3}


# ---------------------------------------------------------------------------------------------- the C FMUs

@dataclass
class Var:
    name: str
    type: str  # the FMI type of the FMU's version ("Integer", "Int16", "Enumeration", ...)
    causality: str
    start: str | None = None
    size: int = 1


C_KINDS = {"Real": "K_F64", "Float64": "K_F64", "Float32": "K_F32", "Int8": "K_I8", "UInt8": "K_U8",
           "Int16": "K_I16", "UInt16": "K_U16", "Integer": "K_I32", "Int32": "K_I32", "UInt32": "K_U32",
           "Int64": "K_I64", "UInt64": "K_U64", "Boolean": "K_BOOL", "String": "K_STR", "Binary": "K_BIN",
           "Enumeration": "K_ENUM"}
CAUSALITY = {"independent": "C_INDEPENDENT", "input": "C_INPUT", "parameter": "C_PARAMETER", "output": "C_OUTPUT"}

# (base name, FMI type, input start, parameter start, size)
TRIPLES3 = [("f64", "Float64", "0.5", "1.25", 1), ("f32", "Float32", "0", "0.5", 1), ("i8", "Int8", "0", "-3", 1),
            ("u8", "UInt8", "0", "7", 1), ("i16", "Int16", "0", "300", 1), ("u16", "UInt16", "0", "60000", 1),
            ("i32", "Int32", "0", "-70000", 1), ("u32", "UInt32", "0", "4000000000", 1),
            ("i64", "Int64", "0", "-5", 1), ("u64", "UInt64", "0", "5", 1), ("b", "Boolean", "false", "false", 1),
            ("s", "String", "", "p:", 1), ("bin", "Binary", "", "ff00", 1), ("e", "Enumeration", "1", "2", 1),
            ("a16", "Int16", "0 0 0", "1 2 3", 3)]
TRIPLES2 = [("r", "Real", "0.5", "1.25", 1), ("i", "Integer", "0", "-7", 1), ("b", "Boolean", "false", "false", 1),
            ("s", "String", "", "p:", 1), ("e", "Enumeration", "1", "2", 1), ("k", "Integer", "0 0", "10 20", 2)]


def _table(version: int) -> list[Var]:
    out = [Var("time", "Float64", "independent")] if version == 3 else []
    for base, fmi_type, start_in, start_p, size in (TRIPLES3 if version == 3 else TRIPLES2):
        out += [Var(f"{base}_in", fmi_type, "input", start_in, size),
                Var(f"{base}_p", fmi_type, "parameter", start_p, size),
                Var(f"{base}_out", fmi_type, "output", None, size)]
    out += [Var("n", "UInt16" if version == 3 else "Integer", "output"), Var("odd", "Boolean", "output"),
            Var("s_len", "UInt32" if version == 3 else "Integer", "output")]
    if version == 3:
        out += [Var("bin_len", "UInt32", "output"), Var("bin_sum", "UInt32", "output")]
    return out


def _c_string(text: str | None) -> str:
    return "NULL" if text is None else '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _xml(version: int, name: str, token: str, table: list[Var], vrs: list[int]) -> str:
    items = "".join(f'<Item name="{k}" value="{v}"/>' for k, v in MODE.items())
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    if version == 3:
        lines += [f'<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{token}">',
                  f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"/>',
                  f'  <TypeDefinitions><EnumerationType name="Mode">{items}</EnumerationType></TypeDefinitions>',
                  '  <DefaultExperiment startTime="0" stopTime="0.1" stepSize="0.01"/>', '  <ModelVariables>']
        for var, vr in zip(table, vrs):
            variability = {"independent": "continuous", "parameter": "tunable"}.get(
                var.causality, "continuous" if var.type.startswith("Float") else "discrete")
            attrs = f'name="{var.name}" valueReference="{vr}" causality="{var.causality}" variability="{variability}"'
            tag = var.type
            if tag == "Enumeration":
                attrs += ' declaredType="Mode"'
            body = ""
            if var.start is not None and tag in ("String", "Binary"):
                body = f'<Start value="{var.start}"/>'
            elif var.start is not None:
                attrs += f' start="{var.start}"'
            if var.name == "i16_in":
                attrs += ' min="-1000" max="1000"'  # a range of its own, narrower than Int16's
            if var.size > 1:
                body += f'<Dimension start="{var.size}"/>'
            lines.append(f"    <{tag} {attrs}>{body}</{tag}>")
        lines += ["  </ModelVariables>", "  <ModelStructure>"]
        lines += [f'    <Output valueReference="{vr}" dependencies=""/>' for var, vr in zip(table, vrs)
                  if var.causality == "output"]
        lines += [f'    <InitialUnknown valueReference="{vr}" dependencies=""/>' for var, vr in zip(table, vrs)
                  if var.causality == "output"]
        lines += ["  </ModelStructure>", "</fmiModelDescription>"]
        return "\n".join(lines) + "\n"
    lines += [f'<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{token}" '
              'variableNamingConvention="structured">',
              f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"/>',
              f'  <TypeDefinitions><SimpleType name="Mode"><Enumeration>{items}</Enumeration></SimpleType>'
              '</TypeDefinitions>', '  <DefaultExperiment startTime="0" stopTime="0.1" stepSize="0.01"/>',
              '  <ModelVariables>']
    index, outputs = 0, []
    for var, vr in zip(table, vrs):
        starts = (var.start or "").split() if var.type != "String" else [var.start] * var.size
        for k in range(var.size):
            index += 1
            name_k = var.name if var.size == 1 else f"{var.name}[{k + 1}]"
            variability = "tunable" if var.causality == "parameter" else \
                ("continuous" if var.type == "Real" else "discrete")
            start = f' start="{starts[k]}"' if var.start is not None else ""
            declared = ' declaredType="Mode"' if var.type == "Enumeration" else ""
            lines.append(f'    <ScalarVariable name="{name_k}" valueReference="{vr + k}" causality="{var.causality}" '
                         f'variability="{variability}"><{var.type}{declared}{start}/></ScalarVariable>')
            if var.causality == "output":
                outputs.append(index)
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def build_c_fmu(version: int, folder: Path) -> Path:
    """AllTypes2.fmu or AllTypes3.fmu from typed_fmu.c and the table above, compiled with gcc."""
    name = f"AllTypes{version}"
    token = f"{{cosot-tests-alltypes-{version}}}"
    table = _table(version)
    vrs, vr = [], 0 if version == 3 else 1
    for var in table:
        vrs.append(vr)
        vr += var.size if version == 2 else 1
    index = {var.name: i for i, var in enumerate(table)}
    first = next(i for i, var in enumerate(table) if var.causality == "input")
    header = [f"#define MODEL_TOKEN {_c_string(token)}", f"#define N_VARS {len(table)}",
              f"#define FIRST_TRIPLE {first}", f"#define N_TRIPLES {len(TRIPLES3 if version == 3 else TRIPLES2)}",
              f"#define VAR_N {index['n']}", f"#define VAR_ODD {index['odd']}", f"#define VAR_SLEN {index['s_len']}",
              f"#define STR_OUT {index['s_out']}", f"#define VAR_BLEN {index.get('bin_len', -1)}",
              f"#define VAR_BSUM {index.get('bin_sum', -1)}", f"#define BIN_OUT {index.get('bin_out', -1)}",
              "static const var_def VARS[] = {"]
    header += [f"    {{{_c_string(var.name)}, {vr}, {C_KINDS[var.type]}, {CAUSALITY[var.causality]}, {var.size}, "
               f"{_c_string(var.start)}}}," for var, vr in zip(table, vrs)]
    header.append("};")
    src = folder / f"src{version}"
    src.mkdir(parents=True)
    (src / "vars.h").write_text("\n".join(header) + "\n")
    binary = src / f"{name}.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-std=c11", "-Wall", "-Wextra", "-Werror",
                    "-D_POSIX_C_SOURCE=200809L", f"-DFMI_VERSION={version}", f"-I{src}", str(HERE / "typed_fmu.c"),
                    "-o", str(binary)], check=True, capture_output=True, text=True)
    fmu = folder / f"{name}.fmu"
    platform = "x86_64-linux" if version == 3 else "linux64"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", _xml(version, name, token, table, vrs))
        z.write(binary, f"binaries/{platform}/{name}.so")
    return fmu


def build_pythonfmu(script: str, folder: Path) -> Path:
    module = "pythonfmu" if script == "Types2.py" else "pythonfmu3"
    (folder / script).write_text((HERE / script).read_text())
    subprocess.run([sys.executable, "-m", module, "build", "-f", str(folder / script), "-d", str(folder)],
                   check=True, capture_output=True, cwd=folder)
    return folder / script.replace(".py", ".fmu")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("foreign_types")
    return {"Types2": build_pythonfmu("Types2.py", d), "Types3": build_pythonfmu("Types3.py", d),
            "AllTypes2": build_c_fmu(2, d), "AllTypes3": build_c_fmu(3, d)}


def graph(tmp_path: Path, text: str, name: str = "g.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def component(name: str, fmu: Path, parameters: str = "") -> str:
    text = f'[[components]]\nname = "{name}"\nfmu = "{fmu}"\n'
    return text + (f"[components.parameters]\n{parameters}\n" if parameters else "")


SYSTEM = '[system]\nstop_time = 0.05\nstep = 0.01\n\n'


def config_error(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_system(path).run(reports="none")
    return str(info.value)


def run(path: Path, out: Path | None = None, **kwargs):
    result = load_system(path).run(out, reports="none", **kwargs)
    assert result.status == "ok", result.error
    return result


# ---------------------------------------------------------------------------------------------- reading

def test_every_type_is_read_with_its_start_values_falsy_ones_included(fmus):
    """Types, sizes, start values (false, 0, "" and an empty Binary are start values), ranges and items."""
    from fmpy import read_model_description

    ports = read_ports(read_model_description(str(fmus["AllTypes3"])))
    got = {name: (p.type, p.kind.name, p.size, p.start) for name, p in ports.items() if name.endswith("_in")}
    assert got == {
        "f64_in": ("Float64", "Float64", 1, [0.5]), "f32_in": ("Float32", "Float32", 1, [0.0]),
        "i8_in": ("Int8", "Int8", 1, [0]), "u8_in": ("UInt8", "UInt8", 1, [0]), "i16_in": ("Int16", "Int16", 1, [0]),
        "u16_in": ("UInt16", "UInt16", 1, [0]), "i32_in": ("Int32", "Int32", 1, [0]),
        "u32_in": ("UInt32", "UInt32", 1, [0]), "i64_in": ("Int64", "Int64", 1, [0]),
        "u64_in": ("UInt64", "UInt64", 1, [0]), "b_in": ("Boolean", "Boolean", 1, [False]),
        "s_in": ("String", "String", 1, [""]), "bin_in": ("Binary", "Binary", 1, [b""]),
        "e_in": ("Enumeration", "Int64", 1, [1]), "a16_in": ("Int16", "Int16", 3, [0, 0, 0])}
    assert ports["e_p"].items == MODE and ports["e_p"].declared == "Mode"
    assert ports["u32_p"].start == [4000000000] and ports["bin_p"].start == [b"\xff\x00"]
    assert ports["s_p"].start == ["p:"] and ports["a16_p"].start == [1, 2, 3]
    assert ports["n"].start == [None]  # an output without a start

    ports2 = read_ports(read_model_description(str(fmus["AllTypes2"])))
    got2 = {name: (p.type, p.kind.name, p.size, p.start) for name, p in ports2.items() if name.endswith("_in")}
    assert got2 == {"r_in": ("Real", "Float64", 1, [0.5]), "i_in": ("Integer", "Int32", 1, [0]),
                    "b_in": ("Boolean", "Boolean", 1, [False]), "s_in": ("String", "String", 1, [""]),
                    "e_in": ("Enumeration", "Int32", 1, [1]), "k_in": ("Integer", "Int32", 2, [0, 0])}
    assert ports2["e_in"].items == MODE
    python2 = read_ports(read_model_description(str(fmus["Types2"])))
    assert [python2[n].start for n in ("r_in", "i_in", "b_in", "s_in")] == [[0.0], [0], [False], [""]]
    python3 = read_ports(read_model_description(str(fmus["Types3"])))
    assert [python3[n].start for n in ("i64_in", "u64_in", "b_in", "s_in", "e_in")] == [[0], [0], [False], [""], [1]]


@pytest.mark.parametrize("name", ["Types2", "Types3", "AllTypes2", "AllTypes3"])
def test_unconnected_inputs_with_falsy_start_values_run(fmus, tmp_path, name):
    """Inputs starting at false, 0 or "" are inputs with a start value: the FMU runs alone, unconnected."""
    result = run(graph(tmp_path, SYSTEM + component("a", fmus[name])))
    assert result["a.n"].tolist() == [0, 1, 2, 3, 4, 5]
    assert result["a.odd"].tolist() == [False, True, False, True, False, True]
    assert result["a.b_out"].dtype == np.bool_ and not result["a.b_out"].any()  # false xor false


# ---------------------------------------------------------------------------------------------- parameters

ALL3 = """f64_p = 2.5
f32_p = 0.25
i8_p = -128
u8_p = 255
i16_p = -32768
u16_p = 65535
i32_p = -2147483648
u32_p = 4294967295
i64_p = -9223372036854775808
u64_p = 18446744073709551615
b_p = true
s_p = "hello "
s_in = "world"
bin_p = "00ff10"
bin_in = "ab"
e_p = "fast"
a16_p = [-1, 0, 32767]
"a16_in[2]" = 7
i8_in = 0
b_in = false
"""
ALL3_OUT = {"f64_out": 3.0, "f32_out": 0.25, "i8_out": -128, "u8_out": 255, "i16_out": -32768, "u16_out": 65535,
            "i32_out": -2 ** 31, "u32_out": 2 ** 32 - 1, "i64_out": -2 ** 63, "u64_out": 2 ** 64 - 1, "b_out": True,
            "e_out": 3, "a16_out[1]": -1, "a16_out[2]": 7, "a16_out[3]": 32767, "s_len": 11, "bin_len": 4,
            "bin_sum": 0 + 255 + 16 + 171}
ALL3_TYPES = {"f64_out": pa.float64(), "f32_out": pa.float32(), "i8_out": pa.int8(), "u8_out": pa.uint8(),
              "i16_out": pa.int16(), "u16_out": pa.uint16(), "i32_out": pa.int32(), "u32_out": pa.uint32(),
              "i64_out": pa.int64(), "u64_out": pa.uint64(), "b_out": pa.bool_(), "e_out": pa.int64(),
              "a16_out[1]": pa.int16(), "n": pa.uint16(), "odd": pa.bool_(), "s_len": pa.uint32()}


def test_parameters_of_every_fmi3_type_from_toml_reach_the_outputs_exactly(fmus, tmp_path):
    """Every FMI 3.0 type set from the graph file, at the ends of its range (UInt64 2^64 - 1, Int64 -2^63), comes
    back exactly in the results and in traces.parquet, each column of its own Arrow type; one element of an Int16
    array set alone keeps the others' start values."""
    result = run(graph(tmp_path, SYSTEM + component("a", fmus["AllTypes3"], ALL3)), tmp_path / "run")
    table = pq.read_table(tmp_path / "run" / "traces.parquet")
    for name, value in ALL3_OUT.items():
        assert result[f"a.{name}"].tolist() == [value] * 6, name
        assert table.column(f"a.{name}").to_pylist() == [value] * 6, name
    for name, arrow_type in ALL3_TYPES.items():
        assert table.schema.field(f"a.{name}").type == arrow_type, name
    assert result["a.u64_out"].dtype == np.uint64 and result["a.i8_out"].dtype == np.int8
    meta = table.schema.field("a.e_out").metadata
    assert meta[b"type"] == b"Enumeration Mode" and meta[b"items"] == b"off=1, slow=2, fast=3"
    assert table.schema.field("a.u8_out").metadata[b"type"] == b"UInt8"
    assert table.schema.field("a.f64_out").metadata is None  # a Float64 column as before: no type said
    assert "a.s_out" not in result.traces and "a.bin_out" not in result.traces  # Strings, Binaries: not carried
    arrow = result.to_arrow()
    assert arrow.schema.field("a.u64_out").type == pa.uint64() and arrow.schema.field("a.odd").type == pa.bool_()


@pytest.mark.parametrize("name, parameters, expected", [
    ("Types2", 'r_p = 0.5\ni_p = -4\nb_p = true\ns_p = "abc"\ni_in = 10\n',
     {"r_out": 0.5, "i_out": 6, "b_out": True, "s_len": 3}),
    ("Types3", 'f64_p = -1.0\ni32_p = 7\ni64_p = 4611686018427387904\nu64_p = 9007199254740993\nb_p = true\n'
               's_p = ""\ns_in = "xy"\ne_p = "off"\ne_in = 3\n',
     {"f64_out": -1.0, "i32_out": 7, "i64_out": 2 ** 62, "u64_out": 2 ** 53 + 1, "b_out": True, "s_len": 2,
      "e_out": 3}),
    ("AllTypes2", 'r_p = 2.0\ni_p = 2147483647\nb_p = 1\ns_p = "12345"\ne_p = "slow"\ne_in = "fast"\n'
                  'k_p = [5, -5]\n"k_in[2]" = 1\n',
     {"r_out": 2.5, "i_out": 2 ** 31 - 1, "b_out": True, "s_len": 5, "e_out": 3, "k_out[1]": 5, "k_out[2]": -4}),
])
def test_parameters_of_every_type_reach_the_outputs(fmus, tmp_path, name, parameters, expected):
    """pythonfmu's FMI 2.0, pythonfmu3's FMI 3.0 and the C FMI 2.0 FMU: each type's parameter (and some inputs'
    start values) from TOML, observed in the outputs (Int64 and UInt64 past 2^53 exactly; a Boolean as 1 too, as
    --set gives it; an Enumeration by item name)."""
    result = run(graph(tmp_path, SYSTEM + component("a", fmus[name], parameters)))
    for port, value in expected.items():
        assert result[f"a.{port}"].tolist() == [value] * 6, port


# ---------------------------------------------------------------------------------------------- connections

FOUR = SYSTEM.replace("0.05", "0.08") + component("p2", "{Types2}") + component("c2", "{AllTypes2}") + \
    component("c3", "{AllTypes3}", 'e_p = "fast"\n') + component("p3", "{Types3}") + """
[[connections]]
from = "p2.n"
to = "c2.i_in"
[[connections]]
from = "p2.odd"
to = "c2.b_in"
[[connections]]
from = "p2.i_out"
to = "c2.k_in[2]"
[[connections]]
from = "c2.n"
to = "c3.i64_in"
[[connections]]
from = "c2.odd"
to = "c3.b_in"
[[connections]]
from = "c2.e_out"
to = "c3.i32_in"
[[connections]]
from = "c3.n"
to = "p3.i32_in"
[[connections]]
from = "c3.e_out"
to = "p3.e_in"
[[connections]]
from = "c3.odd"
to = "p3.b_in"
[[connections]]
from = "c3.a16_out[3]"
to = "p3.i64_in"
"""


def _four(fmus, tmp_path, master="gauss-seidel") -> Path:
    text = FOUR.format(**{k: v for k, v in fmus.items()})
    return graph(tmp_path, text.replace("[system]\n", f'[system]\nmaster = "{master}"\n'))


@pytest.mark.parametrize("loop", ["c", "python"])
def test_integers_booleans_and_enumerations_flow_between_fmus(fmus, tmp_path, monkeypatch, loop):
    """pythonfmu (FMI 2.0) -> C (FMI 2.0) -> C (FMI 3.0) -> pythonfmu3 (FMI 3.0), Gauss-Seidel: Integer -> Integer,
    Boolean -> Boolean (an fmi2Boolean into an fmi3Boolean too), Integer -> Int64, an Enumeration -> Int32 and
    -> the same Enumeration, UInt16 -> Int32, an Int16 array's element -> an Int64; in the C step loop and the
    Python one, with identical traces."""
    monkeypatch.setenv("COSOT_MASTER_LOOP", loop)
    result = run(_four(fmus, tmp_path))
    assert result.summary["order"] == ["p2", "c2", "c3", "p3"]
    assert result.summary["step_loop"] == ("c" if loop == "c" else "python")
    k = np.arange(9)  # rows after 0..8 steps; each reads its upstream's output of the same step
    odd = k % 2 == 1
    expected = {"c2.i_out": k - 7, "c2.b_out": odd, "c2.k_out[2]": 20 + 2, "c3.i64_out": k - 5, "c3.b_out": odd,
                "c3.i32_out": 2 - 70000, "p3.i64_out": 3 + 3, "p3.i32_out": k + 2, "p3.e_out": np.full(9, 3),
                "p3.b_out": odd}
    for name, values in expected.items():
        assert np.array_equal(result[name], np.broadcast_to(values, (9,))), (name, result[name])
    assert result["p3.i32_out"].dtype == np.int32 and result["c3.b_out"].dtype == np.bool_


def test_jacobi_reads_the_last_communication_point(fmus, tmp_path):
    result = run(_four(fmus, tmp_path, "jacobi"))
    before = np.maximum(np.arange(9) - 1, 0)  # what the upstream showed at the previous communication point
    assert np.array_equal(result["c2.i_out"], before - 7)
    assert np.array_equal(result["c3.i64_out"], before - 5)
    assert np.array_equal(result["p3.b_out"], before % 2 == 1)


def test_a_condition_reads_integers_and_an_event_sets_typed_parameters(fmus, tmp_path):
    """An event fires on an integer output (n >= 3) and sets an Int8, a Boolean and a String parameter, an
    Enumeration by name and by value and one element of an Int16 array (the others kept); an unplug leaves an
    Integer input at the last value it received."""
    text = SYSTEM.replace("0.05", "0.06") + component("a", fmus["AllTypes3"]) + component("b", fmus["AllTypes2"]) + """
[[connections]]
from = "a.n"
to = "b.i_in"
[[events]]
when = "a.n >= 3 and a.odd > 0.5"
set = { "a.i8_p" = 100, "a.b_p" = true, "a.e_p" = "off", "b.e_p" = 3, "a.s_p" = "four", "a.a16_p[2]" = -9 }
unplug = ["a.n -> b.i_in"]
"""
    result = run(graph(tmp_path, text))
    assert result.summary["events"]["a.n >= 3 and a.odd > 0.5"] == [pytest.approx(0.03)]
    assert result["a.i8_out"].tolist() == [-3] * 4 + [100] * 3  # set after the step that made n = 3
    assert result["a.b_out"].tolist() == [False] * 4 + [True] * 3
    assert result["a.e_out"].tolist() == [2] * 4 + [1] * 3
    assert result["b.e_out"].tolist() == [2] * 4 + [3] * 3
    assert result["a.s_len"].tolist() == [2] * 4 + [4] * 3  # "p:", then "four"
    assert [result[f"a.a16_out[{k}]"].tolist() for k in (1, 2, 3)] == [[1] * 7, [2] * 4 + [-9] * 3, [3] * 7]
    assert result["b.i_out"].tolist() == [-7, -6, -5, -4, -4, -4, -4]  # 3 held from the unplug on


# ---------------------------------------------------------------------------------------------- errors

TWO = SYSTEM + component("p2", "{Types2}") + component("c2", "{AllTypes2}") + component("c3", "{AllTypes3}") + \
    component("p3", "{Types3}") + '[[connections]]\nfrom = "{src}"\nto = "{dst}"\n'


@pytest.mark.parametrize("src, dst, message", [
    ("p2.r_out", "c2.i_in", "'p2.r_out' is a Real and 'c2.i_in' is an Integer; connections join like types: a Float "
                            "is not converted to an Integer (no rounding on a connection)"),
    ("c3.f64_out", "c3.b_in", "'c3.f64_out' is a Float64 and 'c3.b_in' is a Boolean; connections join like types: "
                              "a Float is not converted to a Boolean (no rounding on a connection)"),
    ("c3.u16_out", "c3.i16_in", "'c3.u16_out' is a UInt16 and 'c3.i16_in' is an Int16; connections join like types: "
                                "the values of UInt16 (0 to 65535) do not all fit Int16 (-32768 to 32767); connect "
                                "it to a wider integer"),
    ("c3.u64_out", "p3.i64_in", "'c3.u64_out' is a UInt64 and 'p3.i64_in' is an Int64; connections join like types: "
                                "the values of UInt64 (0 to 18446744073709551615) do not all fit Int64 "
                                "(-9223372036854775808 to 9223372036854775807); connect it to a wider integer"),
    ("c3.i64_out", "p3.e_in", "'c3.i64_out' is an Int64 and 'p3.e_in' is an Enumeration 'Mode'; connections join "
                              "like types: an integer need not be one of an Enumeration's items"),
    ("p2.odd", "c2.i_in", "'p2.odd' is a Boolean and 'c2.i_in' is an Integer; connections join like types (a Float "
                          "to a Float, an integer to a wide-enough integer, a Boolean to a Boolean, an Enumeration "
                          "to the same Enumeration)"),
    ("c2.n", "c2.r_in", "'c2.n' is an Integer and 'c2.r_in' is a Real; connections join like types (a Float to a "
                        "Float, an integer to a wide-enough integer, a Boolean to a Boolean, an Enumeration to the "
                        "same Enumeration)"),
])
def test_connections_of_unlike_types_are_refused_naming_both_ends(fmus, tmp_path, src, dst, message):
    path = graph(tmp_path, TWO.format(**fmus, src=src, dst=dst))
    line = path.read_text().splitlines().index("[[connections]]") + 1
    assert config_error(path) == f"{path}:{line}: type mismatch in '{src} -> {dst}': {message}"


def test_a_string_port_cannot_be_connected(fmus, tmp_path):
    path = graph(tmp_path, TWO.format(**fmus, src="p2.s_out", dst="c2.s_in"))
    line = path.read_text().splitlines().index("[[connections]]") + 1
    assert config_error(path) == (f"{path}:{line}: 'p2.s_out' is a String; String ports cannot be connected (cosot "
                                  "carries numbers, Booleans and Enumerations between FMUs); set it as a parameter "
                                  "instead")


@pytest.mark.parametrize("fmu, setting, message", [
    ("AllTypes3", 'i16_p = "abc"', "'a.i16_p' is an Int16: give an integer, got 'abc'"),
    ("AllTypes3", "i8_p = 300", "'a.i8_p': 300 is out of the range of Int8 [-128, 127]"),
    ("AllTypes3", "u8_p = -1", "'a.u8_p': -1 is out of the range of UInt8 [0, 255]"),
    ("AllTypes3", "u64_p = 18446744073709551616", "'a.u64_p': 18446744073709551616 is out of the range of UInt64 "
                                                  "[0, 18446744073709551615]"),
    ("AllTypes3", "i32_p = 2.5", "'a.i32_p' is an Int32: give an integer, got 2.5"),
    ("AllTypes3", "u32_p = true", "'a.u32_p' is a UInt32: give an integer, got True"),
    ("AllTypes3", "b_p = 2", "'a.b_p' is a Boolean: give true or false, got 2"),
    ("AllTypes3", 'b_in = "false"', "'a.b_in' is a Boolean: give true or false, got 'false'"),
    ("AllTypes3", 'e_p = "medium"', "'a.e_p' is an Enumeration 'Mode' (items off = 1, slow = 2, fast = 3): 'medium' "
                                    "is not one of its items"),
    ("AllTypes3", "e_p = 7", "'a.e_p' is an Enumeration 'Mode' (items off = 1, slow = 2, fast = 3): 7 is not the "
                             "value of one of its items"),
    ("AllTypes3", 'bin_p = "xyz"', "'a.bin_p' is a Binary: give a hex string such as \"0a1bff\" (two hex digits a "
                                   "byte), got 'xyz'"),
    ("AllTypes3", "s_p = 3", "'a.s_p' is a String: give a string, got 3"),
    ("AllTypes3", "f32_p = 1e39", "'a.f32_p': 1e+39 is out of the range of Float32 [-3.40282e+38, 3.40282e+38]"),
    ("AllTypes3", 'f64_p = "x"', "'a.f64_p' is a Float64: 'x' is not a number"),
    ("AllTypes3", "a16_p = [1, 2]", "'a16_p' has 3 elements, 2 values given"),
    ("AllTypes3", "a16_p = [1, 2, 40000]", "'a.a16_p': 40000 is out of the range of Int16 [-32768, 32767]"),
    ("AllTypes3", "i16_in = 1001", "'a.i16_in': 1001 is out of the range of 'i16_in' [-1000, 1000]"),
    ("AllTypes2", "i_p = 2147483648", "'a.i_p': 2147483648 is out of the range of Int32 [-2147483648, 2147483647]"),
    ("AllTypes2", '"k_p[2]" = 0.5', "'a.k_p[2]' is an Integer: give an integer, got 0.5"),
    ("Types2", 'r_p = "1.0"', "'a.r_p' is a Real: '1.0' is not a number"),
])
def test_parameter_values_of_the_wrong_type_are_refused_naming_the_variable_and_type(fmus, tmp_path, fmu, setting,
                                                                                       message):
    path = graph(tmp_path, SYSTEM + component("a", fmus[fmu], setting))
    line = path.read_text().splitlines().index(setting) + 1
    assert config_error(path) == f"{path}:{line}: {message}"


def test_event_set_values_are_checked_against_the_type(fmus, tmp_path):
    text = SYSTEM + component("a", fmus["AllTypes3"]) + '[[events]]\nwhen = "time > 0.02"\nset = { "a.i8_p" = 1.5 }\n'
    path = graph(tmp_path, text)
    line = path.read_text().splitlines().index('when = "time > 0.02"') + 1
    assert config_error(path) == f"{path}:{line}: 'a.i8_p' is an Int8: give an integer, got 1.5"


# ---------------------------------------------------------------------------------------------- against FMPy

@pytest.mark.parametrize("name, start_values, parameters", [
    ("AllTypes3", {"i8_p": -128, "u64_p": 2 ** 64 - 1, "b_p": True, "e_p": 3, "f32_p": 0.1, "a16_p": [4, 5, 6]},
     'i8_p = -128\nu64_p = 18446744073709551615\nb_p = true\ne_p = 3\nf32_p = 0.1\na16_p = [4, 5, 6]\n'),
    ("Types2", {"i_p": 5, "b_p": True, "s_p": "xyz"}, 'i_p = 5\nb_p = true\ns_p = "xyz"\n'),
])
def test_one_fmu_gives_what_fmpy_simulate_fmu_gives(fmus, tmp_path, name, start_values, parameters):
    """The same FMU, the same parameters: cosot's traces equal FMPy's simulate_fmu output, value and type."""
    from fmpy import simulate_fmu

    reference = simulate_fmu(str(fmus[name]), stop_time=0.05, step_size=0.01, output_interval=0.01,
                             start_values=start_values)
    result = run(graph(tmp_path, SYSTEM + component("a", fmus[name], parameters)))
    assert np.allclose(result.time, reference["time"])
    compared = 0
    for column in reference.dtype.names[1:]:
        values = reference[column]
        if values.ndim == 2:  # an FMI 3.0 array: one column per element in cosot
            for k in range(values.shape[1]):
                assert np.array_equal(result[f"a.{column}[{k + 1}]"], values[:, k]), column
                compared += 1
            continue
        ours = result[f"a.{column}"]
        assert np.array_equal(ours, values), (column, ours, values)
        assert ours.dtype == values.dtype, column
        compared += 1
    assert compared >= (15 if name == "AllTypes3" else 6)


# ---------------------------------------------------------------------------------------------- more

def test_csv_traces_hold_integer_and_boolean_values(fmus, tmp_path):
    text = SYSTEM + component("a", fmus["AllTypes3"], "u64_p = 18446744073709551615\nb_p = true\n") + \
        '[record]\nformat = "csv"\nsignals = ["a.n", "a.u64_out", "a.b_out", "a.f32_out"]\n'
    run(graph(tmp_path, text), tmp_path / "run")
    lines = (tmp_path / "run" / "traces.csv").read_text().splitlines()
    assert lines[0] == "time,a.f32_out,a.n,a.u64_out,a.b_out"
    assert lines[2] == "0.01,0.5,1,18446744073709551615,1"


def test_cosot_info_shows_types_and_start_values(fmus):
    out = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "info", str(fmus["AllTypes3"])],
                         capture_output=True, text=True, env={**os.environ, "COSOT_FMU_CACHE": "0"})
    assert out.returncode == 0, out.stderr
    assert "    b_in (Boolean, -) = false" in out.stdout and '    s_p (String, -) = "p:"' in out.stdout
    assert '    bin_p (Binary, -) = "ff00"' in out.stdout and "    u32_p (UInt32, -) = 4000000000" in out.stdout


def test_cosot_simulate_prints_and_writes_values_of_their_type(fmus, tmp_path):
    out = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "simulate", str(fmus["AllTypes3"]),
                          "--stop-time", "0.02", "--set", "u64_p=18446744073709551615", "--set", "b_p=1",
                          "-o", str(tmp_path / "out.csv")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "  AllTypes3.u64_out = 18446744073709551615" in out.stdout and "  AllTypes3.b_out = true" in out.stdout
    rows = (tmp_path / "out.csv").read_text().splitlines()
    header = rows[0].split(",")
    last = dict(zip(header, rows[-1].split(",")))
    assert (last["AllTypes3.u64_out"], last["AllTypes3.b_out"], last["AllTypes3.n"]) == \
        ("18446744073709551615", "1", "2")


def test_cosot_check_reads_outputs_of_every_type(fmus):
    """cosot check's default run reads every output with its own type's Get (an Int8 through GetInt8, not
    GetFloat64, which the FMU refuses); this FMU keeps no FMU state, which the state checks then report."""
    from cosot.orchestrator.check import check_fmu

    findings = {f.name: f for f in check_fmu(fmus["AllTypes3"], steps=3)}
    assert findings["fmpy.validation.validate_fmu"].ok
    assert findings["simulate 3 steps of 0.01 s"].ok, findings
    assert not findings["FMI calls"].ok and "fmi3GetFMUState" in findings["FMI calls"].detail
