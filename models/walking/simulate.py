"""Run a walking kernel tick by tick in Python (the loop an FMU's doStep performs), for tests and examples."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..entity import Layout


def run_kernel(init, step, output, p: np.ndarray, duration: float, tick: float, inputs: Layout,
               commands: Callable[[float, dict], dict] | None = None, outputs: Layout | None = None,
               keep_states: bool = False):
    """Simulate ``duration`` seconds: y(t_n) = output(t_n, x_n, u_n), x_{n+1} = step(t_n, tick, x_n, u_n).

    ``commands(t, y)`` returns input values by port name for tick t, given the
    outputs ``y`` (name -> array) computed at that tick from the state alone; ports
    it omits are 0. Returns (times, outputs [n x ny], states [n x nx] or None).
    """
    x = np.asarray(init(p), float).ravel()
    n = int(round(duration / tick))
    times = np.arange(n) * tick
    ys, xs = [], []
    zero_u = np.zeros(inputs.size)
    for t in times:
        y = np.asarray(output(t, x, zero_u, p), float).ravel()
        u = zero_u.copy()
        if commands is not None:
            named = outputs.view(y) if outputs is not None else {}
            for name, value in commands(t, named).items():
                u[inputs.slices[name]] = value
            y = np.asarray(output(t, x, u, p), float).ravel()
        ys.append(y)
        if keep_states:
            xs.append(x)
        x = np.asarray(step(t, tick, x, u, p), float).ravel()
    return times, np.array(ys), (np.array(xs) if keep_states else None)
