"""Cached value function for online use: V(x) and grad V(x) by multilinear interpolation.

The gradient is taken from the grid: central differences of V at the nodes (one-sided at non-periodic
faces), computed at the query cell's corners on the fly (no gradient table: loading the paper grid's V is
a read, not a 300 MB computation) and interpolated multilinearly like V itself, so it is continuous and
agrees with the slope of the interpolated V to the grid's resolution.  Outside the grid box the policy
(``off_grid``) is ``"conservative"`` (the default: +inf only beyond the position extent, else the clamped
value less a Lipschitz correction, and states beyond a trust margin flagged unverified), ``"inf"`` (V =
+inf, gradient 0: no constraint) or ``"clamp"`` (the query moved to the nearest point of the box);
``status`` classifies every query whatever the policy.  Periodic axes wrap.  Any number of axes: the 7-D
vehicle game's V and the 8-D slew game's (``slew_game``, gradient entry 7 = dV/d delta) alike.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Protocol, runtime_checkable
from pathlib import Path

import numpy as np
from numba import njit

from ..vehicles.params import X1, X1_HUMAN, HumanLimits, VehicleParams
from .cache_file import read_value_file
from . import off_grid
from .grid import Grid

OUT_OF_GRID = off_grid.POLICIES


@dataclass(frozen=True)
class ValueQuery:
    """V, grad V and where each query lay against the grid box."""

    value: np.ndarray
    """V (...)."""
    gradient: np.ndarray
    """grad V (..., ndim)."""
    status: np.ndarray
    """(...) int8 ``off_grid`` code: IN_GRID, FAR, CLAMPED or UNVERIFIED."""

    @property
    def in_grid(self) -> np.ndarray:
        """(...) bool: inside the grid box."""
        return np.asarray(self.status) == off_grid.IN_GRID


@runtime_checkable
class ValueFunctionLike(Protocol):
    """What the controllers need of a value function (``ValueFunction``, ``analytic.AnalyticValueFunction``):
    ``evaluate(x_rel (..., 7)) -> ValueQuery`` and the model it was solved with."""

    params: VehicleParams
    human_limits: HumanLimits | None
    steer_terms: bool

    def evaluate(self, x_rel) -> ValueQuery: ...


@njit(cache=True, inline="always")
def _slope(values, off, j, size, stride, h, periodic):
    """dV/dx along one axis at the node of flat index ``off`` (index ``j`` of ``size`` on that axis): central
    difference, one-sided on a non-periodic face (``numpy.gradient(edge_order=1)``'s float32 result)."""
    if periodic:
        up = off + stride if j + 1 < size else off - j * stride
        down = off - stride if j > 0 else off + (size - 1) * stride
        return np.float32(np.float32(values[up] - values[down]) / (2.0 * h))
    if j == 0:
        return np.float32(np.float32(values[off + stride] - values[off]) / h)
    if j == size - 1:
        return np.float32(np.float32(values[off] - values[off - stride]) / h)
    return np.float32(np.float32(values[off + stride] - values[off - stride]) / (2.0 * h))


@njit(cache=True)
def _interp_kernel(values, shape, lo, spacing, periodic, strides, x, clamp, out, inside):
    """V and grad V at each row of ``x``: the multilinear interpolant of V and of the nodal slopes
    (``_slope``, computed at the cell's 2^n corners on the fly, so no gradient table is stored)."""
    n = shape.shape[0]
    i0 = np.empty(n, dtype=np.int64)
    jc = np.empty(n, dtype=np.int64)
    frac = np.empty(n)
    for q in range(x.shape[0]):
        ok = True
        for d in range(n):
            s = (x[q, d] - lo[d]) / spacing[d]
            if periodic[d]:
                s = s - shape[d] * math.floor(s / shape[d])
                k = min(int(math.floor(s)), shape[d] - 1)
            else:
                if s < -1e-9 or s > shape[d] - 1 + 1e-9:
                    ok = False
                s = min(max(s, 0.0), shape[d] - 1.0)
                k = min(int(math.floor(s)), shape[d] - 2)
            i0[d] = k
            frac[d] = s - k
        inside[q] = ok
        if not ok and not clamp:
            out[q, 0] = math.inf
            for c in range(1, n + 1):
                out[q, c] = 0.0
            continue
        for c in range(n + 1):
            out[q, c] = 0.0
        for corner in range(1 << n):
            w = 1.0
            off = 0
            for d in range(n):
                j = i0[d] + ((corner >> d) & 1)
                if j == shape[d]:  # periodic wrap
                    j = 0
                jc[d] = j
                w *= frac[d] if (corner >> d) & 1 else 1.0 - frac[d]
                off += j * strides[d]
            if w != 0.0:
                out[q, 0] += w * values[off]
                for d in range(n):
                    out[q, d + 1] += w * _slope(values, off, jc[d], shape[d], strides[d], spacing[d], periodic[d])


@dataclass(frozen=True, eq=False)
class ValueFunction:
    """V on a grid with the model it was solved for; ``evaluate(x (..., ndim)) -> ValueQuery``.

    ``params``, ``human_limits`` and ``steer_terms`` describe the vehicle game (None for other dynamics),
    so a controller can linearise the same model the value function was computed with.
    """

    grid: Grid
    values: np.ndarray
    params: VehicleParams | None = X1
    human_limits: HumanLimits | None = X1_HUMAN
    steer_terms: bool = False
    out_of_grid: str = "conservative"
    metadata: dict = field(default_factory=dict, compare=False)
    source: Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.grid, Grid):
            raise ValueError(f"grid must be a Grid, got {type(self.grid).__name__}")
        values = np.asarray(self.values, dtype=np.float32)
        if values.shape != self.grid.shape:
            raise ValueError(f"values have shape {values.shape} but the grid has shape {self.grid.shape}")
        if not np.isfinite(values).all():
            raise ValueError("values must be finite (found NaN or inf)")
        if self.out_of_grid not in OUT_OF_GRID:
            raise ValueError(f"out_of_grid must be one of {OUT_OF_GRID}, got {self.out_of_grid!r}")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "_geometry", (np.asarray(self.grid.shape, dtype=np.int64),
                                               np.asarray(self.grid.lo, dtype=np.float64), self.grid.spacing,
                                               np.asarray(self.grid.periodic), self.grid.strides))

    @classmethod
    def load(cls, path, out_of_grid: str = "conservative", *, ndim: int | None = None, grid: Grid | None = None,
             params: VehicleParams | None = None, human_limits: HumanLimits | None = None,
             steer_terms: bool | None = None) -> "ValueFunction":
        """Read and verify a cache file (``verify_value_file``).  ``ndim`` (the state dimension the caller
        evaluates V at) and any of ``grid``, ``params``, ``human_limits``, ``steer_terms`` given must match
        the file, else ValueError naming the file and listing what differs."""
        values, meta, model = verify_value_file(path, ndim)
        diffs = []
        if grid is not None and grid != model.grid:
            diffs += _dict_diff("grid", model.grid.to_dict(), grid.to_dict())
        if params is not None:
            diffs += _dict_diff("params", asdict(model.params) if model.params else {}, asdict(params))
        if human_limits is not None:
            diffs += _dict_diff("human_limits", asdict(model.human_limits) if model.human_limits else {},
                                asdict(human_limits))
        if steer_terms is not None and bool(steer_terms) != model.steer_terms:
            diffs.append(f"steer_terms: file {model.steer_terms}, expected {bool(steer_terms)}")
        if diffs:
            raise ValueError(f"value-function file {path} does not match the requested model: " + "; ".join(diffs))
        return cls(model.grid, values, model.params, model.human_limits, model.steer_terms, out_of_grid, meta,
                   Path(path))

    def with_out_of_grid(self, policy: str) -> "ValueFunction":
        """The same value function with another out-of-grid policy (shares the arrays)."""
        if policy not in OUT_OF_GRID:
            raise ValueError(f"out_of_grid must be one of {OUT_OF_GRID}, got {policy!r}")
        new = object.__new__(type(self))
        for name, value in self.__dict__.items():
            object.__setattr__(new, name, value)
        object.__setattr__(new, "out_of_grid", policy)
        return new

    def evaluate(self, x) -> ValueQuery:
        """V and grad V at states ``x`` (..., ndim) by multilinear interpolation."""
        x = np.asarray(x, dtype=np.float64)
        n = self.grid.ndim
        if x.ndim == 0 or x.shape[-1] != n:
            raise ValueError(f"states must have shape (..., {n}), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("states must be finite (found NaN or inf)")
        lead = x.shape[:-1]
        flat = np.ascontiguousarray(x.reshape(-1, n))
        out = np.empty((flat.shape[0], n + 1))
        inside = np.empty(flat.shape[0], dtype=np.bool_)
        _interp_kernel(self.values.reshape(-1), *self._geometry, flat, self.out_of_grid != "inf", out, inside)
        value, grad = out[:, 0], out[:, 1:]
        if inside.all():
            status = np.full(flat.shape[0], off_grid.IN_GRID, dtype=np.int8)
        else:
            slopes, margins = self._off_grid_model()
            status, beyond = off_grid.classify(flat, self.grid, margins)
            if self.out_of_grid == "conservative":
                value = off_grid.conservative_values(value, grad, status, beyond, slopes)
        return ValueQuery(value.reshape(lead), grad.reshape(lead + (n,)), status.reshape(lead))

    def prepare(self) -> None:
        """Compute now what queries otherwise compute on first use (the off-grid model), e.g. once in a
        process that forks workers (``batch.forkserver``)."""
        self._off_grid_model()

    def _off_grid_model(self) -> tuple[np.ndarray, np.ndarray]:
        """(``off_grid.axis_slopes``, ``off_grid.trust_margins``), computed on first use."""
        model = self.__dict__.get("_off_grid")
        if model is None:
            model = (off_grid.axis_slopes(self.values, self.grid), off_grid.trust_margins(self.grid))
            object.__setattr__(self, "_off_grid", model)
        return model

    def value(self, x) -> np.ndarray:
        """V only (same interpolation as ``evaluate``)."""
        return self.evaluate(x).value


@dataclass(frozen=True)
class FileModel:
    """The grid and the vehicle game a value file says it was solved on (``params`` etc. None if none)."""

    grid: Grid
    params: VehicleParams | None
    human_limits: HumanLimits | None
    steer_terms: bool


def verify_value_file(path, ndim: int | None = None) -> tuple[np.ndarray, dict, FileModel]:
    """(values, meta, model) of a value file after every check ``ValueFunction.load`` makes: those of
    ``read_value_file`` (format, checksum, shape, finite values), a readable grid and model, and, if
    ``ndim`` is given, a grid of that dimension.  Every error is a ValueError naming the file."""
    values, meta = read_value_file(path)
    dyn = meta.get("dynamics", {})
    try:
        if not isinstance(dyn, dict):
            raise ValueError(f"'dynamics' must be a table, got {dyn!r}")
        model = FileModel(Grid.from_dict(meta["grid"]),
                          VehicleParams(**dyn["params"]) if dyn.get("params") else None,
                          HumanLimits(**dyn["human_limits"]) if dyn.get("human_limits") else None,
                          bool(dyn.get("steer_terms", False)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"value-function file {path}: unreadable grid or model in its metadata ({exc})") from None
    if ndim is not None and model.grid.ndim != ndim:
        raise ValueError(f"value-function file {path} holds a {model.grid.ndim}-D value function "
                         f"(axes {', '.join(model.grid.names)}), but a {ndim}-D one is needed here")
    return values, meta, model


def _dict_diff(prefix: str, have: dict, want: dict) -> list[str]:
    out = []
    for key in sorted(set(have) | set(want)):
        if have.get(key) != want.get(key):
            out.append(f"{prefix}.{key}: file {have.get(key)!r}, expected {want.get(key)!r}")
    return out
