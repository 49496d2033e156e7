"""documentation/index.html of an FMU: what a user of any FMI tool needs to use it, from the entity itself.

The page lists the ports and parameters with their units (each element's when a vector mixes units), start
values and ranges, the entity's own documentation (its equations and the paper they come from) and an example
of use with FMPy and in a cosot graph file. It is static HTML with no script and no external resource.
"""

from __future__ import annotations

import html
import math

from ..models.entity import Entity, Parameter, Port

_STYLE = """body{font:15px/1.45 system-ui,sans-serif;max-width:68em;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;width:100%;margin:.5em 0 1.5em}th,td{border:1px solid #ccc;padding:.25em .5em;
text-align:left;vertical-align:top}th{background:#f3f3f3}code,pre{font-family:ui-monospace,monospace;font-size:13px}
pre{background:#f7f7f7;padding:.8em;overflow-x:auto;white-space:pre-wrap}td.num{font-family:ui-monospace,monospace}
h1 code{font-size:inherit}"""


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _num(v: float) -> str:
    return f"{v:.6g}"


def _values(values) -> str:
    values = list(values)
    if len(set(values)) == 1:
        return _num(values[0]) + (f" (all {len(values)})" if len(values) > 1 else "")
    return ", ".join(_num(v) for v in values)


def _units(item: Port | Parameter) -> str:
    if item.elements and not item.unit:
        return ", ".join(f"{n}: {u}" for n, u in zip(item.elements.names, item.elements.units))
    return item.unit or "-"


def _elements(item: Port | Parameter) -> str:
    if not item.elements:
        return ""
    return "<br><small>elements: " + _e(", ".join(item.elements.names)) + "</small>"


def _port_rows(ports, with_start: bool) -> str:
    rows = []
    for p in ports:
        start = f'<td class="num">{_e(_values(p.start_values))}</td>' if with_start else ""
        rows.append(f"<tr><td><code>{_e(p.name)}</code></td><td>{p.size}</td><td>{_e(_units(p))}</td>{start}"
                    f"<td>{_e(p.description)}{_elements(p)}</td></tr>")
    head = "<tr><th>name</th><th>size</th><th>unit</th>" + ("<th>start</th>" if with_start else "") + \
           "<th>description</th></tr>"
    return f"<table>{head}{''.join(rows)}</table>" if rows else "<p>none</p>"


def _range(p: Parameter) -> str:
    lo = "-inf" if not math.isfinite(p.min) else _num(p.min)
    hi = "inf" if not math.isfinite(p.max) else _num(p.max)
    return f"[{lo}, {hi}]"


def _parameter_rows(params) -> str:
    rows = []
    for p in params:
        kind = "tunable" if p.tunable else "fixed"
        rows.append(f"<tr><td><code>{_e(p.name)}</code></td><td>{p.size}</td><td>{_e(_units(p))}</td>"
                    f'<td class="num">{_e(_values(p.start_values))}</td><td class="num">{_e(_range(p))}</td>'
                    f"<td>{kind}</td><td>{_e(p.description)}{_elements(p)}</td></tr>")
    head = ("<tr><th>name</th><th>size</th><th>unit</th><th>start</th><th>range</th><th>change</th>"
            "<th>description</th></tr>")
    return f"<table>{head}{''.join(rows)}</table>" if rows else "<p>none</p>"


def _example(spec: Entity, version: int) -> str:
    outputs = ", ".join(f'"{p.name}"' for p in spec.outputs[:3])
    fmpy = (f"import fmpy\n\nresult = fmpy.simulate_fmu(\"{spec.name}.fmu\", stop_time={_num(spec.default_stop)}, "
            f"step_size={_num(spec.default_step)},\n                            output=[{outputs}])\n")
    graph = (f"[system]\nstop_time = {_num(spec.default_stop)}\nstep = {_num(spec.default_step)}\n\n"
             f"[[components]]\nname = \"{spec.name}\"\nfmu = \"{spec.name}.fmu\"   # or the entity name "
             f"\"{spec.name}\" with cosot\nfmi = {version}\n")
    return (f"<p>With FMPy (the FMU needs no cosot installed):</p><pre>{_e(fmpy)}</pre>"
            f"<p>In a cosot graph file (<code>cosot run graph.toml</code>):</p><pre>{_e(graph)}</pre>")


def index_html(spec: Entity, version: int, identity: dict[str, str]) -> bytes:
    """The page for the FMI ``version`` (2 or 3) FMU of ``spec``; ``identity`` is the model description's
    author, version, license and generation tool."""
    vectors = ("structured scalars <code>name[1]</code> .. <code>name[n]</code>, each with its own unit"
               if version == 2 else "arrays; a vector whose elements have different units declares none, "
               "its description lists them")
    meta = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in identity.items())
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{_e(spec.name)}: FMI {version}.0 co-simulation FMU</title>
<style>{_STYLE}</style></head><body>
<h1><code>{_e(spec.name)}</code></h1>
<p>{_e(spec.description)}</p>
<table>{meta}<tr><th>FMI</th><td>{version}.0 co-simulation; vectors are {vectors}</td></tr>
<tr><th>default experiment</th><td>step {_num(spec.default_step)} s, stop {_num(spec.default_stop)} s</td></tr></table>
<h2>Inputs</h2>{_port_rows(spec.inputs, True)}
<h2>Outputs</h2>{_port_rows(spec.outputs, False)}
<h2>Parameters</h2>{_parameter_rows(spec.parameters)}
<h2>What it computes</h2><pre>{_e(spec.documentation or spec.description)}</pre>
<h2>Example</h2>{_example(spec, version)}
<h2>Behaviour every cosot FMU shares</h2>
<p>Every illegal call sequence, unknown value reference, NaN or infinite value, value outside its range, or attempt
to set an output or a fixed parameter after initialization returns an FMI error with a log message naming the
variable, and changes nothing. The FMU state can be got, set and serialized (rollback is bit-identical). Instances
share no state. Errors and warnings are always logged, everything else with debug logging on.</p>
</body></html>
"""
    return page.encode("utf-8")
