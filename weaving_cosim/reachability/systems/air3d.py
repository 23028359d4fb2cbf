"""The classic 3-D "air3d" pursuit-evasion game (Mitchell, Bayen & Tomlin 2005), a solver test problem.

Relative state (x, y, psi) of the pursuer in the evader's frame; the evader (speed v_e, turn rate
|u| <= u_max) maximises, the pursuer (speed v_p, |d| <= d_max) minimises:

    dx = -v_e + v_p cos psi + u y,   dy = v_p sin psi - u x,   dpsi = d - u
    H(x, p) = p1 (-v_e + v_p cos psi) + p2 v_p sin psi + u_max |p1 y - p2 x - p3| - d_max |p3|

Terminal value: distance to the capture circle, sqrt(x^2 + y^2) - radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ...validation import check_number_fields
from ..grid import Grid
from ..solver import Dynamics, sweep_kernel


@njit(cache=True)
def air3d_hamiltonian(x, p, aux, out):
    ve, vp, umax, dmax = aux[0][0], aux[0][1], aux[0][2], aux[0][3]
    for k in range(x.shape[0]):
        c, s = math.cos(x[k, 2]), math.sin(x[k, 2])
        out[k] = (p[k, 0] * (-ve + vp * c) + p[k, 1] * vp * s
                  + umax * abs(p[k, 0] * x[k, 1] - p[k, 1] * x[k, 0] - p[k, 2]) - dmax * abs(p[k, 2]))


@njit(cache=True)
def air3d_partials(x, aux, out):
    ve, vp, umax, dmax = aux[0][0], aux[0][1], aux[0][2], aux[0][3]
    for k in range(x.shape[0]):
        out[k, 0] = abs(-ve + vp * math.cos(x[k, 2])) + umax * abs(x[k, 1])
        out[k, 1] = abs(vp * math.sin(x[k, 2])) + umax * abs(x[k, 0])
        out[k, 2] = umax + dmax


@njit(cache=True, parallel=True, fastmath=True)
def air3d_sweep(v, base, out, c_base, c_new, dt, data, aux):
    sweep_kernel(v, base, out, c_base, c_new, dt, data, air3d_hamiltonian, air3d_partials, aux)


@dataclass(frozen=True)
class Air3D:
    evader_speed: float = 5.0
    pursuer_speed: float = 5.0
    evader_turn: float = 1.0
    pursuer_turn: float = 1.0
    radius: float = 5.0

    def __post_init__(self) -> None:
        check_number_fields(self, positive=("evader_speed", "pursuer_speed", "evader_turn", "pursuer_turn", "radius"))

    def dynamics(self) -> Dynamics:
        aux = (np.array([self.evader_speed, self.pursuer_speed, self.evader_turn, self.pursuer_turn]),)
        return Dynamics("air3d", air3d_hamiltonian, air3d_partials, aux, self.__dict__.copy(), air3d_sweep)

    def terminal_value(self, grid: Grid) -> np.ndarray:
        if grid.ndim != 3:
            raise ValueError(f"air3d needs a 3-D grid (x, y, psi), got {grid.ndim} axes")
        x = grid.states()
        return (np.hypot(x[..., 0], x[..., 1]) - self.radius).astype(np.float32)


def air3d_grid(shape=(51, 40, 50)) -> Grid:
    """The usual air3d domain [-6, 20] x [-10, 10] x [-pi, pi) (psi periodic)."""
    return Grid((-6.0, -10.0, -math.pi), (20.0, 10.0, math.pi), tuple(shape), (False, False, True),
                ("x", "y", "psi"))
