"""Straight chase: the vehicle game for two aligned cars in one lane, with an exact answer.  It measures the
solver's discretisation error of V along x_rel, Ux and v_H, where the rear-end chases of issue 14 live.

State (x_rel, Ux, v_H), the robot's body frame with y_rel = psi_rel = Uy = r = delta = 0:

    dx_rel = v_H - Ux,   dUx = (Fx - F_res(Ux)) / m,   dv_H = a

fx_min <= Fx <= min(fx_max, p_max / max(Ux, POWER_SPEED_FLOOR)), F_res = drag_0 + drag_1 Ux (the robot's
straight-line limits, ``VehicleParams``); -a_max <= a <= min(a_drive, P/(m v_H)) (``HumanLimits``, straight
ahead).  Both speeds saturate at 0 and at the grid's top speed face (Neumann boundary there).
V0 = |x_rel| - (L_R + L_H) / 2, the aligned boxes' signed distance, and

    H = p0 (v_H - Ux) + max(p1 a_R-, p1 a_R+) + min(p2 a_H-, p2 a_H+).

Exact tube: x_rel(t) is monotone in either car's speed history, so each player's extreme input is dominant.
With the human behind (x_rel < 0) both accelerate fully, with it ahead both brake fully, and V(tau, x) is the
minimum of V0 along that trajectory over [0, tau] (``play``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from ...vehicles.bicycle import resistance
from ...vehicles.low_speed import POWER_SPEED_FLOOR
from ...vehicles.params import P_FX_MAX, P_FX_MIN, P_M, P_P_MAX, X1, X1_HUMAN, HumanLimits, VehicleParams
from ..build import RANGES, STANDSTILL_SPEEDS
from ..game import V_MIN
from ..grid import Grid
from ..solver import Dynamics, sweep_kernel

BOUNDARY = ("extrapolate", "neumann", "neumann")
"""x_rel: linear extrapolation; the speed faces saturate (as the vehicle games' Ux and v_H faces)."""


@njit(cache=True, inline="always")
def robot_accel_range(ux, p):
    """(brake, drive) longitudinal acceleration [m/s^2] of the robot driving straight at Ux."""
    res = resistance(ux, p)
    drive = min(p[P_FX_MAX], p[P_P_MAX] / max(ux, POWER_SPEED_FLOOR))
    return (p[P_FX_MIN] - res) / p[P_M], (drive - res) / p[P_M]


@njit(cache=True, inline="always")
def human_accel_range(v, lim):
    """(brake, drive) acceleration [m/s^2] of the human driving straight at v (``HumanLimits.packed()``)."""
    return -lim[0], min(lim[1], lim[2] / max(v, V_MIN))


@njit(cache=True)
def chase_hamiltonian(x, p, aux, out):
    params, lim = aux
    for k in range(x.shape[0]):
        r_lo, r_hi = robot_accel_range(x[k, 1], params)
        h_lo, h_hi = human_accel_range(x[k, 2], lim)
        out[k] = (p[k, 0] * (x[k, 2] - x[k, 1]) + max(p[k, 1] * r_lo, p[k, 1] * r_hi)
                  + min(p[k, 2] * h_lo, p[k, 2] * h_hi))


@njit(cache=True)
def chase_partials(x, aux, out):
    params, lim = aux
    for k in range(x.shape[0]):
        r_lo, r_hi = robot_accel_range(x[k, 1], params)
        h_lo, h_hi = human_accel_range(x[k, 2], lim)
        out[k, 0] = abs(x[k, 2] - x[k, 1])
        out[k, 1] = max(abs(r_lo), abs(r_hi))
        out[k, 2] = max(abs(h_lo), abs(h_hi))


@njit(cache=True, parallel=True, fastmath=True)
def chase_sweep(v, base, out, c_base, c_new, dt, data, aux):
    sweep_kernel(v, base, out, c_base, c_new, dt, data, chase_hamiltonian, chase_partials, aux)


def chase_grid(shape) -> Grid:
    """(x_rel, Ux, v_H) over the standstill vehicle grids' box: x_rel as ``build.RANGES``, speeds
    ``STANDSTILL_SPEEDS``; ``shape`` (n_x, n_Ux, n_vH)."""
    shape = tuple(shape)
    if len(shape) != 3:
        raise ValueError(f"the chase grid needs 3 sizes (x_rel, Ux, v_H), got {len(shape)}: {shape}")
    lo = (RANGES[0][0], STANDSTILL_SPEEDS[0], STANDSTILL_SPEEDS[0])
    hi = (RANGES[0][1], STANDSTILL_SPEEDS[1], STANDSTILL_SPEEDS[1])
    return Grid(lo, hi, shape, (False,) * 3, ("x_rel", "ux", "v_h"))


@dataclass(frozen=True)
class ChaseGame:
    """The straight chase (module doc) between the robot ``robot`` and a human with ``human``'s limits."""

    robot: VehicleParams = X1
    human: HumanLimits = X1_HUMAN
    human_length: float = X1.length
    """[m]; the human's box length."""

    def dynamics(self) -> Dynamics:
        description = {"robot": self.robot.to_dict(), "human": asdict(self.human), "human_length": self.human_length}
        return Dynamics("chase", chase_hamiltonian, chase_partials, (self.robot.packed(), self.human.packed()),
                        description, chase_sweep)

    @property
    def contact_distance(self) -> float:
        """|x_rel| [m] at which the aligned boxes touch: (L_R + L_H) / 2."""
        return 0.5 * (self.robot.length + self.human_length)

    def terminal_value(self, x) -> np.ndarray:
        """V0 [m] at states (..., 3)."""
        return np.abs(np.asarray(x, dtype=float)[..., 0]) - self.contact_distance

    def play(self, x0, tau: float, v_max: float, robot_level=None, human_level=None, dt: float = 1e-3) -> np.ndarray:
        """min over [0, tau] of V0 along the trajectories from states ``x0`` (..., 3), speeds held in
        [0, ``v_max``]; each car's acceleration is brake + level (drive - brake) with a constant level in
        [0, 1] (broadcast against x0's batch shape).  None: the dominant input (module doc), so the result is
        the exact tube.  Trapezoidal in x_rel, explicit in the speeds; dt [s]."""
        x0 = np.asarray(x0, dtype=float)
        if x0.shape[-1:] != (3,):
            raise ValueError(f"chase states need 3 entries (x_rel, Ux, v_H), got shape {x0.shape}")
        if not (tau >= 0 and dt > 0 and v_max > 0):
            raise ValueError(f"play needs tau >= 0, dt > 0 and v_max > 0, got {tau!r}, {dt!r}, {v_max!r}")
        x, u, v = (x0[..., i].copy() for i in range(3))
        dominant = np.where(x < 0, 1.0, 0.0)
        lr = dominant if robot_level is None else np.broadcast_to(robot_level, x.shape)
        lh = dominant if human_level is None else np.broadcast_to(human_level, x.shape)
        for name, level in (("robot_level", lr), ("human_level", lh)):
            if not ((level >= 0.0) & (level <= 1.0)).all():
                raise ValueError(f"play: {name} must lie in [0, 1] (brake to drive), got values from "
                                 f"{np.min(level)!r} to {np.max(level)!r}")
        out = np.empty(x.shape)
        _play_kernel(x.ravel(), u.ravel(), v.ravel(), np.ascontiguousarray(lr, dtype=float).ravel(),
                     np.ascontiguousarray(lh, dtype=float).ravel(), int(math.ceil(tau / dt - 1e-9)), dt, v_max,
                     self.robot.packed(), self.human.packed(), self.contact_distance, out.reshape(-1))
        return out


@njit(cache=True)
def _play_kernel(x, u, v, lr, lh, steps, dt, v_max, p, lim, length, out):
    for k in range(x.shape[0]):
        xk, uk, vk = x[k], u[k], v[k]
        best = abs(xk) - length
        for _ in range(steps):
            r_lo, r_hi = robot_accel_range(uk, p)
            h_lo, h_hi = human_accel_range(vk, lim)
            u_new = min(max(uk + dt * (r_lo + lr[k] * (r_hi - r_lo)), 0.0), v_max)
            v_new = min(max(vk + dt * (h_lo + lh[k] * (h_hi - h_lo)), 0.0), v_max)
            xk += 0.5 * dt * (vk + v_new - uk - u_new)
            uk, vk = u_new, v_new
            best = min(best, abs(xk) - length)
        out[k] = best
