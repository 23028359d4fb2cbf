"""A value function over speed bands (``bands``), behind the ``ValueFunctionLike`` protocol.

Each query row (a pair's relative state) is answered by one band's ``ValueFunction``.  Band choice, with
depth_b(Ux, v_H) = min(Ux - lo_b, hi_b - Ux, v_H - lo_b, hi_b - v_H) (> 0: the band holds both speeds):

- without memory (``select_bands``): the band of largest depth (the lower band on a tie);
- with memory per pair (``BandSwitch``, hysteresis): a pair keeps its band while its depth there is at
  least ``edge`` [m/s], or while no band is deeper; otherwise it moves to the band of largest depth.  With
  bands overlapping by w > 2 edge, a pair crossing up from band b leaves it at hi_b - edge and comes back
  only below lo_{b+1} + edge: a dead zone of w - 2 edge m/s, so a speed hovering at an edge cannot
  chatter.  A new pair starts with the memoryless choice.

A pair that no band holds (|Ux - v_H| larger than every overlap allows, or a speed beyond the set) gets
the band of largest (negative) depth, and that band's ``off_grid`` policy flags it (clamped within one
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


def band_depths(ux, vh, speeds: np.ndarray) -> np.ndarray:
    """depth_b (k, n_bands) of the module doc for speeds ``ux``, ``vh`` (k,) and band intervals (n_bands, 2)."""
    ux, vh = np.asarray(ux, dtype=float)[:, None], np.asarray(vh, dtype=float)[:, None]
    lo, hi = speeds[None, :, 0], speeds[None, :, 1]
    return np.minimum.reduce([ux - lo, hi - ux, vh - lo, hi - vh])


def select_bands(ux, vh, speeds: np.ndarray) -> np.ndarray:
    """Memoryless band index per row: the largest depth (first on a tie)."""
    return np.argmax(band_depths(ux, vh, speeds), axis=1)


class BandSwitch:
    """Hysteresis memory: the band of each pair key (module doc)."""

    def __init__(self, speeds: np.ndarray, edge: float) -> None:
        self.speeds = np.asarray(speeds, dtype=float)
        self.edge = float(edge)
        self.current: dict = {}
        self.switches = 0
        """Band changes of known pairs so far."""

    def select(self, ux, vh, keys) -> np.ndarray:
        """Band index per row for pairs ``keys`` (one hashable per row); updates the memory."""
        depth = band_depths(ux, vh, self.speeds)
        best = np.argmax(depth, axis=1)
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
    """One ``ValueFunction`` per band (sorted by speed, same game); ``evaluate(x (..., ndim)) -> ValueQuery``."""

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
        if not np.array_equal(speeds, vh) or np.any(np.diff(speeds, axis=0) <= 0):
            raise ValueError(f"banded value function {self.name!r}: each band needs equal Ux and v_H ranges, "
                             f"sorted upwards; got Ux {speeds.tolist()}, v_H {vh.tolist()}")
        object.__setattr__(self, "speeds", speeds)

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
        return float(self.speeds[0, 0]), float(self.speeds[-1, 1])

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
        return TrackedBands(self, BandSwitch(self.speeds, self.edge))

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
            band = select_bands(flat[:, UX_AXIS], flat[:, VH_AXIS], self.speeds)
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
        return select_bands(x[..., UX_AXIS].reshape(-1), x[..., VH_AXIS].reshape(-1), self.speeds).reshape(x.shape[:-1])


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
