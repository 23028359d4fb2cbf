"""Compiled one-step integrators for the loop's 100 Hz sub-steps (classical RK4, inputs held).

Same equations as ``vehicles.bicycle.Bicycle`` (through ``body_accel``) and ``vehicles.unicycle.Unicycle``;
the generic ``vehicles.integrate.rk4`` over the validated models costs ~80 us per step from Python,
these ~2 us.  Both are checked against ``rk4`` in ``tests/cosim/test_cosim_units.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .bicycle import body_accel


@njit(cache=True)
def _bicycle_rhs(s, delta, fx, p, steer_terms):
    c = math.cos(s[2])
    sn = math.sin(s[2])
    dux, duy, dr = body_accel(s[3], s[4], s[5], delta, fx, p, steer_terms)
    return np.array([s[3] * c - s[4] * sn, s[3] * sn + s[4] * c, s[5], dux, duy, dr])


@njit(cache=True)
def bicycle_rk4_step(state, delta, fx, dt, p, steer_terms):
    """Global bicycle state (x, y, psi, Ux, Uy, r) after ``dt`` [s] of RK4 with (delta, Fx) held."""
    k1 = _bicycle_rhs(state, delta, fx, p, steer_terms)
    k2 = _bicycle_rhs(state + 0.5 * dt * k1, delta, fx, p, steer_terms)
    k3 = _bicycle_rhs(state + 0.5 * dt * k2, delta, fx, p, steer_terms)
    k4 = _bicycle_rhs(state + dt * k3, delta, fx, p, steer_terms)
    return state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True)
def _unicycle_rhs(s, omega, a):
    return np.array([s[3] * math.cos(s[2]), s[3] * math.sin(s[2]), omega, a])


@njit(cache=True)
def unicycle_rk4_step(state, omega, a, dt):
    """Unicycle state (x, y, psi, v) after ``dt`` [s] of RK4 with (omega, a) held."""
    k1 = _unicycle_rhs(state, omega, a)
    k2 = _unicycle_rhs(state + 0.5 * dt * k1, omega, a)
    k3 = _unicycle_rhs(state + 0.5 * dt * k2, omega, a)
    k4 = _unicycle_rhs(state + dt * k3, omega, a)
    return state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
