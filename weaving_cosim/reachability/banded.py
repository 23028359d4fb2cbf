"""A value function over speed bands (``bands``), behind the ``ValueFunctionLike`` protocol.

Each query row (a pair's relative state) is answered by one band's ``ValueFunction``.  Band choice, with
depth_b(Ux, v_H) = min(Ux - a_b, b_b - Ux, v_H - c_b, d_b - v_H) for a box Ux in [a_b, b_b], v_H in
[c_b, d_b] (> 0: the band holds both speeds):

- without memory (``select_bands``): the diagonal band (Ux and v_H over one interval) of largest depth (the
  lower band on a tie); a cross box (``bands.band_set``'s ``cross``) only where no diagonal band holds the
  pair, so that a set with cross boxes answers every pair a diagonal band holds as the set without them;
- with memory per pair (``BandSwitch``, hysteresis): a pair keeps its band while its depth there is at
  least ``edge`` [m/s], or while the memoryless choice is no deeper; otherwise it moves to that choice.  With
  bands overlapping by w > 2 edge, a pair crossing up from band b leaves it at hi_b - edge and comes back
  only below lo_{b+1} + edge: a dead zone of w - 2 edge m/s, so a speed hovering at an edge cannot
  chatter.  A new pair starts with the memoryless choice.

A pair that no band or box holds (|Ux - v_H| larger than every overlap and box allows, or a speed beyond the
set) gets the one of largest (negative) depth, and its ``off_grid`` policy flags it (clamped within one
node spacing, else unverified): never silently safe.  ``BandedValueFunction.evaluate(x)`` is memoryless;
``tracked()`` gives a view with its own ``BandSwitch`` whose rows are keyed by index (the controllers pass
the same humans in the same order every step) or by explicit ``keys``.  A row keyed to another pair's
memory is still answered by a band that holds its speeds at depth >= ``edge`` (else it moves to the
deepest): a wrong key weakens the hysteresis, never the band's validity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import off_grid
from .bands import UX_AXIS, VH_AXIS
from .value_function import ValueFunction, ValueQuery


def band_depths(ux, vh, speeds: np.ndarray, human_speeds: np.ndarray | None = None) -> np.ndarray:
    """depth_b (k, n_bands) of the module doc for speeds ``ux``, ``vh`` (k,), the bands' Ux intervals ``speeds``
    (n_bands, 2) and v_H intervals ``human_speeds`` (None: the same)."""
    ux, vh = np.asarray(ux, dtype=float)[:, None], np.asarray(vh, dtype=float)[:, None]
    hs = speeds if human_speeds is None else human_speeds
    return np.minimum.reduce([ux - speeds[None, :, 0], speeds[None, :, 1] - ux, vh - hs[None, :, 0], hs[None, :, 1] - vh])


def deepest(depth: np.ndarray, n_diagonal: int | None = None) -> np.ndarray:
    """The memoryless choice per row of ``depth`` (k, n_bands): the deepest of the first ``n_diagonal`` bands
    (None: all), and where none of them holds the row (depth <= 0) the deepest of all (first on a tie)."""
    if n_diagonal is None or n_diagonal >= depth.shape[1]:
        return np.argmax(depth, axis=1)
    best = np.argmax(depth[:, :n_diagonal], axis=1)
    miss = depth[np.arange(depth.shape[0]), best] <= 0
    best[miss] = np.argmax(depth[miss], axis=1)
    return best


def select_bands(ux, vh, speeds: np.ndarray, human_speeds: np.ndarray | None = None,
                 n_diagonal: int | None = None) -> np.ndarray:
    """Memoryless band index per row (module doc): ``deepest`` of ``band_depths``."""
    return deepest(band_depths(ux, vh, speeds, human_speeds), n_diagonal)


class BandSwitch:
    """Hysteresis memory: the band of each pair key (module doc)."""

    def __init__(self, speeds: np.ndarray, edge: float, human_speeds: np.ndarray | None = None,
                 n_diagonal: int | None = None) -> None:
        self.speeds = np.asarray(speeds, dtype=float)
        self.human_speeds = None if human_speeds is None else np.asarray(human_speeds, dtype=float)
        self.n_diagonal = n_diagonal
        self.edge = float(edge)
        self.current: dict = {}
        self.switches = 0
        """Band changes of known pairs so far."""

    def select(self, ux, vh, keys) -> np.ndarray:
        """Band index per row for pairs ``keys`` (one hashable per row); updates the memory."""
        depth = band_depths(ux, vh, self.speeds, self.human_speeds)
        best = deepest(depth, self.n_diagonal)
        out = best.copy()
        for i, key in enumerate(keys):
            b = self.current.get(key)
            if b is not None and (depth[i, b] >= self.edge or depth[i, best[i]] <= depth[i, b]):
                out[i] = b
            elif b is not None:
                self.switches += 1
            self.current[key] = int(out[i])
        return out

    def forget(self, keys=None) -> None:
        """Drop the memory of ``keys`` (None: of every pair)."""
        if keys is None:
            self.current.clear()
        for key in keys or ():
            self.current.pop(key, None)


@dataclass(frozen=True, eq=False)
class BandedValueFunction:
    """One ``ValueFunction`` per band (the diagonal bands sorted by speed, then any cross boxes; one game);
    ``evaluate(x (..., ndim)) -> ValueQuery``."""

    bands: tuple[ValueFunction, ...]
    edge: float = 0.5
    name: str = ""

    def __post_init__(self) -> None:
        if not self.bands:
            raise ValueError("a banded value function needs at least one band")
        first = self.bands[0]
        for vf in self.bands[1:]:
            if (vf.grid.ndim, vf.params, vf.human_limits, vf.steer_terms) != (
                    first.grid.ndim, first.params, first.human_limits, first.steer_terms):
                raise ValueError(f"banded value function {self.name!r}: bands solved for different games "
                                 f"({vf.source} against {first.source})")
        speeds = np.array([[vf.grid.lo[UX_AXIS], vf.grid.hi[UX_AXIS]] for vf in self.bands])
        vh = np.array([[vf.grid.lo[VH_AXIS], vf.grid.hi[VH_AXIS]] for vf in self.bands])
        diagonal = np.all(speeds == vh, axis=1)
        n_diagonal = int(np.argmin(diagonal)) if not diagonal.all() else len(diagonal)
        if n_diagonal == 0 or diagonal[n_diagonal:].any() or np.any(np.diff(speeds[:n_diagonal], axis=0) <= 0):
            raise ValueError(f"banded value function {self.name!r}: needs bands with equal Ux and v_H ranges, sorted "
                             f"upwards, then any cross boxes; got Ux {speeds.tolist()}, v_H {vh.tolist()}")
        object.__setattr__(self, "speeds", speeds)
        object.__setattr__(self, "human_speeds", vh)
        object.__setattr__(self, "n_diagonal", n_diagonal)

    @property
    def params(self):
        return self.bands[0].params

    @property
    def human_limits(self):
        return self.bands[0].human_limits

    @property
    def steer_terms(self) -> bool:
        return self.bands[0].steer_terms

    @property
    def ndim(self) -> int:
        return self.bands[0].grid.ndim

    @property
    def speed_range(self) -> tuple[float, float]:
        """Speeds [m/s] covered by some band (both Ux and v_H)."""
        return float(self.speeds[0, 0]), float(self.speeds[self.n_diagonal - 1, 1])

    @property
    def bounds(self) -> np.ndarray:
        """(ndim, 2) lo/hi of the union of the band boxes (``shield.support.grid_box``)."""
        lo = np.min([vf.grid.lo for vf in self.bands], axis=0)
        hi = np.max([vf.grid.hi for vf in self.bands], axis=0)
        return np.stack([lo, hi], axis=1)

    def with_out_of_grid(self, policy: str) -> "BandedValueFunction":
        return BandedValueFunction(tuple(vf.with_out_of_grid(policy) for vf in self.bands), self.edge, self.name)

    def tracked(self) -> "TrackedBands":
        """A view with hysteresis memory of its own (``BandSwitch``)."""
        return TrackedBands(self, BandSwitch(self.speeds, self.edge, self.human_speeds, self.n_diagonal))

    def evaluate(self, x, band=None) -> ValueQuery:
        """V, grad V and status at states ``x`` (..., ndim), each row from the band ``band`` gives it (an
        index per row; None: ``select_bands``)."""
        x = np.asarray(x, dtype=np.float64)
        n = self.ndim
        if x.ndim == 0 or x.shape[-1] != n:
            raise ValueError(f"states must have shape (..., {n}), got {x.shape}")
        lead = x.shape[:-1]
        flat = x.reshape(-1, n)
        if band is None:
            band = select_bands(flat[:, UX_AXIS], flat[:, VH_AXIS], self.speeds, self.human_speeds, self.n_diagonal)
        band = np.asarray(band).reshape(-1)
        value = np.empty(flat.shape[0])
        grad = np.empty((flat.shape[0], n))
        status = np.full(flat.shape[0], off_grid.IN_GRID, dtype=np.int8)
        for b in np.unique(band):
            rows = np.flatnonzero(band == b)
            q = self.bands[int(b)].evaluate(flat[rows])
            value[rows], grad[rows], status[rows] = q.value, q.gradient, q.status
        return ValueQuery(value.reshape(lead), grad.reshape(lead + (n,)), status.reshape(lead))

    def band_of(self, x) -> np.ndarray:
        """The memoryless band index of states ``x`` (..., ndim)."""
        x = np.asarray(x, dtype=np.float64)
        return select_bands(x[..., UX_AXIS].reshape(-1), x[..., VH_AXIS].reshape(-1), self.speeds, self.human_speeds,
                            self.n_diagonal).reshape(x.shape[:-1])


@dataclass(frozen=True, eq=False)
class TrackedBands:
    """``BandedValueFunction`` with per-pair hysteresis (``BandSwitch``): ``evaluate(x, keys=None)``, keys one
    hashable per row (None: the row index)."""

    banded: BandedValueFunction
    switch: BandSwitch

    params = property(lambda self: self.banded.params)
    human_limits = property(lambda self: self.banded.human_limits)
    steer_terms = property(lambda self: self.banded.steer_terms)
    ndim = property(lambda self: self.banded.ndim)
    bounds = property(lambda self: self.banded.bounds)

    def evaluate(self, x, keys=None) -> ValueQuery:
        x = np.asarray(x, dtype=np.float64)
        flat = x.reshape(-1, x.shape[-1]) if x.ndim else x
        if flat.ndim != 2 or flat.shape[-1] != self.banded.ndim:
            raise ValueError(f"states must have shape (..., {self.banded.ndim}), got {x.shape}")
        keys = range(flat.shape[0]) if keys is None else list(keys)
        if len(keys) != flat.shape[0]:
            raise ValueError(f"keys must name one pair per state row: {len(keys)} keys for {flat.shape[0]} rows")
        band = self.switch.select(flat[:, UX_AXIS], flat[:, VH_AXIS], keys)
        return self.banded.evaluate(x, band)
