"""Level-set solver for the backward HJI PDE with the avoid-tube post-processing.

In backward time tau = -t the value obeys dV/dtau = H(x, grad V) with V(0) = V0 (the terminal value), and
the backward reachable tube takes V(tau) = min(V(tau), V0) (Mitchell, Bayen & Tomlin 2005).  The exact tube
value is the minimum of V0 along a game trajectory, so min V0 <= V <= V0: each stage is clipped to that
interval (the lower clip keeps non-monotone schemes and outflow faces from inventing values below every
terminal value; it is inactive where the scheme behaves).  Semi-discrete
form with the Lax-Friedrichs numerical Hamiltonian (Crandall & Lions; Osher & Shu 1991):

    dV/dtau = H(x, (p- + p+) / 2) + sum_i alpha_i (p+_i - p-_i) / 2,

p-/p+ the one-sided derivatives of ``schemes`` (first order or ENO2) and alpha_i >= |dH/dp_i| the partial
bounds of the dynamics: per node (local LF) or their maximum over the grid (global LF).  Time: TVD
Runge-Kutta of order 1 (forward Euler) or 2 (Heun), dt = cfl / max_x sum_i alpha_i(x) / h_i.

Dynamics plug in as a ``Dynamics`` holding two compiled batch functions and their data:
``hamiltonian(x, p, aux, h_out)`` and ``partials(x, aux, alpha_out)``, x (m, n) node coordinates, p (m, n)
gradients, h_out (m,) and alpha_out (m, n) filled with H and the partial bounds (batches amortise the
call and array reference counting; the sweep passes ``BLOCK`` nodes at a time).  The fused sweep
(``sweep_kernel``) is specialised to those functions; numba does not cache kernels that take functions as
arguments, so a dynamics module compiles its own cached copy (``Dynamics.sweep``).

Convergence: every ``check_every`` seconds of tau the maximum change of V since the last check (over the
nodes at least ``ignore_boundary`` nodes from a non-periodic face) is compared with ``tol``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np
from numba import njit, prange

from .grid import Grid
from .schemes import BOUNDARIES, PERIODIC, Reflection, block_derivatives, stencil_tables

DISSIPATION = ("local", "global")


@dataclass(frozen=True)
class SolverSettings:
    """Numerics and stopping rule of ``solve``."""

    space_order: int = 2
    """1: first-order upwind differences; 2: ENO2."""
    time_order: int = 2
    """TVD Runge-Kutta order, 1 or 2."""
    dissipation: str = "local"
    """Lax-Friedrichs: ``"local"`` (per-node partial bounds) or ``"global"`` (their grid maximum)."""
    cfl: float = 0.8
    horizon: float = 5.0
    """Maximum backward time [s]."""
    tol: float | None = 1e-3
    """Converged when max |dV| over ``check_every`` seconds falls below this (None: run the horizon)."""
    check_every: float = 1.0
    """Time unit [s] of the convergence check."""
    ignore_boundary: int = 1
    """Nodes next to non-periodic faces ignored by the convergence check."""
    tube: bool = True
    """Avoid tube: V(tau) = min(V(tau), V0), and V >= min V0 (see the module doc)."""

    def __post_init__(self) -> None:
        if self.space_order not in (1, 2):
            raise ValueError(f"space_order must be 1 or 2, got {self.space_order!r}")
        if self.time_order not in (1, 2):
            raise ValueError(f"time_order must be 1 or 2, got {self.time_order!r}")
        if self.dissipation not in DISSIPATION:
            raise ValueError(f"dissipation must be one of {DISSIPATION}, got {self.dissipation!r}")
        if not 0 < self.cfl <= 1:
            raise ValueError(f"cfl must be in (0, 1], got {self.cfl!r}")
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"horizon must be a positive number of seconds, got {self.horizon!r}")
        if self.tol is not None and not self.tol > 0:
            raise ValueError(f"tol must be > 0 or None, got {self.tol!r}")
        if not self.check_every > 0:
            raise ValueError(f"check_every must be > 0 s, got {self.check_every!r}")
        if self.ignore_boundary < 0:
            raise ValueError(f"ignore_boundary must be >= 0, got {self.ignore_boundary!r}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Dynamics:
    """A game as the solver sees it: compiled batch ``hamiltonian(x, p, aux, out)`` and ``partials(x, aux, out)``."""

    name: str
    hamiltonian: Callable
    partials: Callable
    aux: tuple = ()
    description: dict = field(default_factory=dict)
    """JSON-serialisable parameters (go into cache files)."""
    sweep: Callable | None = None
    """``sweep_kernel`` compiled for these two functions (``@njit(cache=True, parallel=True, fastmath=True)``
    around ``sweep_kernel(v, base, out, c_base, c_new, dt, data, hamiltonian, partials, aux)``), so that
    numba caches it; None: a generic sweep compiled in every process."""


@dataclass(frozen=True)
class SolveResult:
    values: np.ndarray
    """V at tau = ``time``, float32 with the grid's shape."""
    time: float
    """Backward time reached [s]."""
    steps: int
    dt: float
    converged: bool
    history: list
    """(tau, max |dV| over the last check interval) at each convergence check."""
    wall_time: float
    sweep_time: float
    """Median wall time of one Hamiltonian sweep [s]."""

    def record(self) -> dict:
        return {"time": self.time, "steps": self.steps, "dt": self.dt, "converged": self.converged,
                "history": [list(map(float, h)) for h in self.history], "wall_time_s": self.wall_time,
                "sweep_time_s": self.sweep_time}


BLOCK = 512
"""Nodes per call of the dynamics' batch functions inside the sweep."""


@njit(inline="always")
def sweep_kernel(v, base, out, c_base, c_new, dt, data, ham, partials, aux):
    """out = c_base base + c_new (v + dt L(v)), then clipped to [v_floor, v0] if ``tube``; L the LF
    semi-discretisation; ``data`` the tuple ``solve`` prepares.  Inlined into a sweep compiled for one
    pair of dynamics functions (``Dynamics.sweep``), which numba can cache."""
    (v0, v_floor, shape, strides, spacing, lo, off, wts, flags, mirror_axis, flip_strides, order, alpha_global,
     use_global, tube) = data
    n = shape.shape[0]
    n_outer = shape[0] * shape[1] if n > 1 else shape[0]
    inner = v.shape[0] // n_outer
    first = 2 if n > 1 else 1
    for oo in prange(n_outer):
        o = np.int64(oo)
        idx = np.zeros(n, dtype=np.int64)
        xs = np.empty((BLOCK, n))
        ps = np.empty((BLOCK, n))
        jumps = np.empty((BLOCK, n))
        hs = np.empty(BLOCK)
        alphas = np.empty((BLOCK, n))
        if n > 1:
            idx[0] = o // shape[1]
            idx[1] = o % shape[1]
        else:
            idx[0] = o
        for start in range(0, inner, BLOCK):
            m = min(BLOCK, inner - start)
            block_derivatives(v, o * inner + start, m, start > 0, idx, first, shape, strides, spacing, lo, off, wts,
                              flags, mirror_axis, flip_strides, order, xs, ps, jumps)
            ham(xs[:m], ps[:m], aux, hs[:m])
            if not use_global:
                partials(xs[:m], aux, alphas[:m])
            for b in range(m):
                k = o * inner + start + b
                h = hs[b]
                for d in range(n):
                    h += (alpha_global[d] if use_global else alphas[b, d]) * jumps[b, d]
                val = c_new * (v[k] + dt * h)
                if c_base != 0.0:
                    val += c_base * base[k]
                if tube:
                    val = min(max(val, v_floor), v0[k])
                out[k] = val


@njit(parallel=True, fastmath=True)
def _generic_sweep(v, base, out, c_base, c_new, dt, data, ham, partials, aux):
    """``sweep_kernel`` for dynamics without their own compiled sweep (compiled in every process)."""
    sweep_kernel(v, base, out, c_base, c_new, dt, data, ham, partials, aux)


def _alpha_max(grid: Grid, dynamics: Dynamics) -> tuple[np.ndarray, float]:
    """(max_x alpha_d(x) per axis, max_x sum_d alpha_d(x) / h_d), one outer slab of nodes at a time."""
    axes = [grid.axis(0)[:1]] + [grid.axis(i) for i in range(1, grid.ndim)]
    rest = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, grid.ndim)
    amax, rate = np.zeros(grid.ndim), 0.0
    alphas = np.empty_like(rest)
    for x0 in grid.axis(0):
        rest[:, 0] = x0
        dynamics.partials(rest, dynamics.aux, alphas)
        amax = np.maximum(amax, alphas.max(axis=0))
        rate = max(rate, float((alphas / grid.spacing).sum(axis=1).max()))
    return amax, rate


@njit(cache=True, parallel=True)
def _max_change(a, b, shape, margin_lo, margin_hi):
    """max |a - b| over nodes at least ``margin_lo[d]`` / ``margin_hi[d]`` nodes from the lower / upper face
    of axis d."""
    n = shape.shape[0]
    size = a.shape[0]
    n_outer = shape[0]
    inner = size // n_outer
    best = np.zeros(n_outer)
    for oo in prange(n_outer):
        o = np.int64(oo)
        if o < margin_lo[0] or o >= shape[0] - margin_hi[0]:
            continue
        for j in range(inner):
            rem = j
            ok = True
            for d in range(n - 1, 0, -1):
                i = rem % shape[d]
                rem //= shape[d]
                if i < margin_lo[d] or i >= shape[d] - margin_hi[d]:
                    ok = False
            if ok:
                k = o * inner + j
                best[o] = max(best[o], abs(np.float64(a[k]) - np.float64(b[k])))
    return best.max()


def boundary_codes(grid: Grid, boundary) -> np.ndarray:
    """Per-axis boundary codes: periodic axes are periodic; others take ``boundary`` (a name or a sequence)."""
    names = [boundary] * grid.ndim if isinstance(boundary, str) else list(boundary)
    if len(names) != grid.ndim:
        raise ValueError(f"boundary needs one entry per grid axis ({grid.ndim}), got {len(names)}")
    codes = []
    for i, name in enumerate(names):
        if name not in BOUNDARIES or name == "periodic":
            raise ValueError(f"boundary[{i}] must be 'extrapolate' or 'neumann', got {name!r}")
        codes.append(PERIODIC if grid.periodic[i] else BOUNDARIES[name])
    return np.asarray(codes, dtype=np.int64)


def _checked_inputs(grid, v0, settings, boundary, reflection):
    """(v0 as an array, boundary codes) after checking the inputs of ``solve``."""
    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a Grid, got {type(grid).__name__}")
    if not isinstance(settings, SolverSettings):
        raise ValueError(f"settings must be a SolverSettings, got {type(settings).__name__}")
    v0 = np.asarray(v0)
    if v0.shape != grid.shape:
        raise ValueError(f"terminal value has shape {v0.shape} but the grid has shape {grid.shape}")
    if not np.isfinite(v0).all():
        raise ValueError("terminal value must be finite (found NaN or inf)")
    if grid.ndim > 1 and min(grid.shape) < 3 and settings.space_order == 2:
        raise ValueError(f"ENO2 needs at least 3 nodes per axis, grid shape is {grid.shape}")
    bc = boundary_codes(grid, boundary)
    if reflection is not None:
        if not isinstance(reflection, Reflection):
            raise ValueError(f"reflection must be a Reflection, got {type(reflection).__name__}")
        reflection.check(grid)
    return v0, bc


def _margins(grid, settings, reflection):
    """Nodes left out of the convergence check at the low and high face of each axis."""
    margin_hi = np.array([0 if p else settings.ignore_boundary for p in grid.periodic], dtype=np.int64)
    margin_lo = margin_hi.copy()
    if reflection is not None:
        margin_lo[reflection.axis] = 0  # the mirror plane is inside the problem
    if np.any(np.asarray(grid.shape, dtype=np.int64) <= margin_lo + margin_hi):
        raise ValueError(f"ignore_boundary={settings.ignore_boundary} leaves no interior nodes on grid {grid.shape}")
    return margin_lo, margin_hi


def solve(grid: Grid, dynamics: Dynamics, v0, settings: SolverSettings = SolverSettings(),
          boundary="extrapolate", reflection: Reflection | None = None, progress: bool = False,
          callback: Callable[[float, np.ndarray], Any] | None = None) -> SolveResult:
    """Solve dV/dtau = H(x, grad V) from V0 to convergence or ``settings.horizon`` (see the module doc).

    ``reflection``: the grid is the half of a mirror-symmetric problem and the lower face of
    ``reflection.axis`` is the mirror plane (``schemes.Reflection``; the dynamics must be symmetric)."""
    v0, bc = _checked_inputs(grid, v0, settings, boundary, reflection)
    shape = np.asarray(grid.shape, dtype=np.int64)
    spacing, lo, strides = grid.spacing, np.asarray(grid.lo), grid.strides
    alpha_global, rate = _alpha_max(grid, dynamics)
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"{dynamics.name}: partial bounds give a non-positive or non-finite CFL rate {rate!r}")
    dt = settings.cfl / rate
    n_steps = int(math.ceil(settings.horizon / dt - 1e-9))
    dt = settings.horizon / n_steps
    margin_lo, margin_hi = _margins(grid, settings, reflection)

    v_terminal = np.ascontiguousarray(v0, dtype=np.float32).reshape(-1)
    v = v_terminal.copy()
    stage = np.empty_like(v)
    snapshot = v.copy()
    use_global = settings.dissipation == "global"
    mirror_axis = -1 if reflection is None else reflection.axis
    flip_strides = np.zeros(grid.ndim, dtype=np.int64) if reflection is None else reflection.flip_strides(grid)
    off, wts, flags = (t.reshape(-1) for t in stencil_tables(grid.shape, strides, bc, mirror_axis))
    data = (v_terminal, float(v_terminal.min()), shape, strides, spacing, lo, off, wts, flags, mirror_axis,
            flip_strides, settings.space_order, alpha_global, use_global, settings.tube)
    if dynamics.sweep is not None:
        def sweep(a, b, out, c_base, c_new):
            dynamics.sweep(a, b, out, c_base, c_new, dt, data, dynamics.aux)
    else:
        def sweep(a, b, out, c_base, c_new):
            _generic_sweep(a, b, out, c_base, c_new, dt, data, dynamics.hamiltonian, dynamics.partials, dynamics.aux)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=round(settings.horizon, 6), unit="s", desc=f"HJI {dynamics.name} {grid.shape}",
                   bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}{postfix}]", mininterval=1.0)
    history, sweeps = [], []
    tau, steps, converged = 0.0, 0, False
    next_check = settings.check_every
    start = time.perf_counter()
    try:
        while steps < n_steps:
            t0 = time.perf_counter()
            sweep(v, v, stage, 0.0, 1.0)
            if settings.time_order == 1:
                v, stage = stage, v
                sweeps.append(time.perf_counter() - t0)
            else:
                t1 = time.perf_counter()
                sweep(stage, v, v, 0.5, 0.5)
                sweeps += [t1 - t0, time.perf_counter() - t1]
            steps += 1
            tau = steps * dt
            if bar is not None:
                bar.n = round(min(tau, settings.horizon), 6)
                bar.refresh()
            if tau >= next_check - 1e-9 or steps == n_steps:
                change = float(_max_change(v, snapshot, shape, margin_lo, margin_hi))
                history.append((tau, change))
                snapshot[:] = v
                next_check = tau + settings.check_every
                if callback is not None:
                    callback(tau, v.reshape(grid.shape))
                if bar is not None:
                    bar.set_postfix_str(f"max|dV|={change:.2e}")
                if settings.tol is not None and change < settings.tol and tau >= settings.check_every - 1e-9:
                    converged = True
                    break
    finally:
        if bar is not None:
            bar.close()
    if not np.isfinite(v).all():
        raise FloatingPointError(f"{dynamics.name}: the solve produced NaN or inf (dt = {dt:g} s)")
    return SolveResult(values=v.reshape(grid.shape).copy(), time=tau, steps=steps, dt=dt, converged=converged,
                       history=history, wall_time=time.perf_counter() - start,
                       sweep_time=float(np.median(sweeps)) if sweeps else 0.0)
