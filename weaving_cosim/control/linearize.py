"""Exact (hand-derived) Jacobians of the single-track model with coupled Fiala tires.

``body_accel_jacobian`` differentiates ``vehicles.bicycle.body_accel`` (same branches: force split by
the sign of Fx, load transfer, tan(alpha_f) = (z - tan delta) / (1 + z tan delta), saturation):

    Fiala, rho <= 1:  dFy/d tan(alpha) = -C (1 - rho)^2,  dFy/dFy_max = -C tan(alpha) rho (1 - 2 rho / 3) / Fy_max
    saturated:        dFy/d tan(alpha) = 0,               dFy/dFy_max = -sign(tan alpha)
    Fy_max = sqrt((mu Fz)^2 - Fx^2):  dFy_max/dFz = mu^2 Fz / Fy_max,  dFy_max/dFx = -Fx / Fy_max
    d tan(alpha_f)/dz = (1 + tan^2 delta) / den^2,  d tan(alpha_f)/d tan(delta) = -(1 + z^2) / den^2

``kinematic_jacobian`` and ``low_speed_jacobian`` do the same for the plant's low-speed form
(``vehicles.low_speed``: the kinematic bicycle below v_kin, blended into the dynamic one up to v_dyn).
``path_jacobian`` adds the path-frame kinematics of ``PathBicycle`` (state (ds, Ux, Uy, r, dpsi, e)).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..validation import as_batch, broadcast_batch, check_positive
from ..vehicles.bicycle import front_slip_terms, resistance
from ..vehicles.low_speed import LowSpeedSettings, blend_weight, kinematic_accel, packed_blend
from ..vehicles.params import (P_A, P_B, P_BRAKE_FRONT, P_CAF, P_CAR, P_DRAG1, P_G, P_H, P_IZZ, P_M, P_MU,
                               X1, VehicleParams)


@njit(cache=True)
def fiala_jacobian(tan_alpha, fz, fx, c_alpha, mu):
    """(Fy, dFy/d tan(alpha), dFy/dFz, dFy/dFx) of ``vehicles.tires.fiala_force_tan``."""
    f_max = mu * fz
    if f_max <= 0.0 or abs(fx) >= f_max:
        return 0.0, 0.0, 0.0, 0.0
    fy_max = math.sqrt(f_max * f_max - fx * fx)
    dmax_dfz = mu * f_max / fy_max
    dmax_dfx = -fx / fy_max
    rho = abs(tan_alpha) * c_alpha / (3.0 * fy_max)
    if rho <= 1.0:
        fy = -c_alpha * tan_alpha * (1.0 - rho + rho * rho / 3.0)
        d_tan = -c_alpha * (1.0 - rho) ** 2
        d_max = -c_alpha * tan_alpha * rho * (1.0 - 2.0 * rho / 3.0) / fy_max
    else:
        sgn = 1.0 if tan_alpha > 0.0 else -1.0
        fy = -sgn * fy_max
        d_tan = 0.0
        d_max = -sgn
    return fy, d_tan, d_max * dmax_dfz, d_max * dmax_dfx


@njit(cache=True)
def body_accel_jacobian(ux, uy, r, delta, fx, p, steer_terms, jac):
    """(dUx, dUy, dr) of ``body_accel``; writes d(dUx, dUy, dr)/d(Ux, Uy, r, delta, Fx) into ``jac`` (3, 5)."""
    m = p[P_M]
    a = p[P_A]
    b = p[P_B]
    wheelbase = a + b
    if fx >= 0.0:
        fxf, fxr, dfxf, dfxr = 0.0, fx, 0.0, 1.0
    else:
        fxf, fxr = p[P_BRAKE_FRONT] * fx, (1.0 - p[P_BRAKE_FRONT]) * fx
        dfxf, dfxr = p[P_BRAKE_FRONT], 1.0 - p[P_BRAKE_FRONT]
    weight = m * p[P_G]
    fzf = (weight * b - p[P_H] * fx) / wheelbase
    fzr = (weight * a + p[P_H] * fx) / wheelbase
    dfzf = -p[P_H] / wheelbase
    dfzr = p[P_H] / wheelbase
    # front slip: tan(alpha_f) = (z - T) / (1 + z T)
    z, tdel, num, den = front_slip_terms(ux, uy, r, delta, a)
    if den > 0.0:
        tan_af = num / den
        dt_dz = (1.0 + tdel * tdel) / (den * den)
        dt_dT = -(1.0 + z * z) / (den * den)
    else:
        tan_af = math.copysign(math.inf, num)
        dt_dz = 0.0
        dt_dT = 0.0
    fyf, dyf_dt, dyf_dfz, dyf_dfx = fiala_jacobian(tan_af, fzf, fxf, p[P_CAF], p[P_MU])
    if dyf_dt == 0.0:
        dt_dz = 0.0
        dt_dT = 0.0
    # d fyf / d(ux, uy, r, delta, Fx)
    dfyf_ux = dyf_dt * dt_dz * (-z / ux)
    dfyf_uy = dyf_dt * dt_dz / ux
    dfyf_r = dyf_dt * dt_dz * a / ux
    dfyf_d = dyf_dt * dt_dT * (1.0 + tdel * tdel)
    dfyf_fx = dyf_dfz * dfzf + dyf_dfx * dfxf
    zr = (uy - b * r) / ux
    fyr, dyr_dt, dyr_dfz, dyr_dfx = fiala_jacobian(zr, fzr, fxr, p[P_CAR], p[P_MU])
    dfyr_ux = dyr_dt * (-zr / ux)
    dfyr_uy = dyr_dt / ux
    dfyr_r = -dyr_dt * b / ux
    dfyr_fx = dyr_dfz * dfzr + dyr_dfx * dfxr
    drag = -resistance(ux, p)
    if steer_terms:
        c = math.cos(delta)
        s = math.sin(delta)
    else:
        c = 1.0
        s = 0.0
    f_long = fxf * c - fyf * s + fxr
    f_lat = fyf * c + fxf * s
    # derivatives of f_long, f_lat w.r.t. (ux, uy, r, delta, fx)
    dlong = (-s * dfyf_ux, -s * dfyf_uy, -s * dfyf_r,
             (-fxf * s - fyf * c - s * dfyf_d) if steer_terms else 0.0,
             c * dfxf - s * dfyf_fx + dfxr)
    dlat = (c * dfyf_ux, c * dfyf_uy, c * dfyf_r,
            (c * dfyf_d - fyf * s + fxf * c) if steer_terms else dfyf_d,
            c * dfyf_fx + s * dfxf)
    dfyr = (dfyr_ux, dfyr_uy, dfyr_r, 0.0, dfyr_fx)
    izz = p[P_IZZ]
    for j in range(5):
        jac[0, j] = dlong[j] / m
        jac[1, j] = (dlat[j] + dfyr[j]) / m
        jac[2, j] = (a * dlat[j] - b * dfyr[j]) / izz
    jac[0, 0] += -p[P_DRAG1] / m
    jac[0, 1] += r
    jac[0, 2] += uy
    jac[1, 0] += -r
    jac[1, 2] += -ux
    dux = (f_long + drag) / m + r * uy
    duy = (f_lat + fyr) / m - r * ux
    dr = (a * f_lat - b * fyr) / izz
    return dux, duy, dr


@njit(cache=True)
def kinematic_jacobian(ux, uy, r, delta, fx, p, tau, hold, jac):
    """(dUx, dUy, dr) of ``vehicles.low_speed.kinematic_accel`` (relaxation time ``tau``); writes
    d(dUx, dUy, dr)/d(Ux, Uy, r, delta, Fx) into ``jac`` (3, 5).  kappa = tan(delta) / L, v = max(Ux, 0):

        dUx_k = F / m,  dUy_k = dUx_k b kappa + (v b kappa - Uy) / tau,  dr_k = dUx_k kappa + (v kappa - r) / tau.

    ``hold``: the standstill hold as in the plant (dUx_k = 0 at Ux <= 0 against a net backward force, where
    no input moves the car); without it dUx_k = F / m there too (the QP, whose Ux >= ux_min row stands in
    for the hold: every braking force at a standstill acts as F = 0, which the row lets the QP choose)."""
    dux, duy, dr = kinematic_accel(ux, uy, r, delta, fx, p, tau)  # with the hold
    m = p[P_M]
    wheelbase = p[P_A] + p[P_B]
    b = p[P_B]
    moving = ux > 0.0
    v = ux if moving else 0.0
    t = math.tan(delta)
    kappa, dkappa = t / wheelbase, (1.0 + t * t) / wheelbase
    free = (fx - resistance(v, p)) / m
    held = not moving and free < 0.0
    ddux_dux = -p[P_DRAG1] / m if moving else 0.0
    ddux_dfx = 1.0 / m
    if held and hold:
        ddux_dux, ddux_dfx = 0.0, 0.0
    elif held:  # dUy_k, dr_k are affine in dUx_k: add back the force the hold took away
        dux, duy, dr = free, duy + free * b * kappa, dr + free * kappa
    dv = 1.0 if moving else 0.0
    for i in range(3):
        for j in range(5):
            jac[i, j] = 0.0
    jac[0, 0], jac[0, 4] = ddux_dux, ddux_dfx
    jac[1, 0] = (ddux_dux + dv / tau) * b * kappa
    jac[1, 1] = -1.0 / tau
    jac[1, 3] = (dux + v / tau) * b * dkappa
    jac[1, 4] = b * kappa * ddux_dfx
    jac[2, 0] = (ddux_dux + dv / tau) * kappa
    jac[2, 2] = -1.0 / tau
    jac[2, 3] = (dux + v / tau) * dkappa
    jac[2, 4] = kappa * ddux_dfx
    return dux, duy, dr


@njit(cache=True)
def low_speed_jacobian(ux, uy, r, delta, fx, p, steer_terms, ls, hold, jac, work):
    """(dUx, dUy, dr) of ``vehicles.low_speed.low_speed_accel`` (blend ``ls``) and its Jacobian
    d(dUx, dUy, dr)/d(Ux, Uy, r, delta, Fx) into ``jac`` (3, 5) (``work``: (3, 5) scratch):

        f = w f_dyn + (1 - w) f_kin,   df = w df_dyn + (1 - w) df_kin + (f_dyn - f_kin) dw/dUx dUx,

    w = w(Ux) (``blend_weight``); f_dyn and its Jacobian only where w > 0 (Ux > v_kin).  At w = 1 this is
    ``body_accel_jacobian`` (bit-identical); ``hold`` as in ``kinematic_jacobian``."""
    v_kin, v_dyn = ls[0], ls[1]
    w = blend_weight(ux, v_kin, v_dyn)
    if w >= 1.0:
        return body_accel_jacobian(ux, uy, r, delta, fx, p, steer_terms, jac)
    kx, ky, kr = kinematic_jacobian(ux, uy, r, delta, fx, p, ls[2], hold, jac)
    if w <= 0.0:
        return kx, ky, kr
    dx, dy, dr = body_accel_jacobian(ux, uy, r, delta, fx, p, steer_terms, work)
    s = (ux - v_kin) / (v_dyn - v_kin)
    dw = 6.0 * s * (1.0 - s) / (v_dyn - v_kin)
    for i in range(3):
        for j in range(5):
            jac[i, j] = w * work[i, j] + (1.0 - w) * jac[i, j]
    jac[0, 0] += (dx - kx) * dw
    jac[1, 0] += (dy - ky) * dw
    jac[2, 0] += (dr - kr) * dw
    return w * dx + (1.0 - w) * kx, w * dy + (1.0 - w) * ky, w * dr + (1.0 - w) * kr


@njit(cache=True)
def path_jacobian(q, u, v_ref, kappa, p, steer_terms, ls, f, a_mat, b_mat, work):
    """Path-frame model at one node: writes f (6,), A = df/dq (6, 6), B = df/du (6, 2) (u = (delta, Fx) in SI),
    the body accelerations in the low-speed blend ``ls`` without the standstill hold (``low_speed_jacobian``;
    ``vehicles.low_speed.NO_BLEND``: the dynamic bicycle, Ux > 0).

    ``work`` is a (2, 3, 5) scratch array.
    """
    ux, uy, r, dpsi = q[1], q[2], q[3], q[4]
    jac = work[0]
    f[1], f[2], f[3] = low_speed_jacobian(ux, uy, r, u[0], u[1], p, steer_terms, ls, False, jac, work[1])
    c = math.cos(dpsi)
    s = math.sin(dpsi)
    along = ux * c - uy * s
    d_along = ux * (-s) - uy * c
    f[0] = along - v_ref
    f[4] = r - kappa * along
    f[5] = ux * s + uy * c
    for i in range(6):
        for j in range(6):
            a_mat[i, j] = 0.0
        b_mat[i, 0] = 0.0
        b_mat[i, 1] = 0.0
    a_mat[0, 1] = c
    a_mat[0, 2] = -s
    a_mat[0, 4] = d_along
    for i in range(3):
        a_mat[1 + i, 1] = jac[i, 0]
        a_mat[1 + i, 2] = jac[i, 1]
        a_mat[1 + i, 3] = jac[i, 2]
        b_mat[1 + i, 0] = jac[i, 3]
        b_mat[1 + i, 1] = jac[i, 4]
    a_mat[4, 1] = -kappa * c
    a_mat[4, 2] = kappa * s
    a_mat[4, 3] = 1.0
    a_mat[4, 4] = -kappa * d_along
    a_mat[5, 1] = s
    a_mat[5, 2] = c
    a_mat[5, 4] = ux * c - uy * s


@njit(cache=True)
def _path_jacobian_batch(q, u, ref, p, steer_terms, ls):
    n = q.shape[0]
    f = np.empty((n, 6))
    a_mat = np.empty((n, 6, 6))
    b_mat = np.empty((n, 6, 2))
    work = np.empty((2, 3, 5))
    for k in range(n):
        path_jacobian(q[k], u[k], ref[k, 0], ref[k, 1], p, steer_terms, ls, f[k], a_mat[k], b_mat[k], work)
    return f, a_mat, b_mat


def path_dynamics_jacobian(state, control, reference, params: VehicleParams = X1, steer_terms: bool = True,
                           low_speed: LowSpeedSettings | None = None):
    """(f (..., 6), A = df/dq (..., 6, 6), B = df/du (..., 6, 2)) of ``PathBicycle.derivative`` (``low_speed``:
    its body accelerations in that low-speed form, without the standstill hold, Ux >= 0; the QP's model).

    ``state`` (ds, Ux, Uy, r, dpsi, e), ``control`` (delta [rad], Fx [N]), ``reference`` (V [m/s], kappa [1/m]).
    """
    q = as_batch(state, "path state (ds, Ux, Uy, r, dpsi, e)", 6)
    u = as_batch(control, "bicycle control (delta, Fx)", 2)
    ref = as_batch(reference, "path reference (V, kappa)", 2)
    lead, arrays = broadcast_batch({"state": q, "control": u, "reference": ref})
    n = int(np.prod(lead)) if lead else 1
    qf, uf, rf = (np.ascontiguousarray(np.broadcast_to(a, (n, a.shape[1]))) for a in arrays)
    if low_speed is None:
        check_positive(qf[:, 1], "path state Ux")
    elif not (qf[:, 1] >= 0).all():
        raise ValueError("path state Ux must be >= 0 m/s (the low-speed model does not reverse)")
    f, a_mat, b_mat = _path_jacobian_batch(qf, uf, rf, params.packed(), bool(steer_terms), packed_blend(low_speed))
    return f.reshape(lead + (6,)), a_mat.reshape(lead + (6, 6)), b_mat.reshape(lead + (6, 2))


def body_control_jacobian(ux: float, uy: float, r: float, control, params: VehicleParams = X1,
                          steer_terms: bool = True) -> np.ndarray:
    """d(dUx, dUy, dr)/d(delta, Fx) (3, 2) at one state: the u_R-dependence of the relative dynamics."""
    u = as_batch(control, "robot control (delta, Fx)", 2).reshape(2)
    if not (math.isfinite(ux) and ux > 0):
        raise ValueError(f"Ux must be a finite speed > 0 m/s, got {ux!r}")
    jac = np.empty((3, 5))
    body_accel_jacobian(float(ux), float(uy), float(r), u[0], u[1], params.packed(), bool(steer_terms), jac)
    return jac[:, 3:].copy()
