"""Cached value function for online use: V(x) and grad V(x) by multilinear interpolation (kernels in
``interpolation``; its ``"conservative"`` mode lowers V by the chord's estimated overstatement, and for the
vehicle games caps it at the terminal value V0).

The gradient is taken from the grid: central differences of V at the nodes (one-sided at non-periodic
faces), computed at the query cell's corners on the fly (no gradient table: loading the paper grid's V is
a read, not a 300 MB computation) and interpolated multilinearly like V itself, so it is continuous and
agrees with the slope of the interpolated V to the grid's resolution.  Outside the grid box the policy
(``off_grid``) is ``"conservative"`` (the default: beyond the position extent the clamped value plus the
separation left out, else the clamped value less a Lipschitz correction, and states beyond a trust margin
flagged unverified), ``"inf"`` (V = +inf, gradient 0: no constraint) or ``"clamp"`` (the query moved to the
nearest point of the box); ``status`` classifies every query whatever the policy.  Periodic axes wrap.  Any
number of axes: the 7-D vehicle game's V and the 8-D slew game's (``slew_game``, gradient entry 7 = dV/d delta)
alike.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Protocol, runtime_checkable
from pathlib import Path

import numpy as np

from ..vehicles.low_speed import LowSpeedSettings
from ..vehicles.params import X1, X1_HUMAN, HumanLimits, VehicleParams
from .cache_file import read_value_file
from . import off_grid
from .interpolation import (INTERPOLATIONS, interp_kernel, overstatement_kernel, terminal_cap_kernel,
                            terminal_nodes_kernel, terminal_residual_kernel)
from .grid import Grid

OUT_OF_GRID = off_grid.POLICIES
TUBE_AXES = ("x_rel", "y_rel", "psi_rel")
"""The leading axes of a vehicle game's grid: V0 is the box distance at (x_rel, y_rel, psi_rel)."""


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


@dataclass(frozen=True, eq=False)
class ValueFunction:
    """V on a grid with the model it was solved for; ``evaluate(x (..., ndim)) -> ValueQuery``.

    ``params``, ``human_limits`` and ``steer_terms`` describe the vehicle game (None for other dynamics),
    so a controller can linearise the same model the value function was computed with.

    ``interpolation``: ``"multilinear"`` (the default) or ``"conservative"``: the multilinear V less the
    chord's estimated overstatement (``interpolation.overstatement_kernel``), and for a vehicle game (``params``
    given, axes x_rel, y_rel, psi_rel first) no more than the exact terminal value V0(x) (the box distance:
    V <= V0 holds for the tube at every state, so V0 bounds the interpolant where the tube is active).  The
    gradient is the multilinear one in both modes: the HJI rows are the same, the conservative V only brings
    them on (V <= eps) earlier.  ``"residual"`` (vehicle games only): the exact V0 plus the multilinear
    interpolant of V - V0 (``interpolation.terminal_residual_kernel``), so V <= V0 at every state with a
    continuous gradient that carries V0's exact slope.
    """

    grid: Grid
    values: np.ndarray
    params: VehicleParams | None = X1
    human_limits: HumanLimits | None = X1_HUMAN
    steer_terms: bool = False
    out_of_grid: str = "conservative"
    metadata: dict = field(default_factory=dict, compare=False)
    source: Path | None = None
    interpolation: str = "multilinear"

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
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "_geometry", (np.asarray(self.grid.shape, dtype=np.int64),
                                               np.asarray(self.grid.lo, dtype=np.float64), self.grid.spacing,
                                               np.asarray(self.grid.periodic), self.grid.strides))

    @classmethod
    def load(cls, path, out_of_grid: str = "conservative", *, ndim: int | None = None, grid: Grid | None = None,
             params: VehicleParams | None = None, human_limits: HumanLimits | None = None,
             steer_terms: bool | None = None, interpolation: str = "multilinear") -> "ValueFunction":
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
                   Path(path), interpolation)

    def with_out_of_grid(self, policy: str) -> "ValueFunction":
        """The same value function with another out-of-grid policy (shares the arrays)."""
        if policy not in OUT_OF_GRID:
            raise ValueError(f"out_of_grid must be one of {OUT_OF_GRID}, got {policy!r}")
        return self._with("out_of_grid", policy)

    def with_interpolation(self, mode: str) -> "ValueFunction":
        """The same value function with another ``interpolation`` mode (shares the arrays)."""
        if mode not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {mode!r}")
        return self._with("interpolation", mode)

    def _with(self, name: str, value) -> "ValueFunction":
        new = object.__new__(type(self))
        for key, item in self.__dict__.items():
            object.__setattr__(new, key, item)
        object.__setattr__(new, name, value)
        return new

    def evaluate(self, x) -> ValueQuery:
        """V and grad V at states ``x`` (..., ndim) by the ``interpolation`` mode (class doc)."""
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
        interp_kernel(self.values.reshape(-1), *self._geometry, flat, self.out_of_grid != "inf", out, inside)
        return self.query_from(flat, out, inside, lead)

    def query_from(self, flat: np.ndarray, out: np.ndarray, inside: np.ndarray,
                   lead: tuple | None = None) -> ValueQuery:
        """The ``ValueQuery`` of states ``flat`` (k, ndim) from ``interpolation.interp_kernel``'s ``out``
        (k, ndim + 1) and ``inside`` (k,): the ``interpolation`` mode, the out-of-grid classification and
        policy applied (``reachability.pairs`` fills them in its own compiled call)."""
        lead = flat.shape[:-1] if lead is None else lead
        n = self.grid.ndim
        if self.interpolation == "residual":
            out = self._residual(flat, out)
        value, grad = out[:, 0], out[:, 1:]
        if self.interpolation == "conservative":
            value = self._conservative(flat, value)
        if inside.all():
            status = np.full(flat.shape[0], off_grid.IN_GRID, dtype=np.int8)
        else:
            slopes, margins = self._off_grid_model()
            status, beyond = off_grid.classify(flat, self.grid, margins)
            if self.out_of_grid != "inf":
                grad = off_grid.clamped_gradient(grad, flat, self.grid)
            if self.out_of_grid == "conservative":
                value = off_grid.conservative_values(value, status, beyond, slopes, self.grid)
        return ValueQuery(value.reshape(lead), grad.reshape(lead + (n,)), status.reshape(lead))

    @property
    def low_speed(self) -> LowSpeedSettings | None:
        """The low-speed form the game played (``SlewGame.low_speed``, from the file's metadata), None if none;
        read on first use."""
        if "_low_speed" not in self.__dict__:
            spec = self.metadata.get("dynamics", {}).get("low_speed") if isinstance(self.metadata, dict) else None
            object.__setattr__(self, "_low_speed", LowSpeedSettings(**spec) if spec else None)
        return self.__dict__["_low_speed"]

    @property
    def geometry(self) -> tuple:
        """(shape, lo, spacing, periodic, strides) of the grid as the compiled interpolation
        (``interpolation.interp_kernel``) takes them."""
        return self._geometry

    def prepare(self) -> None:
        """Compute now what queries otherwise compute on first use (the off-grid model), e.g. once in a
        process that forks workers (``batch.forkserver``)."""
        self._off_grid_model()

    def _conservative(self, flat: np.ndarray, value: np.ndarray) -> np.ndarray:
        """The multilinear ``value`` less the estimated overstatement, then at most V0 (finite rows only: a
        +inf of the ``"inf"`` policy stays)."""
        excess = np.empty(flat.shape[0])
        overstatement_kernel(self.values.reshape(-1), *self._geometry, flat, excess)
        value = value - excess
        boxes = self._tube_boxes()
        if boxes is not None:
            terminal_cap_kernel(value, flat, *boxes)
        return value

    def _residual(self, flat: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``out`` (V, grad V of the multilinear interpolation) as the terminal residual's
        (``interpolation.terminal_residual_kernel``); ValueError for a value function that is not a vehicle
        game's."""
        boxes = self._tube_boxes()
        if boxes is None:
            raise ValueError(f"the 'residual' interpolation needs a vehicle game's value function (axes "
                             f"{TUBE_AXES} first and its vehicle parameters), got axes {self.grid.names}")
        if (self.metadata.get("solver") or {}).get("tube") is False:
            raise ValueError("the 'residual' interpolation needs V <= V0 at the nodes, which the value function"
                             + (f" {self.source}" if self.source else "") + " was not solved for (solver.tube false)")
        table = self.__dict__.get("_terminal_nodes")
        if table is None:
            shape, lo, spacing, periodic, _ = self._geometry
            shape, lo, spacing = shape[:3].copy(), lo[:3].copy(), np.ascontiguousarray(spacing[:3])
            table = (terminal_nodes_kernel(shape, lo, spacing, *boxes), shape, lo, spacing,
                     np.ascontiguousarray(periodic[:3]), np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64))
            object.__setattr__(self, "_terminal_nodes", table)
        out = out.copy()
        terminal_residual_kernel(*table, flat, *boxes, out)
        return out

    def _tube_boxes(self) -> tuple[float, float, float, float] | None:
        """(robot length, width, human length, width) of a vehicle game's terminal value V0 (the human's from
        the file's ``dynamics.human_size``, else the robot's), None for other dynamics."""
        if self.params is None or self.grid.names[:3] != TUBE_AXES:
            return None
        size = self.metadata.get("dynamics", {}).get("human_size") or (self.params.length, self.params.width)
        return (self.params.length, self.params.width, float(size[0]), float(size[1]))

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
