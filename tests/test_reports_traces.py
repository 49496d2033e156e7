"""reports/traces.py reads what orchestrator/recorder.py writes, however the run ended: the final Parquet file,
the parts a crashed run leaves, and CSV with any column name."""

from __future__ import annotations

import numpy as np
import pytest

from cosot.orchestrator.recorder import Recorder, read_traces
from cosot.reports.traces import read_table

NAMES = ["a.x[1]", "odd, name\nwith a newline", 'quote"d']


def _record(folder, fmt: str, rows: int, close: bool, monkeypatch):
    monkeypatch.setenv("COSOT_RECORD_BLOCK", "8")
    monkeypatch.setenv("COSOT_RECORD_FSYNC", "0")
    rec = Recorder(folder, NAMES, np.arange(3), fmt=fmt)
    V = np.zeros(3)
    for k in range(rows):
        V[:] = (k, 2.0 * k, -k)
        rec.record(0.01 * k, V)
    if close:
        rec.close()
    return rec


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
@pytest.mark.parametrize("close", [True, False], ids=["closed", "abandoned"])
def test_the_reports_read_what_the_recorder_wrote(tmp_path, monkeypatch, fmt, close):
    """An abandoned recorder is a crashed run: the blocks flushed so far (2 of 8 rows; the 4 rows after them are
    lost with the process), as the orchestrator's own reader gives them."""
    _record(tmp_path, fmt, 20, close, monkeypatch)
    table = read_table(tmp_path)
    assert table.column_names == ["time", *NAMES]
    assert table.num_rows == (20 if close else 16)
    np.testing.assert_array_equal(table.column(NAMES[1]).to_numpy(), 2.0 * np.arange(table.num_rows))
    theirs = read_traces(tmp_path)
    assert theirs.column_names == table.column_names
    np.testing.assert_array_equal(theirs.column("time").to_numpy(), table.column("time").to_numpy())


def test_no_traces_is_none(tmp_path):
    assert read_table(tmp_path) is None
