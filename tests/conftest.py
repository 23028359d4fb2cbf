"""Shared fixtures: the solver-built coarse value function and its measured interpolation error.

The coarse preset (``reachability.build.PRESETS["coarse"]``, about 40 s on 2 cores) is built once per code
version: ``build_value_function`` names its file by a hash of every input including the code that
determines V, so the file in the cache folder (``WEAVING_COSIM_TEST_CACHE``, default the repository's
``hji_cache/``) is reused until that code changes, and rebuilt (not trusted) after.
"""

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from weaving_cosim.reachability import ValueFunction, VehicleGame, build_value_function, terminal_value

CACHE = Path(os.environ.get("WEAVING_COSIM_TEST_CACHE", Path(__file__).resolve().parent.parent / "hji_cache"))


@pytest.fixture(scope="session")
def coarse():
    """(path, ValueFunction) of the coarse preset, solved by the real solver (cached per code hash)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    path = build_value_function("coarse", cache_dir=CACHE, progress=False)
    return path, ValueFunction.load(path)


@dataclass(frozen=True)
class InterpolationError:
    """How far multilinear interpolation on the grid misreads the terminal value V0 (the exact box signed
    distance) near its zero level, |V0| < 1 m, over headings |psi_rel| <= 0.5 rad (the runs' range)."""

    over: float
    """max (interpolated - exact) [m]: a state at distance 0 can read up to this."""
    under: float
    """max (exact - interpolated) [m]: a state at distance d reads no less than d - under."""


@pytest.fixture(scope="session")
def coarse_interpolation_error(coarse):
    """Measured at 100,000 uniform random states of the box (|psi_rel| <= 0.5): V0 is known in closed form,
    so the interpolant of its grid values can be compared with it.  Where the tube is active (V = V0,
    which includes the collision set) this is V's own interpolation error."""
    _, vf = coarse
    grid = vf.grid
    v0 = ValueFunction(grid, VehicleGame().terminal_value(grid), params=None, human_limits=None)
    lo, hi = np.array(grid.lo), np.array(grid.hi)
    lo[2], hi[2] = -0.5, 0.5
    x = lo + (hi - lo) * np.random.default_rng(0).random((100_000, 7))
    exact = terminal_value(x)
    err = (v0.value(x) - exact)[np.abs(exact) < 1.0]
    return InterpolationError(over=float(max(err.max(), 0.0)), under=float(max(-err.min(), 0.0)))
