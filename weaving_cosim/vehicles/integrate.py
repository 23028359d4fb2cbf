"""Fixed-step classical Runge-Kutta (RK4) for any model ``f(state, *args) -> d(state)/dt``."""

from __future__ import annotations

from typing import Callable

import numpy as np


def rk4(f: Callable[..., np.ndarray], state, dt: float, *args, substeps: int = 1) -> np.ndarray:
    """Advance ``state`` by ``dt`` [s] in ``substeps`` RK4 steps, inputs ``args`` held constant (ZOH).

    x_{k+1} = x_k + h/6 (k1 + 2 k2 + 2 k3 + k4), h = dt / substeps.
    """
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"rk4: dt must be a finite positive time step in s, got {dt!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"rk4: substeps must be a positive integer, got {substeps!r}")
    x = np.asarray(state, dtype=float)
    h = dt / substeps
    for _ in range(int(substeps)):
        k1 = f(x, *args)
        k2 = f(x + 0.5 * h * k1, *args)
        k3 = f(x + 0.5 * h * k2, *args)
        k4 = f(x + h * k3, *args)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def simulate(f: Callable[..., np.ndarray], state, dt: float, steps: int, *args, substeps: int = 1) -> np.ndarray:
    """Trajectory of ``steps`` RK4 steps of length ``dt``: array (steps + 1, ...) starting at ``state``."""
    out = [np.asarray(state, dtype=float)]
    for _ in range(int(steps)):
        out.append(rk4(f, out[-1], dt, *args, substeps=substeps))
    return np.stack(out)
