"""Malformed graph files: each gives one line naming the file (and the line) and what is wrong."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import pytest

from cosot.orchestrator.api import load_system
from cosot.orchestrator.system import ConfigError


@pytest.fixture(scope="module")
def fmus(toy, toys, tmp_path_factory):
    """Paths of test FMUs, plus broken archives."""
    d = tmp_path_factory.mktemp("broken")
    slip = d / "slip.fmu"
    with zipfile.ZipFile(toy.fmi2) as src, zipfile.ZipFile(slip, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("../../evil.txt", "outside")
    xxe = d / "xxe.fmu"
    with zipfile.ZipFile(toy.fmi2) as src, zipfile.ZipFile(xxe, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'<?xml version="1.0" encoding="UTF-8"?>',
                                    b'<?xml version="1.0"?><!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>')
                data = data.replace(b'description="mass-damper test model"', b'description="&e;"')
            dst.writestr(item, data)
    notzip = d / "notzip.fmu"
    notzip.write_text("hello")
    return {"toy": toy.fmi2, "toy3": toy.fmi3, "gain": toys["gain"].fmi2, "slip": slip, "xxe": xxe,
            "notzip": notzip, "missing": d / "missing.fmu"}


def base(fmus, extra_components="", connections="", system="stop_time = 1.0\nstep = 0.01", tail=""):
    return f"""[system]
{system}

[[components]]
name = "a"
fmu = "{fmus['toy']}"

[[components]]
name = "b"
fmu = "{fmus['toy3']}"
{extra_components}
{connections}
{tail}"""


def conn(src, dst):
    return f'[[connections]]\nfrom = "{src}"\nto = "{dst}"\n'


C = '[[components]]\nname = "c"'  # the header of the third component

# (label, builder(fmus) -> toml text, expected phrase, text at the start of the expected line (its last
# occurrence) or None)
CASES = [
    ("bad TOML", lambda f: "[system\nstop_time = 1", "invalid TOML", "[system"),
    ("unknown top-level key", lambda f: base(f, tail="[sytem]\nx = 1"), "unknown key 'sytem'", "[sytem]"),
    ("unknown system key", lambda f: base(f, system="stoptime = 1.0"), "did you mean 'stop_time'", "stoptime"),
    ("stop before start", lambda f: base(f, system="start_time = 2.0\nstop_time = 1.0"), "must be after",
     "stop_time"),
    ("zero step", lambda f: base(f, system="step = 0"), "step must be > 0", "step = 0"),
    ("bad master", lambda f: base(f, system='master = "seidel"'), "master must be", "master"),
    ("no components", lambda f: "[system]\nstop_time = 1.0\n", "no [[components]]", None),
    ("component without fmu", lambda f: base(f, '[[components]]\nname = "c"\n'), "has no 'fmu'", C),
    ("bad component name", lambda f: base(f, '[[components]]\nname = "my comp"\nfmu = "x"\n'),
     "must be an identifier", 'name = "my comp"'),
    ("duplicate component", lambda f: base(f, f'[[components]]\nname = "a"\nfmu = "{f["toy"]}"\n'),
     "used twice", 'name = "a"'),
    ("missing FMU path", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["missing"]}"\n'),
     "FMU not found", C),
    ("entity never built", lambda f: base(f, '[[components]]\nname = "c"\nfmu = "nosuchentity"\n'),
     "cosot build nosuchentity", C),
    ("bad fmi version", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["toy"]}"\nfmi = 4\n'),
     "fmi must be 2 or 3", "fmi = 4"),
    ("fmi version differs", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["toy"]}"\nfmi = 3\n'),
     "but toy.fmu is FMI 2.0", C),
    ("step not a multiple", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["toy"]}"\nstep = 0.015\n'),
     "not an integer multiple", C),
    ("unknown component in connection", lambda f: base(f, connections=conn("z.pos", "b.f")),
     "unknown component 'z'", "[[connections]]"),
    ("unknown port, suggested", lambda f: base(f, connections=conn("a.poss", "b.f")),
     "did you mean 'pos'", "[[connections]]"),
    ("input used as a source", lambda f: base(f, connections=conn("a.f", "b.f")), "is an input, not an output",
     "[[connections]]"),
    ("unit mismatch", lambda f: base(f, connections=conn("a.pos", "b.f")), "unit mismatch", "[[connections]]"),
    ("index out of range", lambda f: base(f, connections=conn("a.pos[2]", "b.f")), "out of range",
     "[[connections]]"),
    ("bad reference syntax", lambda f: base(f, connections=conn("a pos", "b.f")), "not a port reference",
     "[[connections]]"),
    ("input fed twice", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["toy"]}"\n',
                                       conn("a.twice_f", "b.f") + conn("c.twice_f", "b.f")),
     "already fed", "[[connections]]"),
    ("self connection", lambda f: base(f, connections=conn("a.twice_f", "a.f")), "to itself", "[[connections]]"),
    ("unknown parameter", lambda f: base(f, '[components.parameters]\nmas = 1.0\n'), "did you mean 'mass'",
     "mas ="),
    ("wrong parameter size", lambda f: base(f, '[components.parameters]\nmass = [1.0, 2.0]\n'),
     "has 1 elements, 2 values given", "mass ="),
    ("parameter not a number", lambda f: base(f, '[components.parameters]\nmass = "heavy"\n'), "is not a number",
     "mass ="),
    ("parameters not a table", lambda f: base(f, '[[components]]\nname = "c"\nfmu = "x"\nparameters = 3\n'),
     "parameters must be a table", C),
    ("event without when", lambda f: base(f, tail='[[events]]\nname = "e"\n'), "has no 'when'", "[[events]]"),
    ("event syntax error", lambda f: base(f, tail='[[events]]\nwhen = "a.pos <"\n'), "is not an expression",
     "when ="),
    ("event unknown port", lambda f: base(f, tail='[[events]]\nwhen = "a.position > 1"\n'), "has no output",
     "when ="),
    ("event forbidden code", lambda f: base(f, tail='[[events]]\nwhen = "__import__(\'os\').system(\'x\')"\n'),
     "can be called", "when ="),
    ("event sets an unknown variable",
     lambda f: base(f, tail='[[events]]\nwhen = "a.pos > 1"\nset = { "a.zz" = 1 }\n'),
     "has no input or parameter 'zz'", "when ="),
    ("zip slip", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["slip"]}"\n'), "points outside the FMU",
     C),
    ("XML external entity", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["xxe"]}"\n'),
     "DOCTYPE or entities", C),
    ("not a zip", lambda f: base(f, f'[[components]]\nname = "c"\nfmu = "{f["notzip"]}"\n'), "not a zip archive",
     C),
    ("bad record format", lambda f: base(f, tail='[record]\nformat = "hdf5"\n'), "format must be", "format ="),
    ("incomplete order", lambda f: base(f, system='stop_time = 1.0\norder = ["a"]'), "order must list",
     "[system]"),
    ("connection without arrow",
     lambda f: base(f, tail='[[events]]\nwhen = "a.pos > 1"\nplug = ["a.pos b.f"]\n'),
     "is not a connection", "plug ="),
]


@pytest.mark.parametrize("label,make,phrase,line", CASES, ids=[c[0] for c in CASES])
def test_malformed_config_is_one_line_naming_file_and_line(fmus, tmp_path, label, make, phrase, line):
    path = tmp_path / "bad.toml"
    text = make(fmus)
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_system(path).run()
    message = str(info.value)
    assert "\n" not in message, message
    assert message.startswith(str(path)), message
    assert phrase in message, message
    if line is not None:
        expected = text[: text.rindex(line)].count("\n") + 1
        assert message.startswith(f"{path}:{expected}:"), message


def test_there_are_at_least_thirty_cases():
    assert len(CASES) >= 30


@pytest.mark.parametrize("label", ["unit mismatch", "bad TOML", "zip slip"])
def test_cli_prints_the_error_without_a_traceback(fmus, tmp_path, label):
    make = next(c[1] for c in CASES if c[0] == label)
    path = tmp_path / "bad.toml"
    path.write_text(make(fmus))
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(path), "--no-build",
                           "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0]
