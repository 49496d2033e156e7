"""The rerun recording, written from a run folder's traces (reports/recording.py), holds one entity per port,
with the values the step loop recorded."""

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from cosot.orchestrator.recorder import BLOCK, Recorder
from cosot.reports.recording import write_recording


def _read(path):
    """{entity: (times [s], values (rows, n))} of the Scalars, and {entity: series names}, from an .rrd."""
    parts, names = {}, {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.is_static:
            if "SeriesLines:names" in batch.schema.names:
                names[chunk.entity_path] = batch.column("SeriesLines:names")[0].as_py()
        elif "Scalars:scalars" in batch.schema.names:
            times = batch.column("time").cast(pa.int64()).to_numpy() * 1e-9
            values = batch.column("Scalars:scalars")
            n = len(values[0])
            assert all(len(v) == n for v in values)
            parts.setdefault(chunk.entity_path, []).append((times, values.flatten().to_numpy().reshape(-1, n)))
    series = {}
    for entity, chunks in parts.items():
        times = np.concatenate([t for t, _ in chunks])
        values = np.concatenate([v for _, v in chunks])
        order = np.argsort(times, kind="stable")
        series[entity] = (times[order], values[order])
    return series, names


def test_one_entity_per_port_with_the_recorded_values(tmp_path):
    # a whole vector port, one element of another (robot.tau[3] alone) and a scalar port
    signals = [f"robot.q[{i}]" for i in range(1, 8)] + ["robot.tau[3]", "ctl.gain"]
    V = np.zeros(20)
    indices = np.array([2, 3, 4, 5, 6, 7, 8, 12, 15])  # where the signals sit in V
    rec = Recorder(tmp_path, signals, indices, "parquet")
    rows = BLOCK + 300  # two blocks, so two send_columns per entity
    rng = np.random.default_rng(1)
    written = []
    for r in range(rows):
        V[:] = rng.standard_normal(V.size)
        t = r * 1e-3
        rec.record(t, V)
        written.append(V[indices].copy())
    rec.close()
    written = np.array(written)
    times = np.arange(rows) * 1e-3

    series, names = _read(write_recording(tmp_path, "rerun-test", scene=False))
    assert set(series) == {"/signals/robot/q", "/signals/robot/tau", "/signals/ctl/gain"}
    assert names == {"/signals/robot/q": [f"q[{i}]" for i in range(1, 8)], "/signals/robot/tau": ["tau[3]"]}
    for entity, columns in [("/signals/robot/q", slice(0, 7)), ("/signals/robot/tau", [7]), ("/signals/ctl/gain", [8])]:
        t, values = series[entity]
        np.testing.assert_allclose(t, times, atol=1e-9)  # the timeline is stored in integer nanoseconds
        np.testing.assert_array_equal(values, written[:, columns])
