"""Mirror symmetry of the vehicle game and a conservative symmetrisation of a computed V.

The game is symmetric under (x, y, psi, Ux, Uy, v_H, r) -> (x, -y, -psi, Ux, -Uy, v_H, -r), so the exact V
is too.  A float32 solve breaks the symmetry slightly (near-ties of ENO2 and of the robot tables resolve
differently on the two sides and grow near the box faces).  ``symmetrised`` replaces V by
min(V, V o mirror): both are estimates of the same value, and the smaller one is the safe choice.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .value_function import ValueFunction

MIRROR_AXES = (1, 2, 4, 6)
"""y_rel, psi_rel, Uy, r change sign under the mirror."""


def mirror(values: np.ndarray, grid) -> np.ndarray:
    """V o mirror on a grid symmetric about 0 along ``MIRROR_AXES``."""
    if grid.ndim != 7:
        raise ValueError(f"mirror needs the 7-D vehicle grid, got {grid.ndim} axes")
    for i in MIRROR_AXES:
        if not np.isclose(grid.lo[i], -grid.hi[i]) or grid.periodic[i]:
            raise ValueError(f"grid axis {i} ({grid.names[i]}) spans [{grid.lo[i]}, {grid.hi[i]}], not symmetric about 0")
    index = tuple(slice(None, None, -1) if i in MIRROR_AXES else slice(None) for i in range(7))
    return values[index]


def asymmetry(vf: ValueFunction) -> dict:
    """max and mean |V - V o mirror| and the fraction of nodes where it exceeds 0.1."""
    d = np.abs(vf.values - mirror(vf.values, vf.grid))
    return {"max": float(d.max()), "mean": float(d.mean()), "fraction_above_0.1": float((d > 0.1).mean())}


def symmetrised(vf: ValueFunction) -> ValueFunction:
    """The same value function with V = min(V, V o mirror) (exactly symmetric, never more optimistic)."""
    values = np.minimum(vf.values, mirror(vf.values, vf.grid))
    return replace(vf, values=values, metadata={**vf.metadata, "symmetrised": True})
