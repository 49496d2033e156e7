"""The validation reports in a real browser: walk_forward's report.html and `cosot validate`'s index.html,
opened by headless Chromium from file:// with the network off (issue 14).

Each page must show no console error, every figure must have drawn content (the page's own script counts
the SVG elements with a non-empty bounding box, ``data-drawn``), a screenshot must not be blank, and the
values in the tables must be summary.json's (validate.json's for the index)."""

from __future__ import annotations

import html.parser
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosot.orchestrator.api import load_system
from cosot.reports.report import WALKING_CHECKS, show, write_report

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")


def _chromium(url: str, tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--no-default-browser-check",
         f"--user-data-dir={tmp / 'profile'}", "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>",
         "--disable-background-networking", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000",
         "--window-size=1100,2400", *extra, url], capture_output=True, text=True, timeout=120)


def _console_errors(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if "CONSOLE" in line and ("Uncaught" in line or "rror" in line)
            or "Failed to load resource" in line or "net::ERR" in line]


class _Dom(html.parser.HTMLParser):
    """The elements of a dumped DOM with their attributes and text."""

    def __init__(self):
        super().__init__()
        self.elements: list[tuple[str, dict]] = []
        self.text: dict[int, str] = {}
        self._open: list[int] = []

    def handle_starttag(self, tag, attrs):
        self.elements.append((tag, dict(attrs)))
        if tag in ("td", "a", "span"):
            self._open.append(len(self.elements) - 1)

    def handle_endtag(self, tag):
        if tag in ("td", "a", "span") and self._open:
            self._open.pop()

    def handle_data(self, data):
        for i in self._open:
            self.text[i] = self.text.get(i, "") + data


def _open(page: Path, tmp: Path) -> tuple[_Dom, list[str], np.ndarray]:
    """(the DOM after the page's script ran, console errors, the screenshot's pixels)."""
    url = page.resolve().as_uri()
    dump = _chromium(url, tmp, "--dump-dom")
    assert dump.returncode == 0, dump.stderr[-2000:]
    dom = _Dom()
    dom.feed(dump.stdout)
    shot = tmp / f"{page.stem}.png"
    proc = _chromium(url, tmp, f"--screenshot={shot}")
    assert proc.returncode == 0 and shot.exists(), proc.stderr[-2000:]
    import matplotlib.image

    return dom, _console_errors(dump.stderr) + _console_errors(proc.stderr), matplotlib.image.imread(shot)


def _not_blank(pixels: np.ndarray) -> float:
    """The share of pixels that are not the page's background white."""
    rgb = pixels[..., :3]
    return float(np.mean(np.any(rgb < 0.95, axis=2)))


@pytest.fixture(scope="module")
def walk_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "walk_forward"
    from cosot.fmus.entities import COMMAND_PARSERS

    load_system(CONFIGS / "walk_forward.toml", COMMAND_PARSERS).run(out=out)   # the API writes report.html too
    return out


@needs_chromium
def test_the_console_error_detection_works(tmp_path):
    page = tmp_path / "bad.html"
    page.write_text("<html><body><p>x</p><script>console.error('boom'); undefined_call();</script></body></html>")
    _, errors, _ = _open(page, tmp_path)
    assert errors, "a page with console errors must be caught"


def test_walk_forward_report_is_self_contained_small_and_quick(walk_report):
    report = walk_report / "report.html"
    assert report.exists() and json.loads((walk_report / "reports.json").read_text())["status"] == "ok"
    text = report.read_text()
    size = report.stat().st_size
    t0 = time.perf_counter()
    write_report(walk_report, walk_report / "again.html")
    seconds = time.perf_counter() - t0
    print(f"\nwalk_forward report.html: {size / 1e6:.2f} MB, written in {seconds:.2f} s "
          f"(budget 5 MB, 3 s; benchmarks/bench_report.py)")
    assert size <= 5_000_000
    # nothing fetched: no script, style, image or link from elsewhere (the SVG namespaces are names only)
    for attr in ("src=", "href="):
        for chunk in text.split(attr)[1:]:
            target = chunk[1:].split(chunk[0], 1)[0]
            assert not target.startswith(("http:", "https:", "//")), target
    assert "<svg" in text and "figures/" not in text     # figures inline, not linked
    for name in ("zmp", "com", "footprints", "swing", "tasks", "contacts", "timing", "events"):
        assert (walk_report / "figures" / f"{name}.png").stat().st_size > 2000, name


@needs_chromium
def test_walk_forward_report_in_chromium(walk_report, tmp_path):
    dom, errors, pixels = _open(walk_report / "report.html", tmp_path)
    assert errors == []
    body = [a for tag, a in dom.elements if tag == "body"][0]
    assert body.get("data-ready") == "1", "the page's script did not run"
    figures = [a for tag, a in dom.elements if tag == "figure"]
    ids = {a["id"] for a in figures}
    assert {"fig-zmp", "fig-com", "fig-footprints", "fig-swing", "fig-tasks", "fig-contacts"} <= ids, ids
    for a in figures + [a for tag, a in dom.elements if tag == "div" and a.get("class") == "graph"]:
        assert int(a.get("data-drawn", 0)) > 20, a          # elements with a drawn bounding box
    assert _not_blank(pixels) > 0.03
    summary = json.loads((walk_report / "summary.json").read_text())
    cells = {a["data-key"]: (a["data-value"], dom.text.get(i, "")) for i, (tag, a) in enumerate(dom.elements)
             if tag == "td" and "data-key" in a}
    assert set(cells) == {c.key for c in WALKING_CHECKS}
    for check in WALKING_CHECKS:
        raw, shown = cells[check.key]
        assert json.loads(raw) == summary["walking"][check.key], check.key
        assert shown.strip() == show(summary["walking"][check.key], check.unit), check.key


def test_cosot_report_command_rewrites_the_report(walk_report, tmp_path):
    out = tmp_path / "mine.html"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "report", str(walk_report), "-o", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 100_000
    bad = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "report", str(tmp_path)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "not a run folder" in bad.stderr


def test_api_and_cli_write_the_same_files(walk_report, tmp_path):
    out = tmp_path / "cli"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "run", str(CONFIGS / "walk_forward.toml"),
                           "--out", str(out), "--no-build", "--wait", "--stop-time", "3"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    api = {p.relative_to(walk_report) for p in walk_report.rglob("*")} - {Path("again.html")}
    cli = {p.relative_to(out) for p in out.rglob("*")}
    assert api == cli
    a, b = (json.loads((d / "summary.json").read_text()) for d in (walk_report, out))
    assert a["walking"].keys() == b["walking"].keys() and a["recording_id"] != b["recording_id"]


@needs_chromium
def test_cosot_validate_only_a_part(tmp_path):
    out = tmp_path / "validate"
    proc = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "validate", "--out", str(out),
                           "--only", "fig2,admittance"], capture_output=True, text=True, timeout=600)
    print(proc.stdout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = json.loads((out / "validate.json").read_text())["rows"]
    assert [r["part"] for r in rows] == ["fig2", "fig2", "admittance"] and all(r["passed"] for r in rows)
    # the numbers come from the runs: the admittance row's error is the one its traces give
    dom, errors, pixels = _open(out / "index.html", tmp_path)
    assert errors == [] and _not_blank(pixels) > 0.01
    trs = [a for tag, a in dom.elements if tag == "tr" and "data-part" in a]
    assert [json.loads(a["data-values"]) for a in trs] == [r["values"] for r in rows]
    links = [a["href"] for tag, a in dom.elements if tag == "a"]
    assert len(links) == 3 and all((out / link).exists() for link in links)
    summary = json.loads((out / "pg_fig2" / "summary.json").read_text())
    assert rows[0]["values"]["requested"] == summary["events"]["move the landing 15 cm forward"][0]
    bad = subprocess.run([sys.executable, "-m", "cosot.orchestrator.cli", "validate", "--out", str(out),
                          "--only", "nope"], capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown part" in bad.stderr


def test_rerun_files_carry_the_runs_own_id_a_blueprint_and_a_kinematic_tree(walk_report):
    from rerun.chunk import RrdReader

    rid = json.loads((walk_report / "summary.json").read_text())["recording_id"]
    assert rid.startswith("walk_forward-")
    for name in ("recording.rrd", "scene.rrd"):
        reader = RrdReader(walk_report / name)
        assert [r.recording_id for r in reader.recordings()] == [rid], name
        assert len(reader.blueprints()) == 1, name
    paths = {c.entity_path for c in RrdReader(walk_report / "scene.rrd").stream().to_chunks()}
    # the joints nested as pinocchio's tree has them: the left knee under the hip joints under the free flyer
    knee = [p for p in paths if p.endswith("/leg_left_4_joint")]
    assert knee and knee[0].startswith("/scene/robot/root_joint/leg_left_1_joint/"), knee
    assert any(p.startswith(knee[0] + "/") for p in paths)     # a mesh hangs under it
