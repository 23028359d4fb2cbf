"""Low-speed form of the single-track model: the dynamic bicycle (``bicycle.body_accel``) blended into the
kinematic bicycle below a few m/s, Ux down to 0, no reversing (issue #14: the robot must be able to stop).

Kinematic bicycle (no tire slip, reference point the CG): Uy_k = Ux b tan(delta) / L, r_k = Ux tan(delta) / L.
Its body accelerations, Uy and r relaxed to those values over ``relax_time`` tau:

    dUx_k = F / m,   F = Fx + F_drag(Ux),   F_drag = -(drag_0 + drag_1 Ux),
    dUy_k = dUx_k b tan(delta) / L + (Uy_k - Uy) / tau,
    dr_k  = dUx_k tan(delta) / L + (r_k - r) / tau.

No reversing: at Ux <= 0 a net backward force F < 0 holds the car (dUx_k = 0; brakes and rolling
resistance at a standstill push back no more than they are pushed), and a step never ends below Ux = 0.

Blend: f = w f_dyn + (1 - w) f_kin, w = 3 s^2 - 2 s^3, s = clip((Ux - v_kin) / (v_dyn - v_kin), 0, 1) (C1 in
Ux): exactly the dynamic model at Ux >= v_dyn (bit-identical to ``body_accel``) and exactly the kinematic one
at Ux <= v_kin, where the dynamic model's slip angles atan((Uy + a r) / Ux) are not evaluated.  Straight
ahead (delta = Uy = r = 0) both forms give m dUx = Fx + F_drag, so full braking from U_0 stops in

    t_stop = (m / B) ln(1 + B U_0 / A),   s_stop = (m / B) (U_0 - (A / B) ln(1 + B U_0 / A)),

A = -fx_min + drag_0, B = drag_1 (``stopping_distance``).  The 7-D games and the 8-D presets on the paper's box keep the
dynamic model (their Ux axes start at 1 m/s); a ``SlewGame`` with ``low_speed`` set plays this form, on a
grid whose Ux axis may start at 0 (``reachability.build``'s ``slew-medium-stop``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..validation import as_batch, broadcast_batch
from .bicycle import CONTROL, GLOBAL_STATE, Bicycle, body_accel, resistance
from .params import P_A, P_B, P_M, X1, VehicleParams

POWER_SPEED_FLOOR = 0.1
"""[m/s] The power limit Fx <= P_max / Ux is read at max(Ux, this) (at a standstill it is not a limit)."""


@dataclass(frozen=True)
class LowSpeedSettings:
    """Blend band [m/s] and the kinematic relaxation time [s] (module docstring)."""

    v_kin: float = 1.0
    """At and below this speed the model is kinematic."""
    v_dyn: float = 3.0
    """At and above this speed the model is the dynamic bicycle."""
    relax_time: float = 0.05

    def __post_init__(self) -> None:
        if not (0.0 <= self.v_kin < self.v_dyn and math.isfinite(self.v_dyn)):
            raise ValueError(f"LowSpeedSettings needs 0 <= v_kin < v_dyn (finite), got {self.v_kin!r}, {self.v_dyn!r}")
        if not (self.relax_time > 0.0 and math.isfinite(self.relax_time)):
            raise ValueError(f"LowSpeedSettings.relax_time must be a finite time > 0 s, got {self.relax_time!r}")

    def packed(self) -> np.ndarray:
        return np.array([self.v_kin, self.v_dyn, self.relax_time])


NO_BLEND = np.array([-1.0, 0.0, 1.0])
"""Packed settings whose blend weight is 1 at every Ux >= 0: ``low_speed_accel`` is ``body_accel`` (the games
without the low-speed form)."""


def packed_blend(settings: "LowSpeedSettings | None") -> np.ndarray:
    """``settings.packed()``, or ``NO_BLEND`` for None."""
    return NO_BLEND.copy() if settings is None else settings.packed()


@njit(cache=True, inline="always")
def blend_weight(ux, v_kin, v_dyn):
    """w(Ux) = 3 s^2 - 2 s^3, s = clip((Ux - v_kin) / (v_dyn - v_kin), 0, 1)."""
    s = min(max((ux - v_kin) / (v_dyn - v_kin), 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


@njit(cache=True)
def kinematic_accel(ux, uy, r, delta, fx, p, tau):
    """(dUx, dUy, dr) of the relaxed kinematic bicycle, no reversing (module docstring)."""
    force = fx - resistance(max(ux, 0.0), p)
    dux = force / p[P_M]
    if ux <= 0.0 and dux < 0.0:
        dux = 0.0
    wheelbase = p[P_A] + p[P_B]
    curv = math.tan(delta) / wheelbase
    v = max(ux, 0.0)
    duy = dux * p[P_B] * curv + (v * p[P_B] * curv - uy) / tau
    dr = dux * curv + (v * curv - r) / tau
    return dux, duy, dr


@njit(cache=True)
def low_speed_accel(ux, uy, r, delta, fx, p, steer_terms, ls):
    """(dUx, dUy, dr) of the blended model; ``ls`` is ``LowSpeedSettings.packed()``."""
    w = blend_weight(ux, ls[0], ls[1])
    if w >= 1.0:
        return body_accel(ux, uy, r, delta, fx, p, steer_terms)
    kx, ky, kr = kinematic_accel(ux, uy, r, delta, fx, p, ls[2])
    if w <= 0.0:
        return kx, ky, kr
    dx, dy, dr = body_accel(ux, uy, r, delta, fx, p, steer_terms)
    return w * dx + (1.0 - w) * kx, w * dy + (1.0 - w) * ky, w * dr + (1.0 - w) * kr


@njit(cache=True)
def _rhs(s, delta, fx, p, steer_terms, ls):
    c = math.cos(s[2])
    sn = math.sin(s[2])
    dux, duy, dr = low_speed_accel(s[3], s[4], s[5], delta, fx, p, steer_terms, ls)
    return np.array([s[3] * c - s[4] * sn, s[3] * sn + s[4] * c, s[5], dux, duy, dr])


@njit(cache=True)
def low_speed_rk4_step(state, delta, fx, dt, p, steer_terms, ls):
    """Global state (x, y, psi, Ux, Uy, r) after ``dt`` [s] of RK4 with (delta, Fx) held; Ux >= 0 after it."""
    k1 = _rhs(state, delta, fx, p, steer_terms, ls)
    k2 = _rhs(state + 0.5 * dt * k1, delta, fx, p, steer_terms, ls)
    k3 = _rhs(state + 0.5 * dt * k2, delta, fx, p, steer_terms, ls)
    k4 = _rhs(state + dt * k3, delta, fx, p, steer_terms, ls)
    out = state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    out[3] = max(out[3], 0.0)
    return out


@njit(cache=True)
def _global_kernel(x, u, p, steer_terms, ls):
    n = max(x.shape[0], u.shape[0])
    out = np.empty((n, 6))
    for k in range(n):
        i = k if x.shape[0] > 1 else 0
        j = k if u.shape[0] > 1 else 0
        out[k] = _rhs(x[i], u[j, 0], u[j, 1], p, steer_terms, ls)
    return out


def stopping_distance(u0: float, params: VehicleParams = X1) -> float:
    """Distance [m] to a stop from ``u0`` [m/s] under straight full braking (module docstring)."""
    a, b, m = -params.fx_min + params.drag_0, params.drag_1, params.mass
    return (m / b) * (u0 - (a / b) * math.log1p(b * u0 / a))


@dataclass(frozen=True)
class LowSpeedBicycle:
    """The blended global-frame model; ``derivative(state (..., 6), control (..., 2))`` with Ux >= 0, and
    ``step(state, control, dt)`` (compiled RK4, Ux >= 0 after it)."""

    params: VehicleParams = X1
    steer_terms: bool = True
    settings: LowSpeedSettings = LowSpeedSettings()
    state_names = GLOBAL_STATE
    control_names = CONTROL

    def derivative(self, state, control) -> np.ndarray:
        x = as_batch(state, "bicycle state (x, y, psi, Ux, Uy, r)", 6)
        u = as_batch(control, "bicycle control (delta, Fx)", 2)
        lead, (xf, uf) = broadcast_batch({"state": x, "control": u})
        if (xf[:, 3] < 0).any():
            raise ValueError("bicycle state Ux must be >= 0 m/s (the low-speed model does not reverse)")
        out = _global_kernel(np.ascontiguousarray(xf, dtype=float), np.ascontiguousarray(uf, dtype=float),
                             self.params.packed(), bool(self.steer_terms), self.settings.packed())
        return out.reshape(lead + (6,))

    def step(self, state, control, dt: float) -> np.ndarray:
        x = np.asarray(state, dtype=float).reshape(6)
        if not (x[3] >= 0 and np.isfinite(x).all()):
            raise ValueError(f"bicycle state must be finite with Ux >= 0 m/s, got {x.tolist()}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite time > 0 s, got {dt!r}")
        u = np.asarray(control, dtype=float).reshape(2)
        return low_speed_rk4_step(x, float(u[0]), float(u[1]), float(dt), self.params.packed(),
                                  bool(self.steer_terms), self.settings.packed())

    def clip_control(self, control, ux) -> np.ndarray:
        """``Bicycle.clip_control`` at forward speed ``ux`` >= 0 (the power limit read at >= POWER_SPEED_FLOOR)."""
        return Bicycle(self.params).clip_control(control, np.maximum(np.asarray(ux, dtype=float), POWER_SPEED_FLOOR))
