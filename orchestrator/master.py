"""The co-simulation master: a fixed macro step, Gauss-Seidel or Jacobi, multi-rate, events.

Per macro step and component: one ``numpy.take`` gathers its inputs from the
value vector V, one SetReal/SetFloat64 call sends them, DoStep, one
GetReal/GetFloat64 call writes its outputs straight into V. Nothing is
allocated in the loop. Events are checked after each macro step.
"""

from __future__ import annotations

import ctypes
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .events import compile_condition
from .graph import algebraic_loops, format_cycle, gauss_seidel_order
from .plan import Link, Plan, Unit, _indices, _value_offset, parameter_values, recorded, remove_dirs
from .native import Unit as NativeUnit
from .native import load_stepper
from .recorder import Recorder
from .system import ConfigError, Connection, Event


class SimulationError(RuntimeError):
    """A failure during the run: which component, at what simulated time, and the FMU's log."""

    def __init__(self, message: str, component: str | None = None, time: float | None = None, log: str = ""):
        self.component, self.time, self.log = component, time, log
        super().__init__(message)


@dataclass
class RunResult:
    status: str  # "ok", "error", "interrupted"
    folder: Path | None
    time: np.ndarray
    traces: dict[str, np.ndarray]
    summary: dict = field(default_factory=dict)
    error: SimulationError | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.traces[name]


class _CompiledEvent:
    def __init__(self, event: Event, condition):
        self.event = event
        self.condition = condition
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
            self.V[slot] = _start_of(plan.units[i], pos)
        self.order = list(range(len(plan.units))) if self.jacobi else gauss_seidel_order(plan)
        self.loops = algebraic_loops(plan)
        if self.loops and system.algebraic_loops != "iterate":
            raise ConfigError(system.settings_origin or plan.units[0].comp.origin,
                              "algebraic loop: " + format_cycle(self.loops[0]) + " (every link in it is a direct "
                              "feedthrough; set algebraic_loops = \"iterate\" in [system] to solve it by fixed-point "
                              "iteration)")
        self.iterate = bool(self.loops)
        self.events = [self._compile_event(e) for e in system.events]
        n_out = sum(u.n_out for u in plan.units)
        self._outputs = self.V[:n_out]  # a view: the outputs part of V
        self._zeros = np.zeros(n_out)
        self.plugged: dict[tuple[str, str], Link] = {(str(l.conn.source), str(l.conn.target)): l for l in plan.links}
        self.iterations = 0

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
                return unit.out_offset + _value_offset(unit.out_ports, p) + element - 1
        raise ConfigError(None, f"'{comp}' has no output '{port}' (conditions read outputs)")

    def _compile_event(self, event: Event) -> _CompiledEvent:
        def lookup(comp, port, element):
            try:
                return self._lookup(comp, port, element)
            except ConfigError as exc:
                raise ConfigError(event.origin, exc.message) from None

        condition = compile_condition(event.when, event.origin, lookup)
        for key in event.set:
            self._resolve_set(key, event)
        return _CompiledEvent(event, condition)

    def _resolve_set(self, key: str, event: Event):
        comp, _, var = key.partition(".")
        try:
            unit = self.plan.unit(comp)
        except KeyError:
            raise ConfigError(event.origin, f"set: unknown component '{comp}' in '{key}'") from None
        name = var.split("[")[0]
        port = unit.ports.get(name)
        if port is None or port.causality not in ("input", "parameter"):
            raise ConfigError(event.origin, f"set: '{comp}' has no input or parameter '{name}'")
        return unit, port, var

    def _fire(self, ev: _CompiledEvent, t: float) -> None:
        e = ev.event
        for conn in e.unplug:
            self._unplug(conn)
        for conn in e.plug:
            self._plug(conn)
        for key, value in e.set.items():
            unit, port, var = self._resolve_set(key, e)
            self._set_variable(unit, port, var, value, e.origin)
        ev.fired.append(t)

    def _unplug(self, conn: Connection) -> None:
        link = self.plugged.pop((str(conn.source), str(conn.target)), None)
        if link is None:
            raise SimulationError(f"{conn.origin}: unplug '{conn}': no such connection is plugged")
        unit_index = link.dst_unit
        unit = self.plan.units[unit_index]
        for pos, src in zip(link.dst_pos, link.src):
            slot = self.plan.const_offset[(unit_index, int(pos))]
            self.V[slot] = self.V[src]  # the input keeps the last value it received
            unit.gather[pos] = slot
        self._refresh_gather(unit_index)

    def _plug(self, conn: Connection) -> None:
        key = (str(conn.source), str(conn.target))
        if key in self.plugged:
            return
        plan = self.plan
        su, du = plan.unit(conn.source.component), plan.unit(conn.target.component)
        sp, dp = su.ports[conn.source.port], du.ports[conn.target.port]
        src = np.array([su.out_offset + _value_offset(su.out_ports, sp) + k for k in _indices(conn.source, sp)],
                       dtype=np.intp)
        dst = np.array([du.in_offset[dp.name] + k for k in _indices(conn.target, dp)], dtype=np.intp)
        di = plan.units.index(du)
        for other in self.plugged.values():
            if other.dst_unit == di and np.intersect1d(other.dst_pos, dst).size:
                raise SimulationError(f"{conn.origin}: plug '{conn}': '{conn.target}' is already fed by "
                                      f"'{other.conn}'; unplug it in the same event")
        link = Link(conn, plan.units.index(su), di, src, dst, sp.name, dp.name)
        self.plugged[key] = link
        du.gather[dst] = src
        self._refresh_gather(di)

    def _set_variable(self, unit: Unit, port, var: str, value, origin) -> None:
        values = parameter_values(port, var, value, origin)
        elements = range(port.size) if "[" not in var else [int(var.split("[")[1].rstrip("]")) - 1]
        if port.name in unit.in_offset:  # a pluggable input: its constant slots
            i = self.plan.units.index(unit)
            for k, v in zip(elements, values):
                self.V[self.plan.const_offset[(i, unit.in_offset[port.name] + k)]] = v
            return
        self._send(unit, port, list(elements), values)

    def _send(self, unit: Unit, port, elements: list[int], values: list[float]) -> None:
        slave = unit.slave
        if slave.version == 2:
            vrs = np.array([port.vrs[k] for k in elements], dtype=np.uint32)
            buf = np.array(values)
        else:  # an FMI 3.0 array is set whole
            vrs = np.array(port.vrs, dtype=np.uint32)
            buf = np.empty(port.size)
            if len(elements) < port.size:
                slave.get_values(vrs, buf)
            buf[elements] = values
        status = slave.set_values(vrs, buf)
        if status > 1:
            raise SimulationError(f"setting '{unit.name}.{port.name}' failed: {slave.last_messages()}",
                                  unit.name, None, slave.last_messages())

    # ------------------------------------------------------------------ the run

    def _initialize(self) -> None:
        system = self.plan.system
        for unit in self.plan.units:
            unit.slave.instantiate()
        for unit in self.plan.units:
            for key, value in unit.comp.parameters.items():
                port = unit.ports[key.split("[")[0]]
                if port.name in unit.in_offset:
                    self._set_variable(unit, port, key, value, unit.comp.origin)
                else:
                    elements = range(port.size) if "[" not in key else [int(key.split("[")[1].rstrip("]")) - 1]
                    self._send(unit, port, list(elements), parameter_values(port, key, value, unit.comp.origin))
            unit.slave.setup(system.start_time, system.stop_time)
        # exchange values in initialization mode so that outputs that read inputs start consistent
        for _ in range(2):
            for i in self.order:
                unit = self.plan.units[i]
                self._exchange_in(unit, system.start_time)
                self._read_outputs(unit, system.start_time)
        for unit in self.plan.units:
            unit.slave.exit_initialization()
        for unit in self.plan.units:
            self._read_outputs(unit, system.start_time)
        self._prepare_fast_path()

    def _exchange_in(self, unit: Unit, t: float) -> None:
        if unit.n_in == 0:
            return
        np.take(self.V, unit.gather, out=unit.ubuf)
        if unit.slave.set_values(unit.in_vrs, unit.ubuf) > 1:
            raise self._failure(unit, t, "setting its inputs")

    def _read_outputs(self, unit: Unit, t: float) -> None:
        if unit.n_out == 0:
            return
        out = self.V[unit.out_offset: unit.out_offset + unit.n_out]
        if unit.slave.get_values(unit.out_vrs, out) > 1:
            raise self._failure(unit, t, "reading its outputs")

    def _failure(self, unit: Unit, t: float, what: str) -> SimulationError:
        log = unit.slave.last_messages()
        return SimulationError(f"component '{unit.name}' failed {what} at t = {t:.6g} s" +
                               (f": {log}" if log else ""), unit.name, t, log)

    def _prepare_fast_path(self) -> None:
        """One tuple per component with everything the step loop needs, as raw addresses."""
        V = self.V
        self._fast = []
        for i in self.order:
            unit = self.plan.units[i]
            out_address = V.ctypes.data + 8 * unit.out_offset
            calls = unit.slave.fast_calls(unit.in_vrs, unit.ubuf, unit.out_vrs, out_address, unit.n_out)
            self._fast.append([unit, unit.rate, self.h * unit.rate, unit.slave.component, None, *calls])
            self._refresh_gather(i)

        self._native = None
        lib = load_stepper()
        if lib is not None:
            units = (NativeUnit * len(self._fast))()
            for k, entry in enumerate(self._fast):
                unit, rate, h = entry[0], entry[1], entry[2]
                set_, set_args, step, _, get, get_args = entry[5:]
                units[k] = NativeUnit(
                    version=unit.slave.version, rate=rate, h=h, component=unit.slave.component,
                    set=ctypes.cast(set_, ctypes.c_void_p).value, step=ctypes.cast(step, ctypes.c_void_p).value,
                    get=ctypes.cast(get, ctypes.c_void_p).value,
                    in_vrs=unit.in_vrs.ctypes.data, n_in_vrs=len(unit.in_vrs), ubuf=unit.ubuf.ctypes.data,
                    n_in=unit.n_in, gather=unit.gather.ctypes.data,  # modified in place by plug/unplug
                    out_vrs=unit.out_vrs.ctypes.data, n_out_vrs=len(unit.out_vrs), out=get_args[3],
                    n_out=unit.n_out, wall=0.0)
            self._native = (lib.cs_macro_step, units, len(units), self.V.ctypes.data, int(self.jacobi),
                            ctypes.c_int(0))

    def _native_step(self, n: int, t: float) -> None:
        fn, units, count, V, jacobi, status = self._native
        rc = fn(units, count, V, n, t, jacobi, ctypes.byref(status))
        if rc:
            unit = self._fast[rc // 4 - 1][0]
            raise self._failure(unit, t, ("setting its inputs", "in doStep", "reading its outputs")[rc % 4 - 1])

    def _collect_native_walls(self) -> None:
        if self._native is not None:
            for entry, native in zip(self._fast, self._native[1]):
                entry[0].wall = native.wall

    def _refresh_gather(self, unit_index: int) -> None:
        """Gather by one memmove when the inputs read one contiguous run of V, else numpy.take."""
        unit = self.plan.units[unit_index]
        for entry in getattr(self, "_fast", ()):
            if entry[0] is unit:
                g = unit.gather
                if unit.n_in == 0:
                    entry[4] = None
                elif np.array_equal(g, np.arange(g[0], g[0] + len(g))):
                    entry[4] = (self.V.ctypes.data + 8 * int(g[0]), unit.ubuf.ctypes.data, 8 * len(g))
                else:
                    entry[4] = (unit.gather, unit.ubuf)

    def _gather(self, mode) -> None:
        if len(mode) == 3:
            ctypes.memmove(mode[1], mode[0], mode[2])
        else:
            np.take(self.V, mode[0], out=mode[1])

    def _macro_step(self, n: int, t: float) -> None:
        clock = time.perf_counter
        gather = self._gather
        if self.jacobi:  # every component reads the values of the last communication point
            for entry in self._fast:
                if entry[4] is not None and n % entry[1] == 0:
                    gather(entry[4])
        jacobi = self.jacobi
        for entry in self._fast:
            unit, rate, h, component, mode, set_, set_args, step, tail, get, get_args = entry
            if n % rate:
                continue
            t0 = clock()
            if mode is not None:
                if not jacobi:
                    gather(mode)
                if set_(*set_args) > 1:
                    raise self._failure(unit, t, "setting its inputs")
            if step(component, t, h, *tail) > 1:
                raise self._failure(unit, t, "in doStep")
            if unit.n_out and get(*get_args) > 1:
                raise self._failure(unit, t, "reading its outputs")
            unit.wall += clock() - t0

    def _iterated_step(self, n: int, t: float) -> None:
        """Fixed-point iteration of one macro step: roll every FMU back and redo it with the newest outputs."""
        units = self.plan.units
        states = [u.slave.get_state() for u in units]
        previous = self.V.copy()
        system = self.plan.system
        for k in range(system.max_iterations):
            (self._native_step if self._native else self._macro_step)(n, t)
            self.iterations += 1
            change = np.max(np.abs(self.V - previous)) if self.V.size else 0.0
            if change <= system.tolerance * (1.0 + np.max(np.abs(self.V), initial=0.0)):
                break
            previous[:] = self.V
            for u, s in zip(units, states):
                u.slave.set_state(s)
        else:
            raise SimulationError(f"the algebraic loop {format_cycle(self.loops[0])} did not converge in "
                                  f"{system.max_iterations} iterations at t = {t:.6g} s (last change {change:.3g})")
        for u, s in zip(units, states):
            u.slave.free_state(s)

    def _check_finite(self, t: float) -> None:
        # one dot product: NaN or Inf anywhere makes it NaN (0 * inf = nan); only then search
        if math.isfinite(self._outputs.dot(self._zeros)):
            return
        outputs = self._outputs
        k = int(np.argmin(np.isfinite(outputs)))
        name = self.plan.signal_names[k]
        unit = self.plan.unit(name.split(".")[0])
        raise SimulationError(f"signal '{name}' is not finite ({outputs[k]}) at t = {t:.6g} s", unit.name, t,
                              unit.slave.last_messages())

    def run(self, folder: Path | None, progress: bool = True) -> RunResult:
        plan, system = self.plan, self.plan.system
        indices = recorded(plan)
        names = [plan.signal_names[i] for i in indices]
        rec = Recorder(folder, names, indices, system.record.format, system.record.rerun, system.name) \
            if folder else _MemoryRecorder(names, indices)
        every = 1 if system.record.interval is None else max(1, int(round(system.record.interval / self.h)))
        n_steps = int(round((system.stop_time - system.start_time) / self.h))
        status, error = "ok", None
        wall0 = time.perf_counter()
        t = system.start_time
        bar = _Progress(system.stop_time - system.start_time, enabled=progress)
        loop0 = None
        try:
            self._initialize()
            rec.record(t, self.V)
            loop0 = time.perf_counter()
            step = self._iterated_step if self.iterate else (self._native_step if self._native else self._macro_step)
            for n in range(n_steps):
                step(n, t)
                t = system.start_time + (n + 1) * self.h
                self._check_finite(t)
                for ev in self.events:
                    now = ev.condition(self.V, t)
                    if now and not ev.previous and not (ev.event.once and ev.fired):
                        self._fire(ev, t)
                    ev.previous = now
                if (n + 1) % every == 0:
                    rec.record(t, self.V)
                if (n & 255) == 0:
                    bar.update(t - system.start_time)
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
            loop = time.perf_counter() - loop0 if loop0 is not None else 0.0
            if getattr(self, "_native", None) is not None:
                self._collect_native_walls()
            bar.close()
            rec.close()
            for unit in plan.units:
                unit.slave.terminate_and_free()
            remove_dirs(plan.unzip_dirs)
        wall = time.perf_counter() - wall0
        times, traces = rec.traces()
        summary = self._summary(status, error, t, wall, loop)
        return RunResult(status, folder, times, traces, summary, error)

    def _summary(self, status: str, error: SimulationError | None, t: float, wall: float, loop: float) -> dict:
        plan = self.plan
        per = {u.name: u.wall for u in plan.units}
        simulated = t - plan.system.start_time
        out = {
            "system": plan.system.name,
            "status": status,
            "master": "jacobi" if self.jacobi else "gauss-seidel",
            "order": [plan.units[i].name for i in self.order],
            "step_loop": "c" if getattr(self, "_native", None) is not None else "python",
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

    def __init__(self, names, indices):
        self.names, self.indices = names, indices
        self.block = np.empty((4096, 1 + len(names)))
        self.rows, self.blocks = 0, []

    def flush(self):
        if self.rows:
            self.blocks.append(self.block[: self.rows].copy())
            self.rows = 0

    def close(self):
        self.flush()


class _Progress:
    """A one-line progress bar on a terminal, shown once a run has taken more than a second."""

    def __init__(self, total: float, enabled: bool):
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()
        self.shown = False

    def update(self, done: float) -> None:
        if not self.enabled or time.perf_counter() - self.start < 1.0:
            return
        frac = min(1.0, done / self.total) if self.total > 0 else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f}%  t = {done:.3f} s")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


def _start_of(unit: Unit, pos: int) -> float:
    for p in unit.in_ports:
        off = unit.in_offset[p.name]
        if off <= pos < off + p.size:
            start = p.start[pos - off]
            return 0.0 if start is None else float(start)
    return 0.0
