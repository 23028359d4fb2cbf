"""Cartesian grid for level-set computations.

A non-periodic axis of n nodes spans [lo, hi] inclusive (spacing (hi - lo) / (n - 1)); a periodic axis
spans [lo, hi) (spacing (hi - lo) / n, node n would coincide with node 0).  Arrays on the grid are
C-ordered with the grid's ``shape``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grid:
    """Per-axis bounds, sizes and periodic flags; ``names`` label the axes (used in files and plots)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    shape: tuple[int, ...]
    periodic: tuple[bool, ...] = ()
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.shape)
        if n == 0:
            raise ValueError("Grid.shape must name at least one axis")
        periodic = self.periodic if self.periodic else (False,) * n
        names = self.names if self.names else tuple(f"x{i}" for i in range(n))
        for field, value in (("lo", self.lo), ("hi", self.hi), ("periodic", periodic), ("names", names)):
            if len(value) != n:
                raise ValueError(f"Grid.{field} has {len(value)} entries but shape {tuple(self.shape)} has {n} axes")
        try:
            lo = tuple(float(v) for v in self.lo)
            hi = tuple(float(v) for v in self.hi)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Grid.lo and Grid.hi must be numbers, got {self.lo!r}, {self.hi!r}") from exc
        shape = tuple(int(s) for s in self.shape)
        for i in range(n):
            if not (math.isfinite(lo[i]) and math.isfinite(hi[i])):
                raise ValueError(f"Grid axis {i} ({names[i]}) bounds must be finite, got [{lo[i]}, {hi[i]}]")
            if not hi[i] > lo[i]:
                raise ValueError(f"Grid axis {i} ({names[i]}) needs hi > lo, got [{lo[i]}, {hi[i]}]")
            if shape[i] != self.shape[i] or shape[i] < 2:
                raise ValueError(f"Grid axis {i} ({names[i]}) needs an integer size >= 2, got {self.shape[i]!r}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "periodic", tuple(bool(p) for p in periodic))
        object.__setattr__(self, "names", tuple(str(s) for s in names))

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def spacing(self) -> np.ndarray:
        """Node spacing per axis."""
        return np.array([(h - l) / (n if p else n - 1)
                         for l, h, n, p in zip(self.lo, self.hi, self.shape, self.periodic)])

    @property
    def strides(self) -> np.ndarray:
        """Flat-index stride per axis (C order), int64."""
        return np.array([int(np.prod(self.shape[i + 1:], dtype=np.int64)) for i in range(self.ndim)], dtype=np.int64)

    def axis(self, i: int) -> np.ndarray:
        """Node coordinates of axis ``i``."""
        if not 0 <= i < self.ndim:
            raise ValueError(f"axis must be in [0, {self.ndim}), got {i}")
        return self.lo[i] + self.spacing[i] * np.arange(self.shape[i])

    def states(self, dtype=np.float64) -> np.ndarray:
        """All node coordinates, shape ``shape + (ndim,)`` (memory: ndim x size values)."""
        return np.stack(np.meshgrid(*(self.axis(i).astype(dtype) for i in range(self.ndim)), indexing="ij"), -1)

    def fractional_index(self, x) -> np.ndarray:
        """(x - lo) / spacing per axis for points ``x`` (..., ndim); periodic axes wrapped into [0, n)."""
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (self.ndim,):
            raise ValueError(f"points must have shape (..., {self.ndim}), got {x.shape}")
        s = (x - np.asarray(self.lo)) / self.spacing
        per = np.asarray(self.periodic)
        return np.where(per, np.mod(s, np.asarray(self.shape)), s)

    def nearest_index(self, x) -> tuple[np.ndarray, ...]:
        """Index tuple of the nearest node to each point (clamped into the grid)."""
        s = np.rint(self.fractional_index(x)).astype(np.int64)
        shape = np.asarray(self.shape)
        s = np.where(np.asarray(self.periodic), np.mod(s, shape), np.clip(s, 0, shape - 1))
        return tuple(s[..., i] for i in range(self.ndim))

    def contains(self, x) -> np.ndarray:
        """Whether points (..., ndim) lie inside the grid's box (periodic axes always do)."""
        s = self.fractional_index(x)
        inside = (s >= -1e-9) & (s <= np.asarray(self.shape) - 1 + 1e-9)
        return np.all(inside | np.asarray(self.periodic), axis=-1)

    def to_dict(self) -> dict:
        return {"lo": list(self.lo), "hi": list(self.hi), "shape": list(self.shape),
                "periodic": list(self.periodic), "names": list(self.names)}

    @classmethod
    def from_dict(cls, d: dict) -> "Grid":
        try:
            return cls(tuple(d["lo"]), tuple(d["hi"]), tuple(d["shape"]), tuple(d["periodic"]), tuple(d["names"]))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"grid description needs lo, hi, shape, periodic, names; got {d!r}") from exc
