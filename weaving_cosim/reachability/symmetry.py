"""Mirror symmetry of the vehicle games: solve on half the grid, unfold to the whole.

The 7-D game is symmetric under (x, y, psi, Ux, Uy, v_H, r) -> (x, -y, -psi, Ux, -Uy, v_H, -r), and the
8-D slew game (``slew_game``) also flips its steering angle, delta -> -delta; so the exact V is too.  On a
grid symmetric about 0 on those axes with a node at y = 0, the solver works on the half y >= 0
(``half_grid``) with the y = 0 face as a mirror plane (``mirror_reflection``; the ghosts below it are
mirrored nodes), which halves the work; ``unfold`` rebuilds the full array, exactly symmetric (on the
plane y = 0, which the mirror maps onto itself, the two mirror images agree up to rounding and the
smaller is kept).
"""

from __future__ import annotations

import numpy as np

from .grid import Grid
from .schemes import Reflection

MIRROR_AXES = (1, 2, 4, 6)
"""y_rel, psi_rel, Uy, r change sign under the mirror (and delta, axis 7, on the 8-D grid)."""
MIRROR = Reflection(axis=1, flip=(2, 4, 6))
"""The 7-D grid's mirror plane."""
GRID_DIMS = (7, 8)


def mirror_axes(ndim: int) -> tuple[int, ...]:
    """The axes that change sign under the mirror on the ``ndim``-D vehicle grid (7 or 8)."""
    if ndim not in GRID_DIMS:
        raise ValueError(f"the mirror needs the 7-D or 8-D vehicle grid, got {ndim} axes")
    return MIRROR_AXES + tuple(range(7, ndim))


def mirror_reflection(ndim: int) -> Reflection:
    """The solver's ``Reflection`` of the ``ndim``-D vehicle grid (``MIRROR`` for 7-D)."""
    return Reflection(axis=1, flip=mirror_axes(ndim)[1:])


def _check(grid: Grid) -> None:
    for i in mirror_axes(grid.ndim):
        if not np.isclose(grid.lo[i], -grid.hi[i]) or grid.periodic[i]:
            raise ValueError(f"grid axis {i} ({grid.names[i]}) spans [{grid.lo[i]}, {grid.hi[i]}], not symmetric about 0")


def _flipped(ndim: int, y=slice(None)) -> tuple:
    """Index reversing the mirror axes other than y_rel, with ``y`` on the y axis."""
    axes = mirror_axes(ndim)
    return tuple(y if i == 1 else slice(None, None, -1) if i in axes else slice(None) for i in range(ndim))


def mirror(values: np.ndarray, grid: Grid) -> np.ndarray:
    """V o mirror on a grid symmetric about 0 along the mirror axes."""
    _check(grid)
    return values[_flipped(grid.ndim, slice(None, None, -1))]


def asymmetry(values: np.ndarray, grid: Grid) -> dict:
    """max and mean |V - V o mirror| and the fraction of nodes where it exceeds 0.1."""
    d = np.abs(values - mirror(values, grid))
    return {"max": float(d.max()), "mean": float(d.mean()), "fraction_above_0.1": float((d > 0.1).mean())}


def foldable(grid: Grid) -> bool:
    """Whether ``grid`` is symmetric on the mirror axes with a node row at y = 0 (odd number of y nodes)."""
    try:
        _check(grid)
    except ValueError:
        return False
    return grid.shape[1] % 2 == 1


def half_grid(grid: Grid) -> Grid:
    """The y >= 0 half of a ``foldable`` grid (same spacing)."""
    if not foldable(grid):
        raise ValueError(f"grid {grid.shape} over {list(zip(grid.lo, grid.hi))} cannot be folded: the mirror axes "
                         f"{mirror_axes(grid.ndim)} must be symmetric about 0 and y needs an odd number of nodes")
    lo, shape = list(grid.lo), list(grid.shape)
    lo[1], shape[1] = 0.0, (grid.shape[1] + 1) // 2
    return Grid(tuple(lo), grid.hi, tuple(shape), grid.periodic, grid.names)


def unfold(half: np.ndarray, grid: Grid) -> np.ndarray:
    """The full grid's V from its y >= 0 half: V(y < 0) = V o mirror."""
    expected = half_grid(grid).shape
    if half.shape != expected:
        raise ValueError(f"half-grid values have shape {half.shape}, expected {expected} for grid {grid.shape}")
    plane = half[:, :1]
    plane = np.minimum(plane, plane[_flipped(grid.ndim)])  # y = 0 maps onto itself: equal up to rounding
    below = half[_flipped(grid.ndim, slice(None, 0, -1))]
    return np.ascontiguousarray(np.concatenate([below, plane, half[:, 1:]], axis=1))
