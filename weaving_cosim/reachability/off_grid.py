"""Off the grid is never silently safe: what a grid value function reports for a state outside its box.

Every query is classified per axis (``classify``), whatever the policy:

- ``IN_GRID``: inside the box.
- ``FAR``: beyond a face of a position axis (``FAR_AXES``: x_rel, y_rel): the cars are farther apart than
  the grid reaches.
- ``CLAMPED``: inside the position extent, beyond a face of another axis (psi_rel, Ux, Uy, v_H, r) by at
  most its trust margin: one node spacing, and for the heading no farther than |psi_rel| = pi/2
  (``HEADING_LIMIT``; beyond it the human drives across or against the robot's direction, which the
  game near the +-pi/2 faces says nothing about).
- ``UNVERIFIED``: beyond a trust margin.

The ``"conservative"`` policy (``conservative_values``) reads a clamped state as

    V(x) = V(clamp(x)) - sum_i L_i |x_i - clamp(x_i)|,

with L_i = max over the grid of |V(node + e_i) - V(node)| / h_i (``axis_slopes``): the exact Lipschitz
constant of the multilinear interpolant along axis i (its slope along i is a convex combination of those
node difference quotients), so the correction holds as long as V beyond the face is no steeper than it is
anywhere on the grid.  The gradient is that of the clamped point, so the HJI row still acts, but for
one axis (``clamped_gradient``): above V's top Ux face (``SPEED_AXIS``) its Ux entry is 0, the slope of
V(clamp(x)) there.  The game credits no speed beyond that face (its speed saturates at the box), and the
face's own slope asked the robot to speed up against the viability cap (``control.viability``): the QP ran
to its iteration limit at the face and the robot overshot it by 0.2-0.4 m/s, where the correction read V
0.4-0.7 m lower (issue 14, the chasing human).  Below the lowest Ux node (on grids from 1 m/s) the face's
slope stays: it is what tells a robot braking for a stopped car to keep braking.  A ``FAR`` state reads

    V(x) = V(clamp(x)) + d - sum_{i not position} L_i |x_i - clamp(x_i)|,   d = |(x_rel, y_rel) - clamp|,

the clamped value plus the separation the box leaves out: moving the human by d moves each of its future
positions by d (up to the robot's rotation terms), so V(x) <= V(clamp(x)) + d, the most the clamped state
allows.  It is an estimate, not a bound, but finite: a car closing in from beyond the box brings the HJI row
on before it enters (issue 14: with +inf there, the seventh session's aggressive humans re-entered the box at
V < -1 m a few steps after reading +inf, three of the acceptance sweep's collisions), while a car one lane
farther than the box (y_rel > 5 m, parallel) reads about 1.5 m, above eps.  An
``UNVERIFIED`` state gets the same finite number for the log, but the controllers do not trust it: they
apply the avoidance fallback for it (``control.inputs.unverified_avoidance``) and count it.  The ``"inf"``
policy (the paper's released code) reads every off-grid state as +inf, ``"clamp"`` as V(clamp(x)); both
keep the classification, so the run log and the summary still show what was not verified.

Cars stopped or crawling (v_H in [0, 1) m/s, below the 1 m/s face) lie within one node spacing of that face
on the shipped grids (spacing 2.75 m/s coarse, 1.375 m/s on the paper's grid): they are ``CLAMPED`` with
the correction L_vH (1 - v_H), which lowers V and brings the constraint on earlier.  The robot itself
brakes below the face as the constraint asks, down to a stop (``vehicles.low_speed``, MPC ux_min = 0): its
own Ux in [0, 1) is clamped the same way, the HJI row read at the face (``control.inputs.model_states``).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from .grid import Grid

IN_GRID, FAR, CLAMPED, UNVERIFIED = 0, 1, 2, 3
LABELS = ("in grid", "far", "clamped", "unverified")
"""Status code -> label (the run log's ``<id>_grid`` column)."""
FAR_AXES = ("x_rel", "y_rel")
HEADING_AXIS = "psi_rel"
SPEED_AXIS = "ux"
"""The robot's speed axis: above its top face the gradient reads 0 along it (``clamped_gradient``)."""
HEADING_LIMIT = math.pi / 2
POLICIES = ("conservative", "inf", "clamp")
"""Out-of-grid policies of ``ValueFunction`` (the first is the default)."""


def axis_slopes(values: np.ndarray, grid: Grid) -> np.ndarray:
    """L_i = max |V(node + e_i) - V(node)| / h_i over the grid, per axis (the interpolant's Lipschitz constant
    along axis i; periodic axes include the wrap-around pair)."""
    out = np.empty(grid.ndim)
    v = np.asarray(values, dtype=np.float64)
    for i in range(grid.ndim):
        d = np.diff(v, axis=i, append=np.take(v, [0], axis=i)) if grid.periodic[i] else np.diff(v, axis=i)
        out[i] = float(np.abs(d).max()) / grid.spacing[i]
    return out


def trust_margins(grid: Grid) -> np.ndarray:
    """How far beyond a face (either side) clamping is trusted, per axis: inf on the ``FAR_AXES`` and periodic
    axes (never clamped), one node spacing elsewhere, and for ``HEADING_AXIS`` at most up to |psi| = pi/2."""
    out = np.asarray(grid.spacing, dtype=float).copy()
    for i, name in enumerate(grid.names):
        if name in FAR_AXES or grid.periodic[i]:
            out[i] = math.inf
        elif name == HEADING_AXIS:
            out[i] = max(0.0, min(out[i], HEADING_LIMIT - max(-grid.lo[i], grid.hi[i])))
    return out


def position_axes(grid: Grid) -> np.ndarray:
    """(ndim,) bool: the grid's ``FAR_AXES``."""
    return np.array([n in FAR_AXES for n in grid.names], dtype=bool)


def classify(x: np.ndarray, grid: Grid, margins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(status (k,) int8, distance beyond the box per axis (k, ndim) >= 0) of states ``x`` (k, ndim): per axis
    beyond = max(lo - x, 0) + max(x - hi, 0) (0 on periodic axes), off the box where beyond > 1e-9 h (the
    interpolation kernel's own inside test); ``FAR`` if off a position axis, else ``UNVERIFIED`` if beyond a
    trust margin on some axis, else ``CLAMPED`` if off some axis, else ``IN_GRID``."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != grid.ndim:
        raise ValueError(f"states must have shape (k, {grid.ndim}), got {x.shape}")
    status, beyond = np.empty(x.shape[0], dtype=np.int8), np.empty(x.shape)
    _classify_kernel(x, *_box(grid), np.asarray(margins, dtype=float), status, beyond)
    return status, beyond


@functools.lru_cache(maxsize=64)
def _box(grid: Grid) -> tuple[np.ndarray, ...]:
    """(lo, hi, inside tolerance 1e-9 h, periodic, ``position_axes``) of ``grid`` for ``_classify_kernel``, once
    per grid (read-only: shared by every call)."""
    arrays = (np.asarray(grid.lo, dtype=float), np.asarray(grid.hi, dtype=float),
              1e-9 * np.asarray(grid.spacing, dtype=float), np.asarray(grid.periodic, dtype=np.bool_),
              position_axes(grid))
    for a in arrays:
        a.flags.writeable = False
    return arrays


@njit(cache=True)
def _classify_kernel(x, lo, hi, tol, periodic, far_axis, margins, status, beyond):
    for k in range(x.shape[0]):
        far, unverified, off_any = False, False, False
        for i in range(x.shape[1]):
            b = 0.0 if periodic[i] else max(lo[i] - x[k, i], 0.0) + max(x[k, i] - hi[i], 0.0)
            off = b > tol[i]
            beyond[k, i] = b if off else 0.0
            far |= off and far_axis[i]
            unverified |= off and b > margins[i]
            off_any |= off
        status[k] = FAR if far else UNVERIFIED if unverified else CLAMPED if off_any else IN_GRID


def conservative_values(clamped_value: np.ndarray, status: np.ndarray, beyond: np.ndarray, slopes: np.ndarray,
                        grid: Grid) -> np.ndarray:
    """V of the ``"conservative"`` policy from the clamped interpolation and ``classify``'s ``beyond``
    (module docstring)."""
    far_axis = position_axes(grid)
    value = clamped_value - beyond[:, ~far_axis] @ slopes[~far_axis]
    far = status == FAR
    value[far] += np.sqrt((beyond[far][:, far_axis] ** 2).sum(axis=1))
    return value


def clamped_gradient(gradient: np.ndarray, x: np.ndarray, grid: Grid) -> np.ndarray:
    """The gradient (k, ndim) at states ``x`` (k, ndim) from the clamped point's: 0 along ``SPEED_AXIS`` where
    x lies above the grid's top Ux face (module docstring)."""
    out = np.array(gradient, dtype=float, copy=True)
    if SPEED_AXIS in grid.names:
        i = grid.names.index(SPEED_AXIS)
        out[x[:, i] > grid.hi[i], i] = 0.0
    return out


def labels(status) -> list[str]:
    """Status codes -> ``LABELS``."""
    return [LABELS[int(s)] for s in np.asarray(status).reshape(-1)]


def usable(status) -> np.ndarray:
    """Whether V at these states may be used as is by the controllers (in the grid, clamped, or far: there
    V is finite only under the ``"conservative"`` policy)."""
    s = np.asarray(status)
    return (s == IN_GRID) | (s == CLAMPED) | (s == FAR)
