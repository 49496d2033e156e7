"""The walking suite (configs/suite, issue 12): walk_forward's loop on other plans and under pushes, every part a
real FMU, Talos in MuJoCo. What holds today is asserted: no fall and every planned step taken on every row; a
standing robot pushed keeps its feet where they are and its sway settles to 2 mm in 2 s. The issue's tighter bounds
(ZMP RMS <= 15 mm, max <= 50 mm, footprints <= 10 mm) are not met yet. Each row prints its figures (pytest -s) for
the closing note and the validation report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosot.models.walking.suite import ROWS, graph_files
from cosot.orchestrator.api import load_system
from cosot.reports.walking import walking_figures

CONFIGS = Path(__file__).resolve().parent.parent / "configs"

def test_the_suite_files_are_what_the_generator_writes():
    """configs/suite holds exactly the generated rows: regenerate with python -m cosot.models.walking.suite
    --write configs after changing walk_forward.toml, stand.toml or the rows."""
    want = graph_files(CONFIGS)
    have = {p.name: p.read_text() for p in (CONFIGS / "suite").glob("*.toml")}
    assert sorted(have) == sorted(want)
    for name, text in want.items():
        assert have[name] == text, f"regenerate configs/suite/{name}"


def test_the_rows_differ_from_their_source_only_where_they_say():
    """A walking row keeps walk_forward's components, connections and record; only pg's commands, the stop
    time, the stop event's time and the push events change."""
    from cosot.orchestrator.toml_config import load_toml
    for row in ROWS:
        system = load_toml(CONFIGS / "suite" / f"{row.name}.toml")
        source = load_toml(CONFIGS / ("stand.toml" if row.standing else "walk_forward.toml"))
        assert [c.name for c in system.components] == [c.name for c in source.components]
        for a, b in zip(system.components, source.components):
            assert a.fmu == b.fmu and a.parameters == b.parameters, (row.name, a.name)
        assert [(c.source, c.target) for c in system.connections] == [(c.source, c.target) for c in source.connections]
        assert system.record.signals == source.record.signals
        assert len(system.events) == len(source.events) + (2 if row.push else 0)


@pytest.mark.parametrize("row", ROWS, ids=[r.name for r in ROWS])
def test_the_row_walks_without_falling(row):
    result = load_system(CONFIGS / "suite" / f"{row.name}.toml").run()
    assert result.status == "ok", result.error
    f = walking_figures(result.time, result.traces)
    print(f"\n{row.name}: ZMP RMS {f['zmp_rms_x'] * 1e3:.1f} / {f['zmp_rms_y'] * 1e3:.1f} mm, max "
          f"{f['zmp_max_error'] * 1e3:.0f} mm, worst footprint {f['worst_footprint_error'] * 1e3:.1f} mm "
          f"{f['worst_footprint_yaw_error']:.3f} rad, steps {f['steps_taken']}/{f['steps_planned']}, fell {f['fell_at']}")
    assert not f["fell"], f"fell at {f['fell_at']} s"
    assert f["steps_taken"] >= f["steps_planned"]
    if row.standing:
        assert f["worst_footprint_error"] < 0.005          # standing pushed: the feet stay where they are
        # the sway settles: 2 s after the push the CoM stays within 2 mm of where it stood before it (1.3 mm)
        at, _, _ = row.push
        com = np.column_stack([result["robot.com[1]"], result["robot.com[2]"]])
        before = com[np.searchsorted(result.time, at - 0.1)]
        after = com[result.time >= at + 0.1 + 2.0]
        assert np.max(np.linalg.norm(after - before, axis=1)) <= 0.002
    if row.name == "forward_50":
        # no accumulated drift: 50 steps and every footprint within the 10 mm (measured 8.2 mm; the
        # error settles at 3-8 mm after the first steps instead of growing with them)
        assert f["worst_footprint_error"] <= 0.010
