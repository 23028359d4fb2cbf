"""Analytic stand-in for ``reachability.value_function.ValueFunction`` (tests, benchmarks, and integration
work before an HJI cache exists).  Not a reachability result: a smooth look-ahead clearance with an exact
gradient.

    P = p + tau dp/dt,  p = (x_rel, y_rel),  dp/dt = (v_H cos chi - Ux + y_rel r, v_H sin chi - Uy - x_rel r),
    chi = psi_rel - tau_r r   (relative heading once the robot's yaw rate has acted for tau_r),
    V(x_rel) = l_y (sqrt((P_x / l_x)^2 + (P_y / l_y)^2) - 1)

V is the clearance [m] (along y at P_x = 0) of the look-ahead relative position from an ellipse of
half-axes (l_x, l_y); its zero level is the ellipse.  The velocities enter through P, so dV/d(Ux, Uy, r)
is non-zero and the HJI row M = grad V . df/du_R acts on steering and force, as with a real value function;
tau_r > 0 credits the robot's yaw response (dV/dr = tau (g_x y - g_y x) - tau_r dV/dpsi), without which the
human's heading authority would dominate everywhere (max_uR min_uH grad V . f < 0 on the zero level).
With the defaults two cars side by side 3.7 m apart at equal speed have V = 0.5 (the paper's figure).
Not a reachable set, so max_uR min_uH grad V . f is negative along much of its zero level: use it with the
paper's trigger (``MPCSettings.hji_lead`` = 0).
Beyond the x_rel/y_rel extent of ``bounds`` (the paper's grid box) V = +inf, gradient 0, status ``FAR``;
beyond its other faces the formula, defined everywhere, is used as is (status ``CLAMPED``: outside the box,
V from a closed-form extension; see ``off_grid``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .off_grid import CLAMPED, FAR, IN_GRID
from .value_function import ValueQuery
from ..vehicles.params import X1, X1_HUMAN, HumanLimits, VehicleParams

PAPER_BOUNDS = ((-15.0, 15.0), (-5.0, 5.0), (-math.pi / 2, math.pi / 2), (1.0, 12.0), (-2.0, 2.0), (1.0, 12.0),
                (-1.0, 1.0))
"""The paper's grid box over (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r)."""


@dataclass(frozen=True)
class AnalyticValueFunction:
    """Look-ahead ellipse clearance with the ``ValueFunction`` interface (``evaluate``, ``params``,
    ``human_limits``, ``steer_terms``)."""

    lookahead: float = 0.6
    """tau [s]."""
    yaw_lookahead: float = 0.3
    """tau_r [s]."""
    half_length: float = 6.0
    """l_x [m]."""
    half_width: float = 3.2
    """l_y [m]."""
    bounds: tuple = PAPER_BOUNDS
    params: VehicleParams = X1
    human_limits: HumanLimits = X1_HUMAN
    steer_terms: bool = False

    def __post_init__(self) -> None:
        for name in ("lookahead", "yaw_lookahead", "half_length", "half_width"):
            val = getattr(self, name)
            if not (math.isfinite(val) and (val >= 0 if "lookahead" in name else val > 0)):
                raise ValueError(f"AnalyticValueFunction.{name} must be finite and positive, got {val!r}")
        b = np.asarray(self.bounds, dtype=float)
        if b.shape != (7, 2) or not (b[:, 0] < b[:, 1]).all():
            raise ValueError(f"AnalyticValueFunction.bounds must be 7 (lo, hi) pairs with lo < hi, got {self.bounds!r}")

    def evaluate(self, x_rel) -> ValueQuery:
        """V, grad V (exact) and the ``off_grid`` status at ``x_rel`` (..., 7)."""
        x = np.asarray(x_rel, dtype=float)
        if x.ndim == 0 or x.shape[-1] != 7:
            raise ValueError(f"states must have shape (..., 7), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("states must be finite (found NaN or inf)")
        px, py, psi, ux, uy, vh, r = np.moveaxis(x, -1, 0)
        tau, tau_r, lx, ly = self.lookahead, self.yaw_lookahead, self.half_length, self.half_width
        chi = psi - tau_r * r
        c, s = np.cos(chi), np.sin(chi)
        big_x = px + tau * (vh * c - ux + py * r)
        big_y = py + tau * (vh * s - uy - px * r)
        rad = np.sqrt((big_x / lx) ** 2 + (big_y / ly) ** 2)
        value = ly * (rad - 1.0)
        safe = np.maximum(rad, 1e-12)
        gx = ly * big_x / (lx * lx * safe)  # dV/dP_x
        gy = ly * big_y / (ly * ly * safe)  # dV/dP_y
        g_psi = tau * vh * (-gx * s + gy * c)
        grad = np.stack([gx - gy * tau * r, gx * tau * r + gy, g_psi, -tau * gx, -tau * gy, tau * (gx * c + gy * s),
                         tau * (gx * py - gy * px) - tau_r * g_psi], axis=-1)
        b = np.asarray(self.bounds)
        off = (x < b[:, 0]) | (x > b[:, 1])
        far = off[..., :2].any(axis=-1)
        status = np.where(far, FAR, np.where(off.any(axis=-1), CLAMPED, IN_GRID)).astype(np.int8)
        value = np.where(far, np.inf, value)
        grad = np.where(far[..., None], 0.0, grad)
        return ValueQuery(value, grad, status)
