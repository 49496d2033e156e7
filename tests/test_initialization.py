"""Initialization once per change of values (the runtime) and the initialization-state cache
(orchestrator/init_cache.py): a cached run is bit-identical to a real initialization."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosot.fmus.entities import COMMAND_PARSERS
from cosot.orchestrator import init_cache
from cosot.orchestrator.api import LoadedSystem, load_system
from cosot.orchestrator.check import Instance

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
INIT_RAN = "kernel computed its initial state"


def _inits(inst: Instance) -> int:
    return sum(INIT_RAN in m for _, m in inst.log)


def _enter(inst: Instance, values: dict, start: float = 0.0, stop: float = 1.0) -> None:
    """Instantiated -> initialization mode with ``values`` set first (as the orchestrator does)."""
    if inst.version == 2:
        inst.raw.setupExperiment(startTime=start, stopTime=stop)
    for name, value in values.items():
        inst.set(name, value)
    if inst.version == 2:
        inst.raw.enterInitializationMode()
    else:
        inst.raw.enterInitializationMode(startTime=start, stopTime=stop)


# ---------------------------------------------------------------- the runtime

@pytest.mark.parametrize("version", [2, 3])
def test_init_runs_once_per_change_of_values_in_initialization_mode(toy, version):
    inst = Instance(toy.fmi2 if version == 2 else toy.fmi3, logging_on=True)
    try:
        _enter(inst, {"x0": 0.5, "f": 1.0})
        assert _inits(inst) == 0                       # lazily: at the first Get
        for _ in range(3):
            assert inst.get("pos")[0] == 0.5
        assert _inits(inst) == 1
        inst.set("x0", 0.5)                            # the same value: nothing to redo
        inst.set("f", 1.0)
        assert inst.get("pos")[0] == 0.5 and _inits(inst) == 1
        inst.set("f", 2.0)                             # an input changed: the outputs follow, init runs again
        assert inst.get("twice_f")[0] == 4.0 and _inits(inst) == 2
        inst.set("x0", 0.25)
        assert inst.get("pos")[0] == 0.25 and _inits(inst) == 3
        inst.raw.exitInitializationMode()              # nothing changed since: not again
        assert _inits(inst) == 3
        inst.time = 0.0
        for _ in range(10):
            inst.step(0.01)
        ref = Instance(toy.fmi2 if version == 2 else toy.fmi3)
        ref.initialize(stop=1.0, values={"x0": 0.25, "f": 2.0})
        for _ in range(10):
            ref.step(0.01)
        assert np.array_equal(inst.get("pos"), ref.get("pos")) and np.array_equal(inst.get("vel"), ref.get("vel"))
        ref.free()
    finally:
        inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_exit_runs_init_when_nothing_was_read(toy, version):
    inst = Instance(toy.fmi2 if version == 2 else toy.fmi3, logging_on=True)
    try:
        _enter(inst, {"x0": 0.75})
        inst.raw.exitInitializationMode()
        assert _inits(inst) == 1 and inst.get("pos")[0] == 0.75
    finally:
        inst.free()


@pytest.mark.parametrize("version", [2, 3])
def test_state_restored_in_initialization_mode_is_not_initialized_again(toy, version):
    """A state taken in initialization mode after init, set into a fresh instance in initialization mode:
    ExitInitializationMode keeps it (no init), the state machine goes on as usual, the run is the same."""
    path = toy.fmi2 if version == 2 else toy.fmi3
    values = {"x0": 0.3, "f": -1.0, "damping": 0.7}
    a, b = Instance(path, name="a", logging_on=True), None
    try:
        _enter(a, values)
        a.get("pos")
        state = a.get_state()
        data = a.serialize(state)
        a.free_state(state)
        a.raw.exitInitializationMode()
        assert _inits(a) == 1
        # (made now: FMPy's FMI 2.0 logger proxy sends every instance's messages to the newest one's)
        b = Instance(path, name="b", logging_on=True)
        _enter(b, values)
        restored = b.deserialize(data)
        b.set_state(restored)
        b.free_state(restored)
        b.raw.exitInitializationMode()
        assert _inits(b) == 0
        for _ in range(20):
            a.step(0.01)
            b.step(0.01)
            assert np.array_equal(a.get("pos"), b.get("pos")) and np.array_equal(a.get("vel"), b.get("vel"))
        b.raw.terminate()
    finally:
        a.free()
        if b is not None:
            b.free()


@pytest.fixture(scope="module")
def robot():
    from cosot.fmus import entities
    from cosot.fmus.build import build

    return build(entities.spec("robot"))


@pytest.mark.parametrize("version", [2, 3])
def test_plant_state_restored_into_a_fresh_instance_runs_the_same_model(robot, version):
    """The plant's model options (time step, integrator, ground...) come with a restored state: a fresh
    instance set to a settled state steps exactly as the instance that settled."""
    path = robot.fmi2 if version == 2 else robot.fmi3
    values = {"timestep": 0.0005, "settle_time": 0.3, "kp": 2e4}
    a, b = Instance(path, name="a", logging_on=True), None
    try:
        _enter(a, values)
        a.get("q")
        state = a.get_state()
        data = a.serialize(state)
        a.free_state(state)
        a.raw.exitInitializationMode()
        assert _inits(a) == 1
        b = Instance(path, name="b", logging_on=True)  # after a's messages (see above)
        _enter(b, values)
        restored = b.deserialize(data)
        b.set_state(restored)
        b.free_state(restored)
        b.raw.exitInitializationMode()
        assert _inits(b) == 0
        for _ in range(20):
            a.step(0.005)
            b.step(0.005)
        for port in ("base_pose", "q", "v", "left_foot_wrench", "zmp"):
            assert np.array_equal(a.get(port), b.get(port)), port
    finally:
        a.free()
        if b is not None:
            b.free()


# ---------------------------------------------------------------- the orchestrator's cache

@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("COSOT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("COSOT_INIT_CACHE", raising=False)
    return tmp_path / "cache" / "init"


def _stand(fmi: int = 3) -> LoadedSystem:
    system = load_system(CONFIGS / "stand.toml", COMMAND_PARSERS).with_overrides(stop_time=0.5).system
    for comp in system.components:
        comp.fmi = fmi
    return LoadedSystem(system, COMMAND_PARSERS)


def _same(a, b) -> bool:
    return a.traces.keys() == b.traces.keys() and np.array_equal(a.time, b.time) and \
        all(np.array_equal(a[k], b[k]) for k in a.traces)


@pytest.mark.parametrize("fmi", [2, 3])
def test_cold_warm_and_uncached_runs_are_bit_identical(cache_dir, fmi):
    system = _stand(fmi)
    cold, warm, off = system.run(), system.run(), system.run(init_cache=False)
    assert cold.status == warm.status == off.status == "ok"
    assert cold.summary["init_cache"]["robot"] == "miss" and warm.summary["init_cache"]["robot"] == "hit"
    assert off.summary["init_cache"] == {}
    assert cold.summary["init_cache"]["pg"] == "uncached"          # cheap to initialize: no entry
    assert _same(cold, warm) and _same(cold, off)
    assert len(list(cache_dir.glob("*/*.init"))) == 1
    # the restored initialization is the expensive part of the set-up
    assert warm.summary["wall_time_setup"] < cold.summary["wall_time_setup"]


def test_a_changed_value_misses_the_cache(cache_dir):
    system = _stand()
    first = system.run()
    assert first.summary["init_cache"]["robot"] == "miss"
    for change in ({"robot.settle_time": 3.5}, {"robot.q0[4]": 0.86}, {"sot.q_init[4]": 0.86}):
        r = system.run(set=change)
        assert r.status == "ok" and r.summary["init_cache"]["robot"] == "miss", change
        assert not _same(r, first), change
    assert system.run().summary["init_cache"]["robot"] == "hit"
    assert system.run(stop_time=0.4).summary["init_cache"]["robot"] == "miss"   # the stop time is part of it
    assert len(list(cache_dir.glob("*/*.init"))) == 5


@pytest.mark.parametrize("damage", ["flip", "truncate", "garbage", "empty"])
def test_a_damaged_entry_is_ignored(cache_dir, damage):
    system = _stand()
    cold = system.run()
    (entry,) = cache_dir.glob("*/*.init")
    data = bytearray(entry.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0xFF
    elif damage == "truncate":
        data = data[: len(data) - 100]
    elif damage == "garbage":
        data = bytearray(b"\x01" * len(data))
    else:
        data = bytearray()
    entry.write_bytes(bytes(data))
    again = system.run()
    assert again.status == "ok" and again.summary["init_cache"]["robot"] == "miss"
    assert _same(cold, again)
    assert system.run().summary["init_cache"]["robot"] == "hit"   # rewritten by the run that ignored it


def test_a_state_the_fmu_refuses_falls_back_to_a_real_initialization(cache_dir):
    """An entry with a valid checksum whose state the FMU rejects (e.g. written by another build)."""
    system = _stand()
    cold = system.run()
    (path,) = cache_dir.glob("*/*.init")
    entry = init_cache._read(path, path.parent.name, 3)
    state = bytearray(entry.state)
    state[0] ^= 0xFF                                   # the runtime's magic number
    init_cache._write(path, path.parent.name, 3, entry.events, bytes(state))
    again = system.run()
    assert again.status == "ok" and again.summary["init_cache"]["robot"] == "miss"
    assert _same(cold, again) and "Traceback" not in str(again.error)


def test_the_environment_turns_the_cache_off(cache_dir, monkeypatch):
    monkeypatch.setenv("COSOT_INIT_CACHE", "0")
    r = _stand().run()
    assert r.status == "ok" and r.summary["init_cache"] == {} and not cache_dir.exists()
    assert init_cache.enabled(True) and not init_cache.enabled()
