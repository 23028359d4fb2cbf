"""The linearised HJI safety constraint of Leung et al. (section "The MPC+HJI Tracking Controller").

At the current relative state x and applied robot control u_R, with the worst-case human input u_H*:

    M = grad V . df/du_R (x, u_R, u_H*),     b = grad V . f(x, u_R, u_H*) - M u_R,

and the MPC adds M u_j + b >= -sigma_HJI.  u_R enters the relative dynamics only through the robot's
body accelerations (dUx, dUy, dr), so M = (dV/dUx, dV/dUy, dV/dr) . d(dUx, dUy, dr)/d(delta, Fx), taken
from the exact Jacobian of the model given (params, steer_terms).

SafeMPC passes the robot's own model (its ``params`` and ``MPCSettings.steer_terms``: the dynamic bicycle
with the cos/sin(delta) terms, as the plant), not the game's: the row asks that V not fall along the
motion the robot will really make.  The games were solved without the steering terms (the paper's model),
and V's gradient read through that model credited the robot with gains the plant does not make (issue
14: braking at -11.6 kN with 0.22 rad of steering, the front brake force, turned with the wheels, pushes
the nose back against the turn; over the first 1.2 s of the adversarial acceptance seed 1 the game-model
row held while V fell at 0.2-0.3 m/s, into a collision; with the robot's model the row kept V at 0.34-0.37).
On a V whose game plays the robot's low-speed form (``SlewGame.low_speed``, Ux down to 0) the rows take the
plant's low-speed form too, at the true Ux: below 3 m/s the dynamic bicycle read at Ux >= 1 m/s
(``inputs.model_states``) credited a crawling robot with slip and yaw the kinematic plant does not make
(issue 14, the demo's adversarial seed 10: both cars stopped 0.8 m apart at V = 0.6, the row held while the
robot drove off into the human and V fell to -0.3).  On the paper's box (from 1 m/s) the rows keep the
dynamic model read at the floor.

On the 8-D slew game's V (``reachability.slew_game``: x = (x_rel, delta), u_R = (delta_dot, Fx)) the row is
grad V . f8 = g_7 delta_dot + g_0..6 . f(x, delta, Fx, u_H*) >= -sigma_HJI at the state's steering angle
delta_0, with M_Fx and b_7 = g . f - M_Fx Fx_0 as above.  The MPC's inputs are steering angles: the rate
from delta_0 to u_j over tau_j (the control period plus j short steps) is delta_dot_j = (delta_j -
delta_0) / tau_j, so row j is (g_7 / tau_j) delta_j + M_Fx Fx_j >= -b_7 + g_7 delta_0 / tau_j
(``slew_step_rows``); its reachable box, |delta_dot| <= delta_rate_max, is the slew box of the 7-D rows.

The look-ahead trigger (``MPCSettings.hji_lead``) reads H = max M u + b over row 0's reachable box
(``best_rate_kernel``): the best dV/dt within one period, the Hamiltonian linearised at the applied control.
``RowModel`` holds what SafeMPC and the switching baseline read the rows and H with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..reachability.game import human_input_kernel
from ..reachability.relative_dynamics import relative_dynamics_scalar
from ..validation import as_batch
from ..vehicles.actuators import drive_force_limit
from ..vehicles.low_speed import NO_BLEND, packed_blend
from ..vehicles.params import X1, VehicleParams
from .inputs import MODEL_UX_FLOOR, critical_mask, value_dim
from .linearize import low_speed_jacobian
from .settings import MPCSettings


@njit(cache=True)
def _row(x, g, omega, accel, u_r, p, steer_terms, jac, ls):
    """(M_delta, M_Fx, b) for one state x (7,), gradient g (7,) and human input (omega, accel); the robot's
    accelerations in the low-speed blend ``ls`` (``NO_BLEND``: the dynamic bicycle), with the plant's
    standstill hold; ``jac`` is (2, 3, 5) scratch."""
    f = relative_dynamics_scalar(x[0], x[1], x[2], x[3], x[4], x[5], x[6], u_r[0], u_r[1], omega, accel, p,
                                 steer_terms, ls)
    low_speed_jacobian(x[3], x[4], x[6], u_r[0], u_r[1], p, steer_terms, ls, True, jac[0], jac[1])
    jac = jac[0]
    m0 = g[3] * jac[0, 3] + g[4] * jac[1, 3] + g[6] * jac[2, 3]
    m1 = g[3] * jac[0, 4] + g[4] * jac[1, 4] + g[6] * jac[2, 4]
    gf = 0.0
    for i in range(7):
        gf += g[i] * f[i]
    return m0, m1, gf - m0 * u_r[0] - m1 * u_r[1]


@njit(cache=True)
def hji_rows_kernel(x_rel, grad, u_h, u_r, p, steer_terms, m_out, b_out):
    """M (k, 2) and b (k,) for k (state, gradient, human input) triples and one robot control u_r (2,)."""
    jac = np.empty((2, 3, 5))
    for k in range(x_rel.shape[0]):
        m_out[k, 0], m_out[k, 1], b_out[k] = _row(x_rel[k], grad[k], u_h[k, 0], u_h[k, 1], u_r, p, steer_terms, jac,
                                                  NO_BLEND)


@njit(cache=True)
def worst_case_rows_kernel(x_rel, grad, u_r, p, lim, steer_terms, m_out, b_out):
    """As ``hji_rows_kernel`` with u_H* = ``reachability.game.human_input_kernel`` (the kernel behind
    ``worst_case_human_input``); ``lim`` is ``HumanLimits.packed()``."""
    jac = np.empty((2, 3, 5))
    for k in range(x_rel.shape[0]):
        g = grad[k]
        omega, accel = human_input_kernel(g[2], g[5], x_rel[k, 5], lim)
        m_out[k, 0], m_out[k, 1], b_out[k] = _row(x_rel[k], g, omega, accel, u_r, p, steer_terms, jac, NO_BLEND)


def step_rows(m, b, n_j):
    """The 7-D rows on each of the first n_j inputs: (M_ij = M_i (k, n_j, 2), need_ij = -b_i (k, n_j))."""
    return np.repeat(m[:, None, :], n_j, axis=1), np.repeat(-b[:, None], n_j, axis=1)


@njit(cache=True)
def _slew_row(m0, m1, b, g7, delta0, tau_j):
    """(M_delta, M_Fx, need) of the 8-D row at rate time tau_j from the 7-D (M, b) (module docstring)."""
    rate_coef = g7 / tau_j
    return rate_coef, m1, -(b + m0 * delta0) + rate_coef * delta0


@njit(cache=True)
def _slew_rows_kernel(m, b, g7, delta0, tau, mj, need):
    for i in range(m.shape[0]):
        for j in range(tau.shape[0]):
            mj[i, j, 0], mj[i, j, 1], need[i, j] = _slew_row(m[i, 0], m[i, 1], b[i], g7[i], delta0, tau[j])


def slew_step_rows(m, b, g7, delta0, tau):
    """The 8-D rows (module docstring) from the 7-D (M, b) at steering angle ``delta0``, dV/d delta ``g7``
    (k,) and the rate times ``tau`` (n_j,): (M_ij (k, n_j, 2), need_ij (k, n_j))."""
    m, b, g7, tau = (np.ascontiguousarray(a, dtype=float) for a in (m, b, g7, tau))
    mj, need = np.empty((m.shape[0], tau.size, 2)), np.empty((m.shape[0], tau.size))
    _slew_rows_kernel(m, b, g7, float(delta0), tau, mj, need)
    return mj, need


@njit(cache=True)
def _best(m_d, m_f, u_r, reach_j, d_max, fx_min, fx_hi):
    """max M_ij u over the inputs reachable by step j (``capped_rows_kernel``'s box)."""
    d_lo = max(-d_max, u_r[0] - reach_j)
    d_hi = min(d_max, u_r[0] + reach_j)
    return max(m_d * d_lo, m_d * d_hi) + max(m_f * fx_min, m_f * fx_hi)


@njit(cache=True)
def _capped(m_d, m_f, need, u_r, reach_j, d_max, fx_min, fx_hi, fraction):
    """The capped bound of one row (``capped_rows_kernel``)."""
    now = m_d * u_r[0] + m_f * u_r[1]
    return min(need, now + fraction * (_best(m_d, m_f, u_r, reach_j, d_max, fx_min, fx_hi) - now))


@njit(cache=True)
def capped_rows_kernel(m, need, u_r, reach, d_max, fx_min, fx_hi, fraction, m_rows, lower_rows, shortfall):
    """Fill the rows of k humans for steps j < n_j = reach.size: m_rows[n_j i + j] = M_ij (``m`` (k, n_j, 2))
    and, with need_ij the row's bound (-b_i on the 7-D V),

        lower_rows[n_j i + j] = min(need_ij, M_ij u_r + fraction (best_ij - M_ij u_r)),
        best_ij = max M_ij u over delta in [max(-d_max, delta_r - reach_j), min(d_max, delta_r + reach_j)],
                  Fx in [fx_min, fx_hi] (a box: each term at one of its ends),

    with shortfall[i] = max_j (need_ij - lower_ij) >= 0 (how far the bound lay beyond the cap)."""
    n_j = reach.shape[0]
    for i in range(m.shape[0]):
        short = 0.0
        for j in range(n_j):
            low = _capped(m[i, j, 0], m[i, j, 1], need[i, j], u_r, reach[j], d_max, fx_min, fx_hi, fraction)
            m_rows[n_j * i + j, 0] = m[i, j, 0]
            m_rows[n_j * i + j, 1] = m[i, j, 1]
            lower_rows[n_j * i + j] = low
            short = max(short, need[i, j] - low)
        shortfall[i] = short


@njit(cache=True)
def _pair_row(x_rel, grad, h, u_r, p, lim, steer_terms, ux_floor, ls):
    """(M_delta, M_Fx, b) of the 7-D row of human h against its worst-case input, at x_rel[h, :7] read at
    Ux >= ``ux_floor`` as ``inputs.model_states`` does (Ux, Uy, r scaled together)."""
    x, g, jac = np.empty(7), np.empty(7), np.empty((2, 3, 5))
    for c in range(7):
        x[c] = x_rel[h, c]
        g[c] = grad[h, c]
    if x[3] < ux_floor:  # the same motion at the floor's speed (``inputs.model_states``)
        scale = ux_floor / x[3] if x[3] > 0.0 else 1.0
        x[4] *= scale
        x[6] *= scale
        x[3] = ux_floor
    omega, accel = human_input_kernel(g[2], g[5], x[5], lim)
    return _row(x, g, omega, accel, u_r, p, steer_terms, jac, ls)


@njit(cache=True)
def _step_row(m0, m1, b, slew, g7, delta0, tau_j):
    """(M_delta, M_Fx, need) of row j: the 7-D (M, -b), or on the 8-D V ``_slew_row``."""
    if slew:
        return _slew_row(m0, m1, b, g7, delta0, tau_j)
    return m0, m1, -b


@njit(cache=True)
def safety_rows_kernel(x_rel, grad, idx, u_r, p, lim, steer_terms, slew, tau, reach, d_max, fx_min, fx_hi, fraction,
                       ux_floor, ls, force_only, m_rows, lower_rows, shortfall):
    """The capped rows of the humans ``idx`` in one call, as ``capped_rows_kernel`` of ``step_rows`` (7-D) or
    ``slew_step_rows`` (``slew``: 8-D, dV/d delta = grad[:, 7], delta0 = u_r[0]) of ``worst_case_rows_kernel``
    at x_rel[:, :7] read at Ux >= ``ux_floor`` as ``inputs.model_states`` does (Ux, Uy, r scaled together), the
    robot's accelerations in the low-speed blend ``ls``; slot i holds human idx[i].  A slot with
    ``force_only[i]`` acts through Fx alone: its row is read with the steering held at delta_r (M_delta = 0,
    need - M_delta delta_r, capped over the Fx range only; ``MPCSettings.traffic_force_only``)."""
    n_j = reach.shape[0]
    for i in range(idx.shape[0]):
        h = idx[i]
        m0, m1, b = _pair_row(x_rel, grad, h, u_r, p, lim, steer_terms, ux_floor, ls)
        short = 0.0
        for j in range(n_j):
            m_d, m_f, need = _step_row(m0, m1, b, slew, grad[h, 7] if slew else 0.0, u_r[0], tau[j])
            reach_j = reach[j]
            if force_only[i]:
                need -= m_d * u_r[0]
                m_d, reach_j = 0.0, 0.0
            low = _capped(m_d, m_f, need, u_r, reach_j, d_max, fx_min, fx_hi, fraction)
            m_rows[n_j * i + j, 0] = m_d
            m_rows[n_j * i + j, 1] = m_f
            lower_rows[n_j * i + j] = low
            short = max(short, need - low)
        shortfall[i] = short


@njit(cache=True)
def best_rate_kernel(x_rel, grad, idx, u_r, p, lim, steer_terms, slew, tau0, reach0, d_max, fx_min, fx_hi, ux_floor,
                     ls, out):
    """out[i] = the best dV/dt [m/s] the robot can reach within one period against human idx[i]'s worst-case
    input: max M u + b over the first row's reachable box (``safety_rows_kernel``'s row j = 0, rate time
    ``tau0``, steering reach ``reach0``), i.e. the Hamiltonian max_u min_d grad V . f linearised at u_r.  On a
    converged V it is >= 0 outside the unsafe set; < 0 means V falls whatever the robot does."""
    for i in range(idx.shape[0]):
        h = idx[i]
        m0, m1, b = _pair_row(x_rel, grad, h, u_r, p, lim, steer_terms, ux_floor, ls)
        m_d, m_f, need = _step_row(m0, m1, b, slew, grad[h, 7] if slew else 0.0, u_r[0], tau0)
        out[i] = _best(m_d, m_f, u_r, reach0, d_max, fx_min, fx_hi) - need


def look_ahead(values, rate, lead: float) -> np.ndarray:
    """V + lead min(0, H) [m] per pair (``MPCSettings.hji_lead``), H = ``rate`` [m/s]; a NaN H (not read) adds 0."""
    return np.asarray(values, dtype=float) + lead * np.minimum(np.nan_to_num(np.asarray(rate, dtype=float), nan=0.0),
                                                               0.0)


@dataclass(frozen=True, eq=False)
class RowModel:
    """How a controller reads the HJI rows of its value function: the robot's own model (``params``, the
    MPC's ``steer_terms``), the human limits V was solved with, 7-D or 8-D (``slew``), the rows' Ux floor
    and low-speed blend (the game's low-speed form at the true Ux where V has one, else the dynamic bicycle
    at Ux >= ``inputs.MODEL_UX_FLOOR``), and per row j < n_hji_steps the rate time tau_j = period + j
    dt_short and the steering reach delta_rate_max tau_j (``SafeMPC``)."""

    params: VehicleParams
    settings: MPCSettings
    packed: np.ndarray
    """``params.packed()``."""
    limits: np.ndarray
    slew: bool
    floor: float
    blend: np.ndarray
    tau: np.ndarray
    reach: np.ndarray

    @classmethod
    def of(cls, value_function, params: VehicleParams, settings: MPCSettings) -> "RowModel":
        low_speed = getattr(value_function, "low_speed", None)
        tau = settings.period + settings.dt_short * np.arange(settings.n_hji_steps)
        return cls(params, settings, params.packed(), value_function.human_limits.packed(),
                   value_dim(value_function) == 8, 0.0 if low_speed is not None else MODEL_UX_FLOOR,
                   packed_blend(low_speed), tau, params.delta_rate_max * tau)

    def fx_hi(self, x_rel: np.ndarray) -> float:
        """The drive-force limit at the robot's speed (``vehicles.actuators``)."""
        return drive_force_limit(self.params, float(x_rel[0, 3]))

    def rows(self, x_rel, grad, idx, u_r, m_rows, lower_rows, force_only=None) -> np.ndarray:
        """``safety_rows_kernel`` of the humans ``idx`` into ``m_rows``, ``lower_rows`` (``force_only`` (idx.size,):
        the slots whose rows act through Fx alone; None: none); returns the shortfalls."""
        p, s = self.params, self.settings
        shortfall = np.empty(idx.size)
        force = np.zeros(idx.size, dtype=np.bool_) if force_only is None else np.asarray(force_only, dtype=np.bool_)
        safety_rows_kernel(x_rel, grad, idx, u_r, self.packed, self.limits, bool(s.steer_terms), self.slew, self.tau,
                           self.reach, p.delta_max, p.fx_min, self.fx_hi(x_rel), s.hji_reach_fraction, self.floor,
                           self.blend, force, m_rows, lower_rows, shortfall)
        return shortfall

    def lead_values(self, values, status, x_rel, grad, u_r, n_designated: int) -> tuple[np.ndarray, np.ndarray]:
        """(V + hji_lead min(0, H), H) per human (``MPCSettings.hji_lead``): H from ``best_rate_kernel`` for the
        designated humans (the first ``n_designated``) with a usable, finite V; V and NaN for the others (the
        traffic keeps the paper's trigger)."""
        p, s = self.params, self.settings
        idx = np.flatnonzero(critical_mask(values[:n_designated], status[:n_designated], math.inf))
        rate = np.full(values.shape, np.nan)
        if idx.size == 0:
            return values, rate
        best = np.empty(idx.size)
        best_rate_kernel(x_rel, grad, idx, u_r, self.packed, self.limits, bool(s.steer_terms), self.slew,
                         float(self.tau[0]), float(self.reach[0]), p.delta_max, p.fx_min, self.fx_hi(x_rel),
                         self.floor, self.blend, best)
        rate[idx] = best
        return look_ahead(values, rate, s.hji_lead), rate


def hji_constraint(x_rel, grad, u_r, u_h, params: VehicleParams = X1, steer_terms: bool = False):
    """(M (k, 2), b (k,)) of the linearised constraint for states ``x_rel`` (k, 7), gradients ``grad``
    (k, 7), worst-case human inputs ``u_h`` (k, 2) and the applied robot control ``u_r`` (delta, Fx)."""
    x = np.ascontiguousarray(as_batch(x_rel, "relative state x_rel", 7).reshape(-1, 7))
    g = np.ascontiguousarray(as_batch(grad, "value gradient", 7).reshape(-1, 7))
    uh = np.ascontiguousarray(as_batch(u_h, "human input u_H", 2).reshape(-1, 2))
    ur = as_batch(u_r, "robot control u_R", 2).reshape(2)
    if not (x.shape[0] == g.shape[0] == uh.shape[0]):
        raise ValueError(f"x_rel, grad and u_h need the same number of rows, got {x.shape[0]}, {g.shape[0]}, "
                         f"{uh.shape[0]}")
    if (x[:, 3] <= 0).any():
        raise ValueError("relative state Ux must be > 0 m/s")
    m = np.empty((x.shape[0], 2))
    b = np.empty(x.shape[0])
    hji_rows_kernel(x, g, uh, ur, params.packed(), bool(steer_terms), m, b)
    return m, b
