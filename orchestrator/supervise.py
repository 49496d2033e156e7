"""Supervising a run: SIGINT and SIGTERM, the per-doStep watchdog, and taking over a run stuck in an FMU.

The master's run (initialization, step loop, recording) goes on in a worker
thread; the calling thread waits for it, polling a few times a second. A
signal handler (installed when the caller is the main thread, which is where
Python delivers signals) only sets a flag: SIGINT asks for ``interrupted``,
SIGTERM for ``terminated``; the step loop sees the flag after its macro step
and ends the run as any failure does (nothing is interrupted inside a block
flush). The watchdog reads where the step loop is (stepper.c's
``cs_current_unit``/``cs_current_step``, or the Python loop's own) and, when
one component has been in the same set/doStep/get for more than
``timeout_step`` seconds, asks for ``timeout``. A worker that does not come
back within :data:`GRACE` seconds of a request (an FMU that hangs in C) is
left where it is: the calling thread ends the run itself (traces written, the
FMU instances not freed, since one is still in use) and returns.
"""

from __future__ import annotations

import signal
import threading
import time
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    from .master import Master, RunResult

GRACE = 1.0
"""seconds a stopped run's worker has to come back from an FMU before the run is taken over"""

TIMEOUT_GRACE = 0.1
"""the same for a doStep over its time limit: it had its time already"""

SIGNAL_STATUS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


class Supervisor:
    def __init__(self, master: "Master", timeout_step: float | None = None):
        if timeout_step is not None and not timeout_step > 0:
            raise ValueError(f"timeout_step must be > 0 seconds, got {timeout_step}")
        self.master = master
        self.timeout_step = timeout_step
        self.signals: list[int] = []

    def _on_signal(self, signum, frame) -> None:
        self.signals.append(signum)

    def run(self, body: Callable[[], "RunResult"]) -> "RunResult":
        master = self.master
        done = threading.Event()
        box: dict = {}

        def worker() -> None:
            try:
                if master._stepper is not None:
                    master._stepper.cs_crash_altstack()
                box["result"] = body()
            except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                box["error"] = exc
            finally:
                done.set()

        previous = {}
        if threading.current_thread() is threading.main_thread():
            for signum in SIGNAL_STATUS:
                previous[signum] = signal.signal(signum, self._on_signal)
        thread = threading.Thread(target=worker, name="cosot-run", daemon=True)
        try:
            thread.start()
            taken = self._wait(done)
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)
        if taken is not None:
            return taken
        if "error" in box:
            raise box["error"]
        return box["result"]

    def _wait(self, done: threading.Event) -> "RunResult | None":
        """Wait for the worker; the run taken over when it does not come back, else None."""
        master = self.master
        poll = 0.1 if self.timeout_step is None else min(0.1, max(0.005, self.timeout_step / 20))
        seen, since = None, 0.0
        requested_at, handled = None, 0
        while not done.wait(poll):
            now = time.monotonic()
            if len(self.signals) > handled:
                if master.stop_request is None:
                    master.stop_request = SIGNAL_STATUS.get(self.signals[handled], "interrupted")
                    requested_at = now
                elif len(self.signals) - handled > 1 or requested_at is None:  # asked twice: no more waiting
                    requested_at = now - GRACE
                handled = len(self.signals)
            if self.timeout_step is not None and master.stop_request is None:
                position = master.position()
                if position[1] < 0:
                    seen = None
                elif position != seen:
                    seen, since = position, now
                elif now - since > self.timeout_step:
                    unit = master.unit_at(position[1])
                    master.stop_request = "timeout"
                    master.stop_detail = (f"component '{unit}' did not return from doStep within "
                                          f"{self.timeout_step:g} s (the doStep time limit)", unit)
                    requested_at = now - GRACE + TIMEOUT_GRACE
            if requested_at is not None and now - requested_at >= GRACE:
                result = master.take_over()
                if result is not None:
                    return result
                requested_at = None  # the worker is finishing the run itself: wait for it
        return None
