"""Isotropic pursuit in n-D, a game with a closed-form reachable tube (solver validation).

dx = u + d with |u| <= a (maximiser) and |d| <= b (minimiser), Euclidean balls:
H(p) = (a - b) |p|.  From V0 = |x| - R and b > a the tube is V(tau, x) = max(|x| - (b - a) tau, 0) - R
(the minimum of V0 over the ball of radius (b - a) tau): the unsafe ball grows at speed b - a.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..grid import Grid
from ..solver import Dynamics, sweep_kernel


@njit(cache=True)
def isotropic_hamiltonian(x, p, aux, out):
    for k in range(p.shape[0]):
        s = 0.0
        for d in range(p.shape[1]):
            s += p[k, d] * p[k, d]
        out[k] = (aux[0][0] - aux[0][1]) * math.sqrt(s)


@njit(cache=True)
def isotropic_partials(x, aux, out):
    out[:, :] = abs(aux[0][0] - aux[0][1])


@njit(cache=True, parallel=True, fastmath=True)
def isotropic_sweep(v, base, out, c_base, c_new, dt, data, aux):
    sweep_kernel(v, base, out, c_base, c_new, dt, data, isotropic_hamiltonian, isotropic_partials, aux)


@dataclass(frozen=True)
class IsotropicGame:
    robot_speed: float = 0.5
    human_speed: float = 1.0
    radius: float = 1.0

    def __post_init__(self) -> None:
        if not (self.robot_speed >= 0 and self.human_speed > self.robot_speed and self.radius > 0):
            raise ValueError("IsotropicGame needs 0 <= robot_speed < human_speed and radius > 0, got "
                             f"{self.robot_speed!r}, {self.human_speed!r}, {self.radius!r}")

    def dynamics(self) -> Dynamics:
        return Dynamics("isotropic", isotropic_hamiltonian, isotropic_partials,
                        (np.array([self.robot_speed, self.human_speed]),), self.__dict__.copy(), isotropic_sweep)

    def terminal_value(self, grid: Grid) -> np.ndarray:
        x = grid.states()
        return (np.sqrt((x**2).sum(-1)) - self.radius).astype(np.float32)

    def exact(self, grid: Grid, tau: float) -> np.ndarray:
        """V(tau) of the avoid tube (min with V0 is implied: V decreases in tau)."""
        x = grid.states()
        return np.maximum(np.sqrt((x**2).sum(-1)) - (self.human_speed - self.robot_speed) * tau, 0.0) - self.radius
