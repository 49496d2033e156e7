"""The co-simulation master: a fixed macro step, Gauss-Seidel or Jacobi, multi-rate, events.

Per macro step and component: one gather of its inputs from the value vector
V, one SetReal/SetFloat64 call sends them, DoStep, one GetReal/GetFloat64 call
writes its outputs straight into V. Ports of other types (Integer, Boolean,
Enumeration, Float32, Int8..UInt64) add one Set or Get per kind (a channel,
plan.py), converted between V's slots and the FMU's type. Nothing is
allocated in the loop. The loop
runs in C (native/stepper.c) or in Python, both over the same :class:`FastUnit`
per component. Events are checked after each macro step.
"""

from __future__ import annotations

import ctypes
import functools
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .cache import cache_root
from .events import compile_condition
from .fmu import Port
from .graph import algebraic_loops, format_cycle, gauss_seidel_order
from .native import CsChan, CsFailure, CsUnit, Phase, load_stepper
from .plan import Channel, Link, Plan, Setting, Unit, make_setting, recorded, remove_dirs, signal_metadata
from .recorder import Recorder, RecordingError
from .system import ConfigError, Connection, Event, ParamKey
from .values import as_floats, store

FMI_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class SimulationError(RuntimeError):
    """A failure during the run: which component, at what simulated time, and the FMU's log."""

    def __init__(self, message: str, component: str | None = None, time: float | None = None, log: str = ""):
        self.component, self.time, self.log = component, time, log
        super().__init__(message)


@dataclass
class RunResult:
    status: str  # "ok", "fell", "error", "interrupted", "terminated", "timeout" (README, "Run folders")
    folder: Path | None
    time: np.ndarray
    traces: dict[str, np.ndarray]
    summary: dict = field(default_factory=dict)
    error: SimulationError | None = None
    fmu_log: list[str] = field(default_factory=list)  # with log_fmu: "component: status: message" lines

    def __getitem__(self, name: str) -> np.ndarray:
        return self.traces[name]

    def to_arrow(self):
        """The recorded signals as a pyarrow Table: ``time`` [s], then one column per recorded scalar."""
        import pyarrow as pa

        return pa.table({"time": self.time, **self.traces})

    def to_pandas(self):
        """The recorded signals as a pandas DataFrame indexed by ``time`` [s] (pandas must be installed)."""
        return self.to_arrow().to_pandas().set_index("time")


@dataclass(slots=True, eq=False)
class FastUnit:
    """One component as both step loops see it.

    The fields named like stepper.c's ``cs_unit`` fields are what the C loop
    gets (:meth:`to_c`: arrays and functions as addresses); the Python loop
    calls the same functions with ``set_args``/``get_args``/``step_tail``,
    built once from those fields.
    """

    unit: Unit
    version: int  # 2 or 3
    rate: int  # steps every `rate` macro steps
    h: float  # its communication step [s]
    component: int  # the FMU instance
    set: Callable[..., int]  # the binary's SetReal/SetFloat64, DoStep, GetReal/GetFloat64
    step: Callable[..., int]
    get: Callable[..., int]
    in_vrs: np.ndarray  # of the Float64 inputs
    n_in_vrs: int
    ubuf: np.ndarray  # the input buffer (every kind's slots)
    n_in: int
    gather: np.ndarray  # one index into V per input; plug and unplug rewrite it in place
    out_vrs: np.ndarray  # of the Float64 outputs
    n_out_vrs: int
    out: np.ndarray  # its outputs: a view of V
    n_out: int
    set_args: tuple
    step_tail: tuple  # the arguments of step after (component, t, h)
    get_args: tuple
    n_in_f64: int = 0  # the Float64 inputs: the first n_in_f64 slots of ubuf
    n_out_f64: int = 0  # the Float64 outputs: the first n_out_f64 slots of out
    chans: object = None  # the C loop's array of CsChan (inputs, then outputs), None without channels
    n_in_chans: int = 0
    n_chans: int = 0
    in_chans: tuple = ()  # the Python loop's: (channel, its Set's arguments) per input channel
    out_chans: tuple = ()  # (channel, its Get's arguments) per output channel
    copy: tuple | None = None  # (ubuf, first source in V, bytes) when gather is one contiguous run of V
    wall: float = 0.0  # the Python loop's time in set + doStep + get [s]

    @classmethod
    def of(cls, unit: Unit, macro_step: float, V: np.ndarray) -> "FastUnit":
        slave = unit.slave
        out = V[unit.out_offset: unit.out_offset + unit.n_out]
        chans = [(ch, _channel_args(unit, ch)) for ch in unit.channels]
        fu = cls(unit=unit, version=slave.version, rate=unit.rate, h=macro_step * unit.rate,
                 component=slave.component, set=slave.set, step=slave.step, get=slave.get,
                 in_vrs=unit.in_vrs, n_in_vrs=len(unit.in_vrs), ubuf=unit.ubuf, n_in=unit.n_in,
                 gather=unit.gather, out_vrs=unit.out_vrs, n_out_vrs=len(unit.out_vrs), out=out, n_out=unit.n_out,
                 set_args=slave.value_args(unit.in_vrs.ctypes.data, len(unit.in_vrs), unit.ubuf.ctypes.data,
                                           unit.n_in_f64),
                 step_tail=slave.step_tail,
                 get_args=slave.value_args(unit.out_vrs.ctypes.data, len(unit.out_vrs), out.ctypes.data,
                                           unit.n_out_f64),
                 n_in_f64=unit.n_in_f64, n_out_f64=unit.n_out_f64,
                 in_chans=tuple(c for c in chans if not c[0].output), out_chans=tuple(c for c in chans if c[0].output))
        if chans:
            fu.n_in_chans, fu.n_chans = len(fu.in_chans), len(chans)
            fu.chans = (CsChan * len(chans))(*(_cs_chan(ch, unit, V) for ch, _ in chans))
        return fu

    def to_c(self) -> CsUnit:
        """The cs_unit of this component: the fields of the same names, arrays and functions as addresses."""
        c = CsUnit()
        for name, _ in CsUnit._fields_:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value = value.ctypes.data
            elif name in ("set", "step", "get"):
                value = ctypes.cast(value, ctypes.c_void_p).value
            elif name == "chans":
                value = ctypes.addressof(value) if value is not None else None
            setattr(c, name, value)
        return c


def _channel_args(unit: Unit, ch: Channel) -> tuple:
    """The arguments of a channel's Set or Get (its binary's function) on its own buffer."""
    return unit.slave.value_args(ch.vrs.ctypes.data, len(ch.vrs), ch.buf.ctypes.data, ch.n)


def _cs_chan(ch: Channel, unit: Unit, V: np.ndarray) -> CsChan:
    """stepper.c's cs_chan of a channel: its slots in the unit's input buffer or in V."""
    slots = (unit.ubuf if not ch.output else V)[ch.offset:]
    return CsChan(kind=ch.code, output=int(ch.output), fn=ctypes.cast(ch.fn, ctypes.c_void_p).value,
                  vrs=ch.vrs.ctypes.data, n_vrs=len(ch.vrs), n=ch.n, slots=slots.ctypes.data, buf=ch.buf.ctypes.data)


def _to_fmu(ch: Channel, ubuf: np.ndarray) -> None:
    """An input channel's slots (in the input buffer) into its buffer, as stepper.c's to_fmu."""
    src = ubuf[ch.offset: ch.offset + ch.n]
    if ch.kind.family == "float":
        np.copyto(ch.buf, src, casting="unsafe")
    elif ch.kind.family == "bool":
        np.not_equal(src.view(np.int64), 0, out=ch.buf, casting="unsafe")
    else:  # an integer's pattern, narrowed to the FMU's width
        np.copyto(ch.buf, src.view(np.int64), casting="unsafe")


def _from_fmu(ch: Channel, V: np.ndarray) -> None:
    """An output channel's buffer into its slots of V, as stepper.c's from_fmu."""
    dst = V[ch.offset: ch.offset + ch.n]
    if ch.kind.family == "float":
        np.copyto(dst, ch.buf, casting="unsafe")
    elif ch.kind.family == "bool":
        np.not_equal(ch.buf, 0, out=dst.view(np.int64), casting="unsafe")
    elif ch.kind.name == "UInt64":
        np.copyto(dst.view(np.uint64), ch.buf)
    else:
        np.copyto(dst.view(np.int64), ch.buf, casting="unsafe")


class _CompiledEvent:
    def __init__(self, event: Event, condition, sets: list[tuple[Unit, Setting]]):
        self.event = event
        self.condition = condition
        self.sets = sets  # event.set, resolved
        self.previous = False
        self.fired: list[float] = []


class Master:
    def __init__(self, plan: Plan, jacobi: bool | None = None):
        self.plan = plan
        system = plan.system
        self.jacobi = (system.master == "jacobi") if jacobi is None else jacobi
        self.h = system.step
        self.V = np.zeros(plan.n_values)
        for (i, pos), slot in plan.const_offset.items():
            store(self.V, slot, plan.slot_kinds[slot], _start_of(plan.units[i], pos))
        kinds = plan.slot_kinds
        self._int_slots = np.array([k.integer for k in kinds], dtype=bool)  # integer patterns, not doubles
        self.order = list(range(len(plan.units))) if self.jacobi else gauss_seidel_order(plan)
        self.loops = algebraic_loops(plan)
        if self.loops and system.algebraic_loops != "iterate":
            raise ConfigError(system.settings_origin or plan.units[0].comp.origin,
                              "algebraic loop: " + format_cycle(self.loops[0]) + " (every link in it is a direct "
                              "feedthrough; set algebraic_loops = \"iterate\" in [system] to solve it by fixed-point "
                              "iteration)")
        self.iterate = bool(self.loops)
        self._condition_reads: set[int] = set()  # integer-like slots an event condition reads
        self.events = [self._compile_event(e) for e in system.events]
        # what an event condition reads: V, or with integer-like outputs among its terms a copy of V in which
        # those slots hold their values as doubles (made after each macro step)
        reads = sorted(self._condition_reads)
        self._condition_slots = np.array(reads, dtype=np.intp)
        self._condition_kinds = [kinds[i] for i in reads]
        self._condition_V = np.zeros(plan.n_values) if reads else None
        n_out = sum(u.n_out for u in plan.units)
        # the finite check: one dot product over the Float outputs (V's outputs part, or a gather of them
        # when some outputs are integer patterns)
        self._float_outputs = None if not self._int_slots[:n_out].any() else \
            np.flatnonzero(~self._int_slots[:n_out])
        n_float = n_out if self._float_outputs is None else len(self._float_outputs)
        self._outputs = self.V[:n_out] if self._float_outputs is None else np.zeros(n_float)
        self._zeros = np.zeros(n_float)
        self.plugged: dict[tuple[str, str], Link] = {(str(l.conn.source), str(l.conn.target)): l for l in plan.links}
        self.iterations = 0
        self.log_fmu = False  # instantiate the FMUs with debug logging on
        # leave the FMU instances alive at the end of the run (terminated), for a reset and the next run on
        # other plans around the same instances (orchestrator/sweep.py's KeptFMUs)
        self.keep_instances = False
        self.init_cache: bool | None = None  # the initialization-state cache: None from the environment
        self.init_cache_outcome: dict[str, str] = {}  # per cached component, "hit" or "miss" (set by _initialize)
        self._stepper = load_stepper(cache_root())  # None: the Python loop
        # the fast path, made by _prepare_fast_path once the FMUs are initialized
        self._fast: list[FastUnit] = []  # in self.order
        self._fast_of: dict[int, FastUnit] = {}  # by index into plan.units
        self._cs_units = None  # the C loop's array of CsUnit, in self.order
        self._cs_failure = CsFailure()
        self._cs_step: Callable[[int, float], int] | None = None  # cs_macro_step(n, t) on _cs_units

    # ------------------------------------------------------------------ events

    def _lookup(self, comp: str, port: str, element: int | None) -> int:
        try:
            unit = self.plan.unit(comp)
        except KeyError:
            raise ConfigError(None, f"unknown component '{comp}' in an event condition") from None
        for p in unit.out_ports:
            if p.name == port:
                if element is None:
                    if p.size != 1:
                        raise ConfigError(None, f"'{comp}.{port}' has {p.size} elements; write {comp}.{port}[i]")
                    element = 1
                if not 1 <= element <= p.size:
                    raise ConfigError(None, f"'{comp}.{port}[{element}]' is out of range (size {p.size})")
                slot = unit.out_position(p) + element - 1
                if p.kind.integer:  # read as its value, not as its pattern
                    self._condition_reads.add(slot)
                return slot
        raise ConfigError(None, f"'{comp}' has no output '{port}' (conditions read outputs)")

    def _compile_event(self, event: Event) -> _CompiledEvent:
        def lookup(comp, port, element):
            try:
                return self._lookup(comp, port, element)
            except ConfigError as exc:
                raise ConfigError(event.origin, exc.message) from None

        condition = compile_condition(event.when, event.origin, lookup)
        sets = [self._resolve_set(key, value, event) for key, value in event.set.items()]
        return _CompiledEvent(event, condition, sets)

    def _resolve_set(self, text: str, value, event: Event) -> tuple[Unit, Setting]:
        comp, _, var = text.partition(".")
        try:
            unit = self.plan.unit(comp)
        except KeyError:
            raise ConfigError(event.origin, f"set: unknown component '{comp}' in '{text}'") from None
        key = ParamKey.parse(var)
        port = unit.ports.get(key.name)
        if port is None or port.causality not in ("input", "parameter"):
            raise ConfigError(event.origin, f"set: '{comp}' has no input or parameter '{key.name}'")
        return unit, make_setting(port, key, value, event.origin, text)

    def _fire(self, ev: _CompiledEvent, t: float) -> None:
        e = ev.event
        for conn in e.unplug:
            self._unplug(conn)
        for conn in e.plug:
            self._plug(conn)
        for unit, setting in ev.sets:
            self._set_variable(unit, setting)
        ev.fired.append(t)

    def _unplug(self, conn: Connection) -> None:
        link = self.plugged.pop((str(conn.source), str(conn.target)), None)
        if link is None:
            raise SimulationError(f"{conn.origin}: unplug '{conn}': no such connection is plugged")
        unit_index = link.dst_unit
        unit = self.plan.units[unit_index]
        bits = self.V.view(np.uint64)  # a slot is copied as bytes (an integer's pattern stays one)
        for pos, src in zip(link.dst_pos, link.src):
            slot = self.plan.const_offset[(unit_index, int(pos))]
            bits[slot] = bits[src]  # the input keeps the last value it received
            unit.gather[pos] = slot
        self._refresh_gather(unit_index)

    def _plug(self, conn: Connection) -> None:
        key = (str(conn.source), str(conn.target))
        if key in self.plugged:
            return
        link = self.plan.link(conn)
        for other in self.plugged.values():
            if other.dst_unit == link.dst_unit and np.intersect1d(other.dst_pos, link.dst_pos).size:
                raise SimulationError(f"{conn.origin}: plug '{conn}': '{conn.target}' is already fed by "
                                      f"'{other.conn}'; unplug it in the same event")
        self.plugged[key] = link
        self.plan.units[link.dst_unit].gather[link.dst_pos] = link.src
        self._refresh_gather(link.dst_unit)

    def _set_variable(self, unit: Unit, setting: Setting) -> None:
        port = setting.port
        if port.name in unit.in_offset:  # a pluggable input: its constant slots
            i = self.plan.units.index(unit)
            for k, v in zip(setting.elements, setting.values):
                store(self.V, self.plan.const_offset[(i, unit.in_offset[port.name] + k)], port.kind, v)
            return
        self._send(unit, port, setting.elements, setting.values)

    def _send(self, unit: Unit, port: Port, elements: list[int], values: list[float]) -> None:
        slave = unit.slave
        status = slave.set_elements(port, elements, values)
        if status > 1:
            raise SimulationError(f"setting '{unit.name}.{port.name}' failed: {slave.last_messages()}",
                                  unit.name, None, slave.last_messages())

    # ------------------------------------------------------------------ the run

    def _initialize(self) -> None:
        from .init_cache import InitCache

        system = self.plan.system
        # an expensive initialization (the plant's settling) made before with the same calls is restored
        # from the initialization-state cache (init_cache.py; off: self.init_cache = False or COSOT_INIT_CACHE=0)
        cache = InitCache(self.plan.units, getattr(self, "init_cache", None))
        for unit in self.plan.units:
            if unit.slave.instantiated:  # kept alive by an earlier run (keep_instances): as if instantiated
                unit.slave.reset()
            else:
                unit.slave.instantiate(logging_on=self.log_fmu)
        for unit in self.plan.units:
            for setting in unit.settings:  # comp.parameters, parsed at load
                self._set_variable(unit, setting)
            unit.slave.setup(system.start_time, system.stop_time)
        # exchange values in initialization mode so that outputs that read inputs start consistent
        for _ in range(2):
            for i in self.order:
                unit = self.plan.units[i]
                self._exchange_in(unit, system.start_time)
                self._read_outputs(unit, system.start_time)
        for unit in self.plan.units:
            unit.slave.exit_initialization()
        self.init_cache_outcome = cache.close()  # {component: "hit", "miss" or "uncached"}
        for unit in self.plan.units:
            self._read_outputs(unit, system.start_time)
        self._prepare_fast_path()

    def _exchange_in(self, unit: Unit, t: float) -> None:
        if unit.n_in == 0:
            return
        np.take(self.V, unit.gather, out=unit.ubuf)
        if unit.n_in_f64:
            status = unit.slave.set_values(unit.in_vrs, unit.ubuf[: unit.n_in_f64])
            if status > 1:
                raise self._failure(unit, t, Phase.SET, status)
        for ch in unit.channels:
            if not ch.output:
                _to_fmu(ch, unit.ubuf)
                status = ch.fn(*_channel_args(unit, ch))
                if status > 1:
                    raise self._failure(unit, t, Phase.SET, status)

    def _read_outputs(self, unit: Unit, t: float) -> None:
        if unit.n_out_f64:
            out = self.V[unit.out_offset: unit.out_offset + unit.n_out_f64]
            status = unit.slave.get_values(unit.out_vrs, out)
            if status > 1:
                raise self._failure(unit, t, Phase.GET, status)
        for ch in unit.channels:
            if ch.output:
                status = ch.fn(*_channel_args(unit, ch))
                if status > 1:
                    raise self._failure(unit, t, Phase.GET, status)
                _from_fmu(ch, self.V)

    def _failure(self, unit: Unit, t: float, phase: Phase, status: int) -> SimulationError:
        log = unit.slave.last_messages()
        name = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else str(status)
        return SimulationError(f"component '{unit.name}' failed {phase.doing} (status {name}) at t = {t:.6g} s" +
                               (f": {log}" if log else ""), unit.name, t, log)

    def _prepare_fast_path(self) -> None:
        """One FastUnit per component, in order, and the C loop's copy of them."""
        self._fast = [FastUnit.of(self.plan.units[i], self.h, self.V) for i in self.order]
        self._fast_of = dict(zip(self.order, self._fast))
        for i in self.order:
            self._refresh_gather(i)
        if self._stepper is not None:
            self._cs_units = (CsUnit * len(self._fast))(*(fu.to_c() for fu in self._fast))
            self._cs_step = functools.partial(self._stepper.cs_macro_step, self._cs_units, len(self._cs_units),
                                              self.V.ctypes.data, int(self.jacobi), ctypes.pointer(self._cs_failure))

    def _native_step(self, n: int, t: float) -> None:
        if self._cs_step(n, t):
            f = self._cs_failure
            raise self._failure(self._fast[f.unit].unit, t, Phase(f.phase), f.status)

    def _collect_walls(self) -> None:
        for k, fu in enumerate(self._fast):
            fu.unit.wall = fu.wall + (self._cs_units[k].wall if self._cs_units is not None else 0.0)

    def _refresh_gather(self, unit_index: int) -> None:
        """Gather by one memmove when the inputs read one contiguous run of V, else numpy.take."""
        fu = self._fast_of.get(unit_index)
        if fu is None:  # before the fast path is made
            return
        g = fu.gather
        if fu.n_in and np.array_equal(g, np.arange(g[0], g[0] + len(g))):
            fu.copy = (fu.ubuf.ctypes.data, self.V.ctypes.data + 8 * int(g[0]), 8 * len(g))
        else:
            fu.copy = None

    def _macro_step(self, n: int, t: float) -> None:
        """The Python loop: what cs_macro_step does, over the same FastUnits."""
        clock = time.perf_counter
        memmove, take, V = ctypes.memmove, np.take, self.V
        jacobi = self.jacobi
        if jacobi:  # every component reads the values of the last communication point
            for fu in self._fast:
                if fu.n_in and n % fu.rate == 0:
                    if fu.copy is None:
                        take(V, fu.gather, out=fu.ubuf)
                    else:
                        memmove(*fu.copy)
        for k, fu in enumerate(self._fast):
            if n % fu.rate:
                continue
            self._py_unit = k
            t0 = clock()
            if fu.n_in:
                if not jacobi:
                    if fu.copy is None:
                        take(V, fu.gather, out=fu.ubuf)
                    else:
                        memmove(*fu.copy)
                if fu.n_in_f64:
                    status = fu.set(*fu.set_args)
                    if status > 1:
                        raise self._failure(fu.unit, t, Phase.SET, status)
                for ch, args in fu.in_chans:
                    _to_fmu(ch, fu.ubuf)
                    status = ch.fn(*args)
                    if status > 1:
                        raise self._failure(fu.unit, t, Phase.SET, status)
            status = fu.step(fu.component, t, fu.h, *fu.step_tail)
            if status > 1:
                raise self._failure(fu.unit, t, Phase.STEP, status)
            if fu.n_out_f64:
                status = fu.get(*fu.get_args)
                if status > 1:
                    raise self._failure(fu.unit, t, Phase.GET, status)
            for ch, args in fu.out_chans:
                status = ch.fn(*args)
                if status > 1:
                    raise self._failure(fu.unit, t, Phase.GET, status)
                _from_fmu(ch, V)
            fu.wall += clock() - t0
        self._py_unit = -1

    def _iterated_step(self, n: int, t: float) -> None:
        """Fixed-point iteration of one macro step: roll every FMU back and redo it with the newest outputs."""
        units = self.plan.units
        states = [u.slave.get_state() for u in units]
        previous = self.V.copy()
        system = self.plan.system
        for k in range(system.max_iterations):
            (self._native_step if self._cs_units is not None else self._macro_step)(n, t)
            self.iterations += 1
            change = self._change(previous)
            if change <= system.tolerance * (1.0 + np.max(np.abs(self.V[~self._int_slots]), initial=0.0)):
                break
            previous[:] = self.V
            for u, s in zip(units, states):
                u.slave.set_state(s)
        else:
            raise SimulationError(f"the algebraic loop {format_cycle(self.loops[0])} did not converge in "
                                  f"{system.max_iterations} iterations at t = {t:.6g} s (last change {change:.3g})")
        for u, s in zip(units, states):
            u.slave.free_state(s)

    def _change(self, previous: np.ndarray) -> float:
        """The largest change of a Float slot since ``previous``; inf when an integer-like one changed."""
        floats = ~self._int_slots
        if not self.V.size:
            return 0.0
        if self._int_slots.any() and np.any(self.V.view(np.uint64)[self._int_slots] !=
                                            previous.view(np.uint64)[self._int_slots]):
            return math.inf
        return float(np.max(np.abs(self.V[floats] - previous[floats]), initial=0.0))

    def _condition_values(self) -> np.ndarray:
        """What event conditions read: V, or a copy of it whose integer-like slots they read hold values."""
        if self._condition_V is None:
            return self.V
        C = self._condition_V
        np.copyto(C, self.V)
        for slot, kind in zip(self._condition_slots, self._condition_kinds):
            C[slot] = as_floats(self.V[slot: slot + 1], kind)[0]
        return C

    def _check_finite(self, t: float) -> None:
        # one dot product: NaN or Inf anywhere makes it NaN (0 * inf = nan); only then search
        if self._float_outputs is not None:
            self.V.take(self._float_outputs, out=self._outputs)
        if math.isfinite(self._outputs.dot(self._zeros)):
            return
        k = int(np.argmin(np.isfinite(self._outputs)))
        if self._float_outputs is not None:
            k = int(self._float_outputs[k])
        name = self.plan.signal_names[k]
        unit = self.plan.unit(self.plan.signals[k].component)
        raise SimulationError(f"signal '{name}' is not finite ({self.V[k]}) at t = {t:.6g} s", unit.name, t,
                              unit.slave.last_messages())

    def run(self, folder: Path | None, progress: bool = True, timeout_step: float | None = None) -> RunResult:
        """The run, in a worker thread supervised by supervise.py: SIGINT/SIGTERM end it as ``interrupted``/
        ``terminated`` after the current macro step, ``timeout_step`` [s] limits each set/doStep/get
        (``timeout``), and a run stuck in an FMU is taken over and returned all the same."""
        from .supervise import Supervisor

        return Supervisor(self, timeout_step).run(lambda: self._run(folder, progress))

    # what the supervisor reads and sets (supervise.py)
    stop_request: str | None = None  # "interrupted", "terminated" or "timeout": end after this macro step
    stop_detail: tuple[str, str | None] | None = None  # (message, component) of the request
    crash_report: tuple[int, bytes] | None = None  # (summary.json's fd, head): stepper.c's report of a crash
    _step_n = -1  # the macro step in progress
    _position = None  # stepper.c's (cs_current_unit, cs_current_step), when the C loop runs
    _py_unit = -1  # the Python loop's unit in set/doStep/get (index into self._fast), -1 between

    def position(self) -> tuple[int, int]:
        """(macro step, index into self._fast of the unit in set/doStep/get or -1): where the loop is."""
        if self._cs_units is not None and self._position is not None:
            unit, step = self._position
            return int(step.value), int(unit.value)
        return self._step_n, self._py_unit

    def unit_at(self, k: int) -> str:
        return self._fast[k].unit.name if 0 <= k < len(self._fast) else "?"

    def _arm_crash_report(self) -> None:
        if self.crash_report is None or self._stepper is None:
            return
        import json

        fd, head = self.crash_report
        names = [json.dumps(self.plan.units[i].name).encode() for i in self.order]
        if self._stepper.cs_crash_arm(fd, head, (ctypes.c_char_p * max(1, len(names)))(*names), len(names)) == 0:
            self._crash_armed = True

    def _disarm_crash_report(self) -> None:
        if getattr(self, "_crash_armed", False):
            self._stepper.cs_crash_disarm()
            self._crash_armed = False

    def _run(self, folder: Path | None, progress: bool) -> RunResult | None:
        from .native import current_position

        plan, system = self.plan, self.plan.system
        indices = recorded(plan)
        names = [plan.signal_names[i] for i in indices]
        self._position = current_position(self._stepper) if self._stepper is not None else None
        self._end_lock = threading.Lock()
        self._ended = False
        self._wall0 = wall0 = time.perf_counter()
        self._loop0 = loop0 = None
        t = system.start_time
        status, error = "ok", None
        rec = None
        # the outputs that say a robot fell (cosot's FallIndicator annotation): (component, index into V)
        falls = [(u.name, plan.signal_names.index(f"{u.name}.{u.fall_indicator}")) for u in plan.units
                 if u.fall_indicator and f"{u.name}.{u.fall_indicator}" in plan.signal_names]
        self._fell = None
        bar = _Progress(system.stop_time - system.start_time, enabled=progress)
        try:
            meta = signal_metadata(plan)
            kinds = [plan.slot_kinds[i] for i in indices]
            rec = Recorder(folder, names, indices, system.record.format, metadata=[meta[i] for i in indices],
                           kinds=kinds) if folder else _MemoryRecorder(names, indices, kinds)
            self._rec = rec
            every = 1 if system.record.interval is None else max(1, int(round(system.record.interval / self.h)))
            n_steps = int(round((system.stop_time - system.start_time) / self.h))
            self._arm_crash_report()
            self._initialize()
            rec.record(t, self.V)
            self._loop0 = loop0 = time.perf_counter()
            step = self._iterated_step if self.iterate else \
                (self._native_step if self._cs_units is not None else self._macro_step)
            for n in range(n_steps):
                if self.stop_request is not None:
                    break
                self._step_n = n
                step(n, t)
                t = system.start_time + (n + 1) * self.h
                self._check_finite(t)
                C = self._condition_values() if self.events else self.V
                for ev in self.events:
                    now = ev.condition(C, t)
                    if now and not ev.previous and not (ev.event.once and ev.fired):
                        self._fire(ev, t)
                    ev.previous = now
                if falls and self._fell is None:
                    self._fell = next(({"component": c, "time": t} for c, i in falls if self.V[i] >= 0.5), None)
                if (n + 1) % every == 0:
                    rec.record(t, self.V)
                if (n & 255) == 0:
                    bar.update(t - system.start_time)
            if self.stop_request is not None:
                status, error = self._stopped(t)
        except RecordingError as exc:
            status, error = "error", SimulationError(str(exc), None, t)
        except SimulationError as exc:
            status, error = "error", exc
            if exc.time is None:
                exc.time = t
        except KeyboardInterrupt:
            status, error = "interrupted", SimulationError(f"interrupted at t = {t:.6g} s", None, t)
        except Exception as exc:  # an FMI call through FMPy raised (initialization, state get/set)
            failing = next((u for u in plan.units if u.slave.log and u.slave.log[-1][0] >= 3), None)
            status = "error"
            error = SimulationError(f"{type(exc).__name__}: {exc}" +
                                    (f" (component '{failing.name}': {failing.slave.last_messages()})" if failing else ""),
                                    failing.name if failing else None, t, failing.slave.last_messages() if failing else "")
        finally:
            bar.close(finished=status == "ok")
            with self._end_lock:
                taken, self._ended = self._ended, True
            if taken:  # the supervisor ended the run while an FMU hung; it has come back since: free the FMUs
                for unit in plan.units:
                    unit.slave.terminate_and_free()
                return None
            self._step_n = -1
            loop = time.perf_counter() - loop0 if loop0 is not None else 0.0
            self._collect_walls()
            try:
                if rec is not None:
                    rec.close()
            except RecordingError as exc:
                if status == "ok":
                    status, error = "error", SimulationError(str(exc), None, t)
            finally:
                self._disarm_crash_report()
                for unit in plan.units:
                    if self.keep_instances:
                        unit.slave.terminate()
                    else:
                        unit.slave.terminate_and_free()
                remove_dirs(plan.unzip_dirs)
        wall = time.perf_counter() - wall0
        times, traces = rec.traces()
        if status == "ok" and self._fell is not None:
            status = "fell"
        summary = self._summary(status, error, t, wall, loop)
        if falls:
            summary["fell"] = self._fell  # None: it has a robot that did not fall
        return RunResult(status, folder, times, traces, summary, error)

    def _stopped(self, t: float) -> tuple[str, SimulationError]:
        status = self.stop_request
        message, component = self.stop_detail or (status, None)
        if status == "timeout":
            return status, SimulationError(f"{message} at t = {t:.6g} s", component, t)
        return status, SimulationError(f"{status} at t = {t:.6g} s" + (f": {message}" if self.stop_detail else ""),
                                       component, t)

    def take_over(self) -> RunResult | None:
        """End the run from the supervisor's thread while the worker is stuck in an FMU: the traces so far
        written, the extractions removed, the instances left alone (one is in use). None when the worker
        has reached the end of the run itself (it returns the result)."""
        lock = getattr(self, "_end_lock", None)
        if lock is None:
            return None
        with lock:
            if self._ended:
                return None
            self._ended = True
        system = self.plan.system
        n, k = self.position()
        t = system.start_time + max(0, n) * self.h
        status = self.stop_request or "interrupted"
        if k >= 0 and self.stop_detail is None:
            self.stop_detail = (f"component '{self.unit_at(k)}' did not return from doStep", self.unit_at(k))
        status, error = self._stopped(t)
        loop = time.perf_counter() - self._loop0 if self._loop0 is not None else 0.0
        rec = getattr(self, "_rec", None)
        try:
            if rec is not None:
                rec.close()
        except RecordingError as exc:
            error = SimulationError(f"{error}; {exc}", error.component, t)
        finally:
            self._disarm_crash_report()
            remove_dirs(self.plan.unzip_dirs)
        self._collect_walls()
        wall = time.perf_counter() - self._wall0
        times, traces = rec.traces() if rec is not None else (np.empty(0), {})
        summary = self._summary(status, error, t, wall, loop)
        return RunResult(status, rec.folder if rec is not None and hasattr(rec, "folder") else None, times, traces,
                         summary, error)

    def _summary(self, status: str, error: SimulationError | None, t: float, wall: float, loop: float) -> dict:
        plan = self.plan
        per = {u.name: u.wall for u in plan.units}
        simulated = t - plan.system.start_time
        out = {
            "system": plan.system.name,
            "status": status,
            "master": "jacobi" if self.jacobi else "gauss-seidel",
            "order": [plan.units[i].name for i in self.order],
            "step_loop": "c" if self._stepper is not None else "python",
            "start_time": plan.system.start_time,
            "stop_time": plan.system.stop_time,
            "step": self.h,
            "simulated_time": simulated,
            "wall_time": wall,
            "real_time_factor": simulated / wall if wall > 0 else math.inf,
            "wall_time_per_component": per,
            "wall_time_loop": loop,
            # the master's own cost in the step loop: everything but the components' set/doStep/get
            "wall_time_master": max(0.0, loop - sum(per.values())),
            "wall_time_setup": max(0.0, wall - loop),
            "events": {(ev.event.name or ev.event.when): ev.fired for ev in self.events},
        }
        if self.iterate:
            out["fixed_point_iterations"] = self.iterations
        if error is not None:
            out["error"] = {"message": str(error), "component": error.component, "time": error.time,
                            "fmu_log": error.log}
        return out


class _MemoryRecorder(Recorder):
    """Same rows, no files (load_system(...).run(out=None))."""

    def __init__(self, names, indices, kinds=None):
        self.names, self.indices, self.kinds = names, indices, kinds
        self.block = np.empty((4096, 1 + len(names)))
        self.rows, self.blocks = 0, []

    def flush(self):
        if self.rows:
            self.blocks.append(self.block[: self.rows].copy())
            self.rows = 0

    def close(self):
        self.flush()


class _Progress:
    """A progress bar of simulated time on a terminal (tqdm: elapsed, remaining, simulated seconds per second),
    shown once a run has taken more than ``delay`` seconds; it ends at 100 % when the run reached its stop."""

    def __init__(self, total: float, enabled: bool, stream=None, delay: float = 1.0):
        self.total = total
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled and (stream is not None or sys.stderr.isatty())
        self.delay = delay
        self.start = time.perf_counter()
        self._bar = None

    def update(self, done: float) -> None:
        if not self.enabled or time.perf_counter() - self.start < self.delay:
            return
        if self._bar is None:
            from tqdm import tqdm  # imported only for a run long enough to show it

            self._bar = tqdm(total=self.total, file=self.stream, dynamic_ncols=True, leave=True, mininterval=0.2,
                             bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s simulated "
                                        "[{elapsed}<{remaining}, {rate_fmt}]", unit="s")
        self._bar.n = min(done, self.total)
        self._bar.refresh()

    def close(self, finished: bool = False) -> None:
        if self._bar is not None:
            if finished:
                self._bar.n = self.total
                self._bar.refresh()
            self._bar.close()


def _start_of(unit: Unit, pos: int):
    """The start value of the input element at ``pos`` of the unit's input buffer (0 when it has none)."""
    for p in unit.in_ports:
        off = unit.in_offset[p.name]
        if off <= pos < off + p.size:
            start = p.start[pos - off]
            return 0 if start is None else start
    return 0
