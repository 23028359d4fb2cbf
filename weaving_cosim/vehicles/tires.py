"""Coupled Fiala brush tire with longitudinal load transfer (Brown, Funke et al. 2017; Leung et al. section III-A).

F_max = mu Fz; Fy_max = sqrt(F_max^2 - Fx^2) (0 when |Fx| >= F_max);
tan(alpha_sl) = 3 Fy_max / C_alpha; rho = |tan alpha| / tan alpha_sl;
Fy = -C_alpha tan(alpha) (1 - rho + rho^2 / 3) for rho <= 1, else -Fy_max sign(alpha).
Normal loads: Fzf = (m g b - h Fx) / L, Fzr = (m g a + h Fx) / L.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, vectorize

from ..validation import as_finite_array
from .params import P_A, P_B, P_BRAKE_FRONT, P_G, P_H, P_M, VehicleParams


@njit(cache=True)
def fiala_force_tan(tan_alpha, fz, fx, c_alpha, mu):
    """Lateral axle force [N] from tan(alpha) (|alpha| < pi/2), load ``fz`` [N], longitudinal ``fx`` [N]."""
    f_max = mu * fz
    if f_max <= 0.0 or abs(fx) >= f_max:
        return 0.0
    fy_max = math.sqrt(f_max * f_max - fx * fx)
    rho = abs(tan_alpha) * c_alpha / (3.0 * fy_max)
    if rho <= 1.0:
        return -c_alpha * tan_alpha * (1.0 - rho + rho * rho / 3.0)
    return -fy_max if tan_alpha > 0.0 else fy_max


@njit(cache=True)
def fiala_force(alpha, fz, fx, c_alpha, mu):
    """Lateral axle force [N] at slip angle ``alpha`` [rad] (saturated for |alpha| >= pi/2)."""
    if abs(alpha) >= 0.5 * math.pi:
        return fiala_force_tan(math.copysign(math.inf, alpha), fz, fx, c_alpha, mu)
    return fiala_force_tan(math.tan(alpha), fz, fx, c_alpha, mu)


@njit(cache=True)
def normal_loads(fx, p):
    """(Fzf, Fzr) [N] with longitudinal load transfer for total force ``fx`` [N]."""
    wheelbase = p[P_A] + p[P_B]
    weight = p[P_M] * p[P_G]
    return (weight * p[P_B] - p[P_H] * fx) / wheelbase, (weight * p[P_A] + p[P_H] * fx) / wheelbase


@njit(cache=True)
def force_split(fx, p):
    """(Fxf, Fxr) [N]: drive 100 % rear, brake ``brake_split_front`` front."""
    if fx >= 0.0:
        return 0.0, fx
    return p[P_BRAKE_FRONT] * fx, (1.0 - p[P_BRAKE_FRONT]) * fx


@vectorize(["float64(float64, float64, float64, float64, float64)"], cache=True)
def _fiala_ufunc(alpha, fz, fx, c_alpha, mu):
    return fiala_force(alpha, fz, fx, c_alpha, mu)


def fiala_lateral_force(alpha, fz, fx=0.0, c_alpha=None, mu=None, *, params: VehicleParams | None = None,
                        axle: str = "front") -> np.ndarray:
    """Vectorised Fiala lateral force [N] (broadcasts over numpy arrays).

    ``c_alpha`` and ``mu`` default to the ``axle`` ("front" or "rear") of ``params``.
    """
    if c_alpha is None or mu is None:
        if params is None:
            raise ValueError("fiala_lateral_force needs c_alpha and mu, or params")
        if axle not in ("front", "rear"):
            raise ValueError(f"axle must be 'front' or 'rear', got {axle!r}")
        if c_alpha is None:
            c_alpha = params.c_alpha_f if axle == "front" else params.c_alpha_r
        if mu is None:
            mu = params.mu
    args = [as_finite_array(v, name) for v, name in
            ((alpha, "alpha"), (fz, "fz"), (fx, "fx"), (c_alpha, "c_alpha"), (mu, "mu"))]
    if np.any(args[3] <= 0):
        raise ValueError("fiala_lateral_force: c_alpha must be > 0")
    return _fiala_ufunc(*args)
