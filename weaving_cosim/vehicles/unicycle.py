"""Dynamically extended unicycle for the human car: state (x, y, psi, v), input (omega [rad/s], a [m/s^2]).

dx = v cos psi, dy = v sin psi, dpsi = omega, dv = a, with the limits of ``HumanLimits``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..validation import as_batch, broadcast_batch
from .params import X1_HUMAN, HumanLimits

STATE = ("x", "y", "psi", "v")
CONTROL = ("omega", "a")


@njit(cache=True)
def _unicycle_kernel(x, u):
    n = max(x.shape[0], u.shape[0])
    out = np.empty((n, 4), dtype=x.dtype)
    for k in range(n):
        i = k if x.shape[0] > 1 else 0
        j = k if u.shape[0] > 1 else 0
        out[k, 0] = x[i, 3] * math.cos(x[i, 2])
        out[k, 1] = x[i, 3] * math.sin(x[i, 2])
        out[k, 2] = u[j, 0]
        out[k, 3] = u[j, 1]
    return out


@njit(cache=True)
def clip_human_kernel(omega, a, v, lim):
    """Clip to |omega| <= kappa_max v, a <= min(a_drive, P/(m v)), then scale (a, omega v) radially into
    the friction circle of radius a_max.  ``lim`` is ``HumanLimits.packed()``."""
    v = max(v, 1e-6)
    w_max = lim[3] * v
    omega = min(max(omega, -w_max), w_max)
    a = min(a, lim[1], lim[2] / v)
    lat = omega * v
    norm = math.sqrt(a * a + lat * lat)
    if norm > lim[0]:
        scale = lim[0] / norm
        a *= scale
        omega *= scale
    return omega, a


@dataclass(frozen=True)
class Unicycle:
    """Human car model; ``derivative(state (..., 4), control (..., 2)) -> (..., 4)``."""

    limits: HumanLimits = X1_HUMAN
    state_names = STATE
    control_names = CONTROL

    def derivative(self, state, control) -> np.ndarray:
        x = as_batch(state, "unicycle state (x, y, psi, v)", 4)
        u = as_batch(control, "unicycle control (omega, a)", 2)
        lead, (xf, uf) = broadcast_batch({"state": x, "control": u})
        return _unicycle_kernel(xf, uf).reshape(lead + (4,))

    def clip_control(self, control, v) -> np.ndarray:
        """Project ``control`` into the human's input set at speed ``v`` [m/s] (see ``clip_human_kernel``)."""
        u = as_batch(control, "unicycle control (omega, a)", 2)
        v = np.broadcast_to(np.asarray(v, dtype=float), u.shape[:-1])
        lim = self.limits.packed()
        out = np.empty_like(u)
        for idx in np.ndindex(u.shape[:-1]):
            out[idx] = clip_human_kernel(u[idx][0], u[idx][1], v[idx], lim)
        return out

    def is_feasible(self, control, v, tol: float = 1e-9) -> np.ndarray:
        """Whether each (omega, a) satisfies the friction circle, drive/power and curvature limits."""
        u = as_batch(control, "unicycle control (omega, a)", 2)
        v = np.asarray(v, dtype=float)
        lim = self.limits
        omega, a = u[..., 0], u[..., 1]
        circle = a**2 + (omega * v) ** 2 <= lim.a_max**2 * (1 + tol)
        drive = a <= np.minimum(lim.a_drive_max, lim.power_per_mass / np.maximum(v, 1e-6)) + tol
        curve = np.abs(omega) <= lim.kappa_max * v + tol
        return circle & drive & curve
