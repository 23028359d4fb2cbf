"""The robot/human differential game on the relative dynamics: optimal inputs and the Hamiltonian.

    H(x, p) = max_{u_R} min_{u_H} p . f(x, u_R, u_H)          (robot maximises V, human minimises)

f is ``relative_dynamics`` (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r); p = grad V.  H separates:

    H = p0 f0 + p1 f1 - p2 r + min_{u_H} (p2 omega + p5 a) + max_{u_R} (p3 dUx + p4 dUy + p6 dr).

Human (closed form).  With w = omega v (lateral acceleration) the set is the disc a^2 + w^2 <= a_max^2 cut by
a <= a_hi = min(a_drive, P/(m v)) and |w| <= kappa_max v^2 (convex); the minimiser of the linear
objective (p2 / v) w + p5 a is the disc's tangent point when feasible, else an end of one of the
straight edges.  Ties (p2 = 0) give omega = 0, which keeps the game's mirror symmetry.

Robot.  For a fixed steering angle and a fixed sign of Fx the objective is linear in (Fx, Fyf, Fyr), and
each lateral axle force is a non-decreasing function of its friction headroom Fy_max(Fx) (the Fiala force
at fixed slip rises with Fy_max, slope in [0, 1]).  Over an interval [F1, F2] the headroom's range is
exact (Fy_max^2 is quadratic in Fx), which gives a rigorous upper bound of the objective there.
Branch and bound over Fx with that bound returns the best force and a certified gap (true max - found
max <= gap).  Without the cos/sin(delta) terms (``steer_terms=False``, the paper's model) the front
force is non-decreasing in delta (alpha_f = atan(z) - delta), so delta* = delta_max sign(p4/m + a p6/Izz)
exactly and the gap bounds the whole maximisation.  With ``steer_terms=True`` delta is sampled
(``N_DELTA`` values, then a golden-section refinement around the best) and no certificate is claimed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..validation import as_batch, broadcast_batch
from ..vehicles.bicycle import front_slip_tan, resistance
from ..vehicles.low_speed import NO_BLEND, POWER_SPEED_FLOOR, blend_weight, kinematic_accel, low_speed_accel
from ..vehicles.params import (P_A, P_B, P_BRAKE_FRONT, P_CAF, P_CAR, P_FX_MAX, P_FX_MIN,
                               P_G, P_H, P_IZZ, P_M, P_MU, P_P_MAX, X1, X1_HUMAN, HumanLimits, VehicleParams)
from ..vehicles.tires import fiala_force_tan
from .relative_dynamics import relative_dynamics_scalar

V_MIN = 1e-6
"""Human speeds below this [m/s] are treated as this (as ``clip_human_kernel`` does)."""
N_DELTA = 41
"""Steering samples of the ``steer_terms=True`` search."""
FX_INTERVALS = 24
"""Initial Fx intervals of the branch and bound (brake side 3/4, drive side 1/4)."""
GAP_TOL = 1e-3
"""Branch-and-bound stops when the certified gap <= GAP_TOL (|p3| + |p4| + |p6|)."""
MAX_SPLITS = 200


# ---------------------------------------------------------------------------------------------- human
@njit(cache=True, inline="always")  # shared with the solver's fastmath kernels (``_numba_cache``: fastmath callers)
def human_input_kernel(p2, p5, v, lim):
    """argmin of p2 omega + p5 a over the human's input set at speed v; ``lim`` is ``HumanLimits.packed()``."""
    v = max(v, V_MIN)
    radius = lim[0]
    a_hi = min(lim[1], lim[2] / v)
    w_max = lim[3] * v * v
    cw = p2 / v
    ca = p5
    norm = math.sqrt(cw * cw + ca * ca)
    if norm == 0.0:
        return 0.0, min(0.0, a_hi)
    tw = -radius * cw / norm
    ta = -radius * ca / norm
    if abs(tw) <= w_max and ta <= a_hi:
        return tw / v, ta
    sgn = 0.0 if cw == 0.0 else math.copysign(1.0, cw)
    best_w, best_a, best = 0.0, 0.0, math.inf
    if a_hi <= radius:  # edge a = a_hi
        w = -sgn * min(w_max, math.sqrt(radius * radius - a_hi * a_hi))
        best_w, best_a, best = w, a_hi, cw * w + ca * a_hi
    if w_max <= radius:  # edge w = -sign(cw) w_max (the other side is never better)
        w = -(1.0 if sgn == 0.0 else sgn) * w_max
        h = math.sqrt(radius * radius - w_max * w_max)
        a = -h if ca > 0.0 else min(a_hi, h)
        val = cw * w + ca * a
        if val < best:
            best_w, best_a, best = w, a, val
    return best_w / v, best_a


# ---------------------------------------------------------------------------------------------- robot
@njit(cache=True)
def headroom_range(f1, f2, front, p):
    """Exact range (Ymin, Ymax) of the axle's Fy_max = sqrt((mu Fz)^2 - Fx_axle^2)_+ over Fx in [f1, f2]
    (an interval on one side of Fx = 0)."""
    wheelbase = p[P_A] + p[P_B]
    weight = p[P_M] * p[P_G]
    if front:
        c0, c1 = weight * p[P_B] / wheelbase, -p[P_H] / wheelbase
        share = p[P_BRAKE_FRONT] if f1 + f2 < 0.0 else 0.0
    else:
        c0, c1 = weight * p[P_A] / wheelbase, p[P_H] / wheelbase
        share = 1.0 - p[P_BRAKE_FRONT] if f1 + f2 < 0.0 else 1.0
    mu = p[P_MU]
    q1 = (mu * (c0 + c1 * f1)) ** 2 - (share * f1) ** 2
    q2 = (mu * (c0 + c1 * f2)) ** 2 - (share * f2) ** 2
    qlo, qhi = min(q1, q2), max(q1, q2)
    den = share * share - mu * mu * c1 * c1
    if den != 0.0:
        fs = mu * mu * c1 * c0 / den
        if f1 < fs < f2:
            qs = (mu * (c0 + c1 * fs)) ** 2 - (share * fs) ** 2
            qlo, qhi = min(qlo, qs), max(qhi, qs)
    if min(c0 + c1 * f1, c0 + c1 * f2) <= 0.0:
        qlo = 0.0
    return math.sqrt(max(qlo, 0.0)), math.sqrt(max(qhi, 0.0))


@njit(cache=True)
def _robot_objective(p3, p4, p6, ux, uy, r, delta, fx, p, steer_terms, ls):
    dux, duy, dr = low_speed_accel(ux, uy, r, delta, fx, p, steer_terms, ls)
    return p3 * dux + p4 * duy + p6 * dr


@njit(cache=True)
def _kinematic_objective(p3, p4, p6, ux, uy, r, delta, fx, p, ls):
    dux, duy, dr = kinematic_accel(ux, uy, r, delta, fx, p, ls[2])
    return p3 * dux + p4 * duy + p6 * dr


@njit(cache=True)
def _blended_bound(p3, p4, p6, ux, uy, r, delta, f1, f2, j1, j2, tf, tr, p, steer_terms, ls):
    """Upper bound over Fx in [f1, f2] of the low-speed form's objective w J_dyn + (1 - w) J_kin
    (``vehicles.low_speed``; j1, j2 its end values): w times ``_interval_bound`` of J_dyn plus (1 - w) times
    the maximum of J_kin, which is linear in Fx but for the no-reversing kink at Ux <= 0 (net force 0), so
    its maximum lies at an end or the kink.  At w = 1 (no blend) exactly ``_interval_bound``."""
    w = blend_weight(ux, ls[0], ls[1])
    if w >= 1.0:
        return _interval_bound(p3, p4, p6, ux, uy, r, delta, f1, f2, j1, j2, tf, tr, p, steer_terms)
    kin = max(_kinematic_objective(p3, p4, p6, ux, uy, r, delta, f1, p, ls),
              _kinematic_objective(p3, p4, p6, ux, uy, r, delta, f2, p, ls))
    kink = resistance(max(ux, 0.0), p)
    if ux <= 0.0 and f1 < kink < f2:
        kin = max(kin, _kinematic_objective(p3, p4, p6, ux, uy, r, delta, kink, p, ls))
    if w <= 0.0:
        return kin
    d1 = _robot_objective(p3, p4, p6, ux, uy, r, delta, f1, p, steer_terms, NO_BLEND)
    d2 = _robot_objective(p3, p4, p6, ux, uy, r, delta, f2, p, steer_terms, NO_BLEND)
    return w * _interval_bound(p3, p4, p6, ux, uy, r, delta, f1, f2, d1, d2, tf, tr, p, steer_terms) + (1.0 - w) * kin


@njit(cache=True)
def _interval_bound(p3, p4, p6, ux, uy, r, delta, f1, f2, j1, j2, tf, tr, p, steer_terms):
    """Upper bound of the robot objective over Fx in [f1, f2] (same sign) at fixed delta, given its end
    values j1, j2.  J = a_F Fx + a_f Fyf + a_r Fyr + const there, so J <= const + max a_F Fx + max a_f Fyf
    + max a_r Fyr, and also J <= max(j1, j2) + |a_f| range(Fyf) + |a_r| range(Fyr) (a_F Fx is linear)."""
    m, izz = p[P_M], p[P_IZZ]
    sf = p[P_BRAKE_FRONT] if f1 + f2 < 0.0 else 0.0
    c, s = (math.cos(delta), math.sin(delta)) if steer_terms else (1.0, 0.0)
    kf = p4 / m + p6 * p[P_A] / izz  # weight of the front lateral-direction force
    kr = p4 / m - p6 * p[P_B] / izz
    a_fx = p3 * (sf * c + (1.0 - sf)) / m + kf * sf * s
    a_f = -p3 * s / m + kf * c
    const = p3 * (-resistance(ux, p) / m + r * uy) - p4 * r * ux
    lo_f, hi_f = headroom_range(f1, f2, True, p)
    lo_r, hi_r = headroom_range(f1, f2, False, p)
    mu = p[P_MU]
    fyf_lo = fiala_force_tan(tf, lo_f / mu, 0.0, p[P_CAF], mu)
    fyf_hi = fiala_force_tan(tf, hi_f / mu, 0.0, p[P_CAF], mu)
    fyr_lo = fiala_force_tan(tr, lo_r / mu, 0.0, p[P_CAR], mu)
    fyr_hi = fiala_force_tan(tr, hi_r / mu, 0.0, p[P_CAR], mu)
    box = (const + max(a_fx * f1, a_fx * f2) + max(a_f * fyf_lo, a_f * fyf_hi)
           + max(kr * fyr_lo, kr * fyr_hi))
    chord = max(j1, j2) + abs(a_f) * abs(fyf_hi - fyf_lo) + abs(kr) * abs(fyr_hi - fyr_lo)
    return min(box, chord)


@njit(cache=True)
def fx_branch_and_bound(p3, p4, p6, ux, uy, r, delta, p, steer_terms, tol, ls):
    """max over Fx in [fx_min, min(fx_max, P / max(Ux, POWER_SPEED_FLOOR))] of p3 dUx + p4 dUy + p6 dr at fixed
    delta, the accelerations of ``vehicles.low_speed.low_speed_accel`` with the packed blend ``ls``
    (``NO_BLEND``: the dynamic bicycle).

    Returns (Fx*, objective at Fx*, certified gap >= true max - objective)."""
    f_lo = p[P_FX_MIN]
    f_hi = min(p[P_FX_MAX], p[P_P_MAX] / max(ux, POWER_SPEED_FLOOR))
    tf, tr = 0.0, 0.0  # slip tangents: only where the dynamic model enters (w > 0, so Ux > 0)
    if blend_weight(ux, ls[0], ls[1]) > 0.0:
        tf = front_slip_tan(ux, uy, r, delta, p)
        tr = (uy - p[P_B] * r) / ux
    n_brake = (3 * FX_INTERVALS) // 4 if f_hi > 0.0 else FX_INTERVALS
    n_drive = FX_INTERVALS - n_brake
    cap = FX_INTERVALS + 2 * MAX_SPLITS
    lo = np.empty(cap)
    hi = np.empty(cap)
    ub = np.empty(cap)
    top = min(f_hi, 0.0)
    for i in range(n_brake):
        lo[i] = f_lo + (top - f_lo) * i / n_brake
        hi[i] = f_lo + (top - f_lo) * (i + 1) / n_brake
    for i in range(n_drive):
        lo[n_brake + i] = f_hi * i / n_drive
        hi[n_brake + i] = f_hi * (i + 1) / n_drive
    jl = np.empty(cap)
    jh = np.empty(cap)
    n = FX_INTERVALS
    best_f, best = f_lo, -math.inf
    for i in range(n):
        jl[i] = _robot_objective(p3, p4, p6, ux, uy, r, delta, lo[i], p, steer_terms, ls)
        jh[i] = _robot_objective(p3, p4, p6, ux, uy, r, delta, hi[i], p, steer_terms, ls)
        for f, val in ((lo[i], jl[i]), (hi[i], jh[i])):
            if val > best:
                best, best_f = val, f
        ub[i] = _blended_bound(p3, p4, p6, ux, uy, r, delta, lo[i], hi[i], jl[i], jh[i], tf, tr, p, steer_terms, ls)
    for _ in range(MAX_SPLITS):
        j = 0
        for i in range(1, n):
            if ub[i] > ub[j]:
                j = i
        if ub[j] - best <= tol:
            break
        mid = 0.5 * (lo[j] + hi[j])
        val = _robot_objective(p3, p4, p6, ux, uy, r, delta, mid, p, steer_terms, ls)
        if val > best:
            best, best_f = val, mid
        lo[n], hi[n], jl[n], jh[n] = mid, hi[j], val, jh[j]
        hi[j], jh[j] = mid, val
        ub[j] = _blended_bound(p3, p4, p6, ux, uy, r, delta, lo[j], hi[j], jl[j], jh[j], tf, tr, p, steer_terms, ls)
        ub[n] = _blended_bound(p3, p4, p6, ux, uy, r, delta, lo[n], hi[n], jl[n], jh[n], tf, tr, p, steer_terms, ls)
        n += 1
    gap = -math.inf
    for i in range(n):
        gap = max(gap, ub[i] - best)
    return best_f, best, max(gap, 0.0)


@njit(cache=True)
def robot_input_kernel(p3, p4, p6, ux, uy, r, p, delta_max, steer_terms, tol, ls):
    """argmax over (delta, Fx) of p3 dUx + p4 dUy + p6 dr (the accelerations of ``fx_branch_and_bound``);
    returns (delta, Fx, objective, gap)."""
    if not steer_terms:
        kf = p4 / p[P_M] + p6 * p[P_A] / p[P_IZZ]
        delta = 0.0 if kf == 0.0 else math.copysign(delta_max, kf)
        fx, val, gap = fx_branch_and_bound(p3, p4, p6, ux, uy, r, delta, p, steer_terms, tol, ls)
        return delta, fx, val, gap
    best_d, best_f, best, best_gap = 0.0, 0.0, -math.inf, 0.0
    step = 2.0 * delta_max / (N_DELTA - 1)
    for i in range(N_DELTA):
        d = -delta_max + step * i
        fx, val, gap = fx_branch_and_bound(p3, p4, p6, ux, uy, r, d, p, steer_terms, tol, ls)
        if val > best:
            best_d, best_f, best, best_gap = d, fx, val, gap
    a, b = max(best_d - step, -delta_max), min(best_d + step, delta_max)
    golden = 0.5 * (math.sqrt(5.0) - 1.0)
    for _ in range(20):
        d1 = b - golden * (b - a)
        d2 = a + golden * (b - a)
        f1, v1, g1 = fx_branch_and_bound(p3, p4, p6, ux, uy, r, d1, p, steer_terms, tol, ls)
        f2, v2, g2 = fx_branch_and_bound(p3, p4, p6, ux, uy, r, d2, p, steer_terms, tol, ls)
        if v1 > best:
            best_d, best_f, best, best_gap = d1, f1, v1, g1
        if v2 > best:
            best_d, best_f, best, best_gap = d2, f2, v2, g2
        if v1 >= v2:
            b = d2
        else:
            a = d1
    return best_d, best_f, best, best_gap


# ---------------------------------------------------------------------------------------------- batch
@njit(cache=True)
def _game_kernel(g, x, p, lim, delta_max, steer_terms, tol):
    n = max(g.shape[0], x.shape[0])
    out = np.empty((n, 6))  # delta, fx, omega, a, H, gap
    for k in range(n):
        i = k if g.shape[0] > 1 else 0
        j = k if x.shape[0] > 1 else 0
        ux, uy, vh, r = x[j, 3], x[j, 4], x[j, 5], x[j, 6]
        delta, fx, _, gap = robot_input_kernel(g[i, 3], g[i, 4], g[i, 6], ux, uy, r, p, delta_max,
                                               steer_terms, tol * (abs(g[i, 3]) + abs(g[i, 4]) + abs(g[i, 6])),
                                               NO_BLEND)
        omega, a = human_input_kernel(g[i, 2], g[i, 5], vh, lim)
        f = relative_dynamics_scalar(x[j, 0], x[j, 1], x[j, 2], ux, uy, vh, r, delta, fx, omega, a, p,
                                     steer_terms, NO_BLEND)
        h = 0.0
        for c in range(7):
            h += g[i, c] * f[c]
        out[k, 0], out[k, 1], out[k, 2], out[k, 3], out[k, 4], out[k, 5] = delta, fx, omega, a, h, gap
    return out


@dataclass(frozen=True)
class GameSolution:
    """Saddle-point inputs and Hamiltonian at a batch of (gradient, state) pairs."""

    robot: np.ndarray
    """u_R* = (delta [rad], Fx [N]), shape (..., 2)."""
    human: np.ndarray
    """u_H* = (omega [rad/s], a [m/s^2]), shape (..., 2)."""
    hamiltonian: np.ndarray
    """H = p . f(x, u_R*, u_H*), shape (...)."""
    gap: np.ndarray
    """Certified bound on (true max over u_R) - found max (steer_terms=False); sampled search otherwise."""


def game_batches(grad, x, params, limits, tol, width: int, state: str,
                 standstill: bool = False) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
    """Validated (batch shape, grad rows, state rows) of a point-wise game with ``width`` states (Ux > 0, or
    >= 0 with ``standstill``: a game with the low-speed form)."""
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
    if not isinstance(limits, HumanLimits):
        raise ValueError(f"limits must be a HumanLimits, got {type(limits).__name__}")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise ValueError(f"tol must be > 0, got {tol!r}")
    g = as_batch(grad, f"value gradient grad V (..., {width})", width)
    xs = as_batch(x, state, width)
    lead, (gf, xf) = broadcast_batch({"grad": g, "x": xs})
    if xf.size and not ((xf[:, 3] >= 0) if standstill else (xf[:, 3] > 0)).all():
        need = ">= 0 m/s (the low-speed form does not reverse)" if standstill else "> 0 m/s (slip angles divide by it)"
        raise ValueError(f"{state.split(' (')[0]} Ux must be {need}; min is {xf[:, 3].min()!r}")
    return lead, gf, xf


def game_solution(out: np.ndarray, lead: tuple[int, ...], single: bool) -> GameSolution:
    """``GameSolution`` from kernel rows (robot 2, human 2, H, gap) over the batch shape ``lead``."""
    if single:
        out = np.broadcast_to(out, (int(np.prod(lead, dtype=np.int64)), 6))
    out = out.reshape(lead + (6,))
    return GameSolution(robot=out[..., 0:2].copy(), human=out[..., 2:4].copy(), hamiltonian=out[..., 4].copy(),
                        gap=out[..., 5].copy())


def solve_game(grad, x_rel, params: VehicleParams = X1, limits: HumanLimits = X1_HUMAN,
               steer_terms: bool = False, tol: float = GAP_TOL) -> GameSolution:
    """u_R* = argmax_uR min_uH grad . f, u_H* = argmin_uH grad . f and H, broadcasting grad and x_rel (..., 7)."""
    lead, gf, xf = game_batches(grad, x_rel, params, limits, tol, 7,
                                "relative state (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r)")
    out = _game_kernel(gf, xf, params.packed(), limits.packed(), float(params.delta_max), bool(steer_terms),
                       float(tol))
    return game_solution(out, lead, gf.shape[0] == 1 and xf.shape[0] == 1)


def worst_case_human_input(grad, x_rel, limits: HumanLimits = X1_HUMAN) -> np.ndarray:
    """u_H* = (omega, a) (..., 2) = argmin over the human's input set of grad[..., 2] omega + grad[..., 5] a."""
    if not isinstance(limits, HumanLimits):
        raise ValueError(f"limits must be a HumanLimits, got {type(limits).__name__}")
    g = as_batch(grad, "value gradient grad V (..., 7)", 7)
    x = as_batch(x_rel, "relative state (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r)", 7)
    lead, (gf, xf) = broadcast_batch({"grad": g, "x_rel": x})
    out = _human_batch(gf, xf, limits.packed())
    if out.shape[0] == 1:
        out = np.broadcast_to(out, (int(np.prod(lead, dtype=np.int64)), 2)).copy()
    return out.reshape(lead + (2,))


@njit(cache=True)
def _human_batch(g, x, lim):
    n = max(g.shape[0], x.shape[0])
    out = np.empty((n, 2))
    for k in range(n):
        i = k if g.shape[0] > 1 else 0
        j = k if x.shape[0] > 1 else 0
        out[k, 0], out[k, 1] = human_input_kernel(g[i, 2], g[i, 5], x[j, 5], lim)
    return out


def optimal_robot_input(grad, x_rel, params: VehicleParams = X1, limits: HumanLimits = X1_HUMAN,
                        steer_terms: bool = False) -> np.ndarray:
    """u_R* = (delta, Fx) (..., 2) = argmax over |delta| <= delta_max, fx_min <= Fx <= min(fx_max, P/Ux)
    of min_uH grad . f (the human's term does not depend on u_R, so this is argmax grad . f's robot part)."""
    return solve_game(grad, x_rel, params, limits, steer_terms).robot


def hamiltonian(grad, x_rel, params: VehicleParams = X1, limits: HumanLimits = X1_HUMAN,
                steer_terms: bool = False) -> np.ndarray:
    """H(x, p) = max_uR min_uH p . f(x, u_R, u_H), shape (...)."""
    return solve_game(grad, x_rel, params, limits, steer_terms).hamiltonian
