"""Dynamic single-track (bicycle) model with coupled Fiala tires (Brown, Funke et al. 2017).

Body velocities Ux (forward), Uy (left), yaw rate r; input u = (delta [rad], Fx [N]):

    dUx = (Fxf cos(delta) - Fyf sin(delta) + Fxr + F_drag) / m + r Uy
    dUy = (Fyf cos(delta) + Fxf sin(delta) + Fyr) / m - r Ux
    dr  = (a (Fyf cos(delta) + Fxf sin(delta)) - b Fyr) / Izz

With ``steer_terms=False`` cos(delta) -> 1 and sin(delta) -> 0 (the paper's reachability model).

Global frame, state (x, y, psi, Ux, Uy, r):  dx = Ux cos psi - Uy sin psi, dy = Ux sin psi + Uy cos psi,
dpsi = r.  Path frame, state (ds, Ux, Uy, r, dpsi, e) against a nominal speed V and curvature kappa:
d(ds) = Ux cos dpsi - Uy sin dpsi - V, d(dpsi) = r - kappa (Ux cos dpsi - Uy sin dpsi),
d(e) = Ux sin dpsi + Uy cos dpsi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..validation import as_batch, broadcast_batch, check_positive
from .params import P_A, P_B, P_CAF, P_CAR, P_DRAG0, P_DRAG1, P_IZZ, P_M, P_MU, X1, VehicleParams
from .tires import fiala_force_tan, force_split, normal_loads

GLOBAL_STATE = ("x", "y", "psi", "ux", "uy", "r")
PATH_STATE = ("ds", "ux", "uy", "r", "dpsi", "e")
CONTROL = ("delta", "fx")


@njit(cache=True, inline="always")
def resistance(ux, p):
    """Drag and rolling resistance [N] opposing the motion at Ux [m/s]: drag_0 + drag_1 Ux (F_drag = -that)."""
    return p[P_DRAG0] + p[P_DRAG1] * ux


@njit(cache=True, inline="always")
def front_slip_terms(ux, uy, r, delta, a):
    """(z, tan delta, num, den) of tan(alpha_f) = num / den = (z - tan delta) / (1 + z tan delta),
    z = (Uy + a r) / Ux: the front slip alpha_f = atan(z) - delta without an atan/tan pair.  Inlined into
    its callers (numba IR), so each compiles it as its own code: results bit-identical to the expression
    written out in place."""
    z = (uy + a * r) / ux
    tan_delta = math.tan(delta)
    return z, tan_delta, z - tan_delta, 1.0 + z * tan_delta


@njit(cache=True, inline="always")
def front_slip_tan(ux, uy, r, delta, p):
    """tan(alpha_f); +-inf for |alpha_f| >= pi/2 (denominator <= 0), which saturates the tire."""
    _, _, num, den = front_slip_terms(ux, uy, r, delta, p[P_A])
    return num / den if den > 0.0 else math.copysign(math.inf, num)


@njit(cache=True)
def body_accel(ux, uy, r, delta, fx, p, steer_terms):
    """(dUx, dUy, dr) of the single-track model; ``p`` is ``VehicleParams.packed()``.

    Slip angles alpha_f = atan((Uy + a r) / Ux) - delta, alpha_r = atan((Uy - b r) / Ux) enter the tire
    only through tan(alpha) (``front_slip_tan``).
    """
    fxf, fxr = force_split(fx, p)
    fzf, fzr = normal_loads(fx, p)
    tan_af = front_slip_tan(ux, uy, r, delta, p)
    fyf = fiala_force_tan(tan_af, fzf, fxf, p[P_CAF], p[P_MU])
    fyr = fiala_force_tan((uy - p[P_B] * r) / ux, fzr, fxr, p[P_CAR], p[P_MU])
    drag = -resistance(ux, p)
    if steer_terms:
        c = math.cos(delta)
        s = math.sin(delta)
        f_long = fxf * c - fyf * s + fxr
        f_lat_front = fyf * c + fxf * s
    else:
        f_long = fxf + fxr
        f_lat_front = fyf
    dux = (f_long + drag) / p[P_M] + r * uy
    duy = (f_lat_front + fyr) / p[P_M] - r * ux
    dr = (p[P_A] * f_lat_front - p[P_B] * fyr) / p[P_IZZ]
    return dux, duy, dr


@njit(cache=True)
def _global_kernel(x, u, p, steer_terms):
    n = max(x.shape[0], u.shape[0])
    out = np.empty((n, 6), dtype=x.dtype)
    for k in range(n):
        i = k if x.shape[0] > 1 else 0
        j = k if u.shape[0] > 1 else 0
        psi, ux, uy, r = x[i, 2], x[i, 3], x[i, 4], x[i, 5]
        c = math.cos(psi)
        s = math.sin(psi)
        out[k, 0] = ux * c - uy * s
        out[k, 1] = ux * s + uy * c
        out[k, 2] = r
        out[k, 3], out[k, 4], out[k, 5] = body_accel(ux, uy, r, u[j, 0], u[j, 1], p, steer_terms)
    return out


@njit(cache=True)
def _path_kernel(q, u, ref, p, steer_terms):
    n = max(q.shape[0], u.shape[0], ref.shape[0])
    out = np.empty((n, 6), dtype=q.dtype)
    for k in range(n):
        i = k if q.shape[0] > 1 else 0
        j = k if u.shape[0] > 1 else 0
        m = k if ref.shape[0] > 1 else 0
        ux, uy, r, dpsi = q[i, 1], q[i, 2], q[i, 3], q[i, 4]
        c = math.cos(dpsi)
        s = math.sin(dpsi)
        along = ux * c - uy * s
        out[k, 0] = along - ref[m, 0]
        out[k, 1], out[k, 2], out[k, 3] = body_accel(ux, uy, r, u[j, 0], u[j, 1], p, steer_terms)
        out[k, 4] = r - ref[m, 1] * along
        out[k, 5] = ux * s + uy * c
    return out


@dataclass(frozen=True)
class Bicycle:
    """Global-frame bicycle model; ``derivative(state (..., 6), control (..., 2)) -> (..., 6)``."""

    params: VehicleParams = X1
    steer_terms: bool = True
    state_names = GLOBAL_STATE
    control_names = CONTROL

    def derivative(self, state, control) -> np.ndarray:
        x = as_batch(state, "bicycle state (x, y, psi, Ux, Uy, r)", 6)
        u = as_batch(control, "bicycle control (delta, Fx)", 2)
        lead, (xf, uf) = broadcast_batch({"state": x, "control": u})
        check_positive(xf[:, 3], "bicycle state Ux")
        return _global_kernel(xf, uf, self.params.packed(), self.steer_terms).reshape(lead + (6,))

    def clip_control(self, control, ux) -> np.ndarray:
        """Apply the steering, force and power limits to ``control`` at forward speed ``ux`` [m/s]."""
        u = as_batch(control, "bicycle control (delta, Fx)", 2)
        ux = np.broadcast_to(np.asarray(ux, dtype=float), u.shape[:-1])
        check_positive(ux, "Ux")
        out = np.empty_like(u)
        for idx in np.ndindex(u.shape[:-1]):
            out[idx] = self.params.clip_input(u[idx][0], u[idx][1], ux[idx])
        return out


@dataclass(frozen=True)
class PathBicycle:
    """Path-coordinate bicycle model used by the MPC.

    ``derivative(q (..., 6), control (..., 2), reference (..., 2) = (V [m/s], kappa [1/m]))``.
    Note d(ds) uses the nominal speed directly (no 1 / (1 - kappa e) factor), as in the paper's MPC.
    """

    params: VehicleParams = X1
    steer_terms: bool = True
    state_names = PATH_STATE
    control_names = CONTROL

    def derivative(self, state, control, reference) -> np.ndarray:
        q = as_batch(state, "path state (ds, Ux, Uy, r, dpsi, e)", 6)
        u = as_batch(control, "bicycle control (delta, Fx)", 2)
        ref = as_batch(reference, "path reference (V, kappa)", 2)
        lead, (qf, uf, rf) = broadcast_batch({"state": q, "control": u, "reference": ref})
        check_positive(qf[:, 1], "path state Ux")
        return _path_kernel(qf, uf, rf, self.params.packed(), self.steer_terms).reshape(lead + (6,))
