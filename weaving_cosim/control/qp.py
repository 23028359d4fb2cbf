"""The tracking QP of Leung et al. (eq. QP) on the path-coordinate bicycle model (in the plant's low-speed form,
``MPCSettings.low_speed``), held in one OSQP instance.

Decision vector z = [q_0 .. q_N (6 each), u~_0 .. u~_N (2 each, normalised), (sigma_beta,k, sigma_r,k) k=1..N,
sigma_HJI (max_humans x n_hji_steps)].  Discretisation, linearised about (qbar_k, ubar_k) with
f ~ fbar_k + A_k (q - qbar_k) + B_k (u - ubar_k) =: A_k q + B_k u + c_k:

    short steps (ZOH, trapezoid):  (I - h/2 A_{k+1}) q_{k+1} - (I + h/2 A_k) q_k - h/2 (B_k + B_{k+1}) u_k
                                   = h/2 (c_k + c_{k+1})          (with c_{k+1} built for input u_k)
    long steps (FOH, trapezoid):   (I - h/2 A_{k+1}) q_{k+1} - (I + h/2 A_k) q_k - h/2 B_k u_k - h/2 B_{k+1} u_{k+1}
                                   = h/2 (c_k + c_{k+1})

Other rows: q_0 = q_now; ux_min <= Ux_k <= ux_max; input bounds (delta_0 also within the slew rate of the
previously applied steering); power limit as the tangent of P / Ux at Ubar = max(Ux_bar, P / Fx_max),
Fx + P/Ubar^2 Ux <= 2 P / Ubar (an under-estimator of P / Ux: conservative, and above fx_min for
Ux < 2 Ubar - fx_min Ubar^2 / P, so a poor Ux_bar cannot make the QP infeasible); slew rate
|delta_k - delta_{k-1}| <= rate h_k; envelope H [Uy, r] - sigma <= G with H = [[1, -b], [-1, b], [0, 1], [0, -1]],
G = (tan(alpha_sl) Ubar, tan(alpha_sl) Ubar, mu g / Ubar, mu g / Ubar), Ubar = max(Ux_bar, ENVELOPE_UX_FLOOR);
slacks >= 0; HJI rows M u_j + sigma_HJI >= -b (inactive slots: zero coefficients, lower bound -inf).  Besides
the paper's cost, a proximal term w_prox sum_k |u~_k - ubar~_k|^2 keeps the single SQP step near its
linearisation point (without it, far from the plan the step jumped into saturated-tire states whose
linearisation made the next QP infeasible).

The sparsity pattern is fixed at construction.  ``qp_layout.Layout`` maps every block to its slice of the
constraint/cost triplet lists and every row group to its row range; the values are refilled in place
each step by one compiled kernel and passed to ``OSQP.update`` in CSC order (never rebuilt).

Preconditioning (``MPCSettings.osqp_steer_reach``): OSQP solves for z' = S^-1 z (P' = S P S, q' = S q,
A' = A S), S = 1 except on the steering of u_0 .. u_{n_hji_steps-1}, where it is the slew reach over one
period in normalised units, delta_rate_max period / delta_scale.  The QP is the same; only ADMM's geometry
changes.  An 8-D HJI row's steering coefficient (g_7 / tau_j) is ~50x its Fx one in normalised units, so
with the row and the slew box of delta_0 both active the feasible set is a wedge of ~1 degree, where ADMM
crept (200-iteration cap on the median such step); in units of the reach the wedge opens to ~60 degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp
from numba import njit

from ..vehicles.low_speed import LowSpeedSettings, packed_blend
from ..vehicles.params import P_FX_MAX, P_FX_MIN, P_G, P_MU, P_P_MAX, VehicleParams
from .linearize import path_jacobian
from .qp_layout import NQ, NU, build_structure
from .settings import MPCSettings

OSQP_SOLVED = ("solved", "solved inaccurate")
OSQP_MAX_ITER = "maximum iterations reached"
ENVELOPE_UX_FLOOR = 1.0
"""[m/s] The envelope's bounds are read at Ux >= this (below it the model is the kinematic bicycle, which has
no slip; G = (tan(alpha_sl) U, mu g / U) would close at a standstill and open without bound)."""


@njit(cache=True)
def assemble_kernel(tau, ref, qbar, ubar, q_now, u_prev, n_short, p, steer_terms, ls, w, a_dyn, a_pow, l, u,
                    p_err, p_udiag, p_uoff, q_lin, rows, var):
    """Fill the step-dependent QP data in place.

    ``ref`` (N+1, 8) trajectory samples at ``tau``; ``qbar`` (N+1, 6), ``ubar`` (N+1, 2) linearisation
    points (SI); ``ls`` the model's low-speed blend (``linearize.path_jacobian``); ``w`` packed weights (see
    ``TrackingQP._weights``); ``rows`` the row starts of (init, dyn, ux, ubound, power, rate, env); ``var`` the offsets (u, envelope slacks, HJI slacks, n_hji).
    Returns whether the linearisation is finite.
    """
    n = tau.shape[0] - 1
    q_ds, q_dpsi, q_e, r_dd, r_df, w_beta, w_r = w[0], w[1], w[2], w[3], w[4], w[5], w[6]
    s_d, s_f, ux_min, ux_max, period, rate = w[7], w[8], w[9], w[10], w[11], w[12]
    d_max, tan_sl, w_hji, w_prox = w[13], w[14], w[15], w[16]
    f = np.empty((n + 1, 6))
    a_m = np.empty((n + 1, 6, 6))
    b_m = np.empty((n + 1, 6, 2))
    work = np.empty((2, 3, 5))
    c = np.empty((n + 1, 6))
    for k in range(n + 1):
        path_jacobian(qbar[k], ubar[k], ref[k, 2], ref[k, 7], p, steer_terms, ls, f[k], a_m[k], b_m[k], work)
    for k in range(n + 1):
        for i in range(6):
            acc = f[k, i]
            for j in range(6):
                acc -= a_m[k, i, j] * qbar[k, j]
            acc -= b_m[k, i, 0] * ubar[k, 0] + b_m[k, i, 1] * ubar[k, 1]
            c[k, i] = acc
    r_dyn = rows[1]
    for k in range(n):
        h = tau[k + 1] - tau[k]
        hh = 0.5 * h
        short = k < n_short
        for i in range(6):
            base = (6 * k + i) * 16
            for j in range(6):
                eye = 1.0 if i == j else 0.0
                a_dyn[base + j] = -(eye + hh * a_m[k, i, j])
                a_dyn[base + 6 + j] = eye - hh * a_m[k + 1, i, j]
            if short:
                a_dyn[base + 12] = -hh * (b_m[k, i, 0] + b_m[k + 1, i, 0]) * s_d
                a_dyn[base + 13] = -hh * (b_m[k, i, 1] + b_m[k + 1, i, 1]) * s_f
                a_dyn[base + 14] = 0.0
                a_dyn[base + 15] = 0.0
            else:
                a_dyn[base + 12] = -hh * b_m[k, i, 0] * s_d
                a_dyn[base + 13] = -hh * b_m[k, i, 1] * s_f
                a_dyn[base + 14] = -hh * b_m[k + 1, i, 0] * s_d
                a_dyn[base + 15] = -hh * b_m[k + 1, i, 1] * s_f
            rhs = hh * (c[k, i] + c[k + 1, i])
            l[r_dyn + 6 * k + i] = rhs
            u[r_dyn + 6 * k + i] = rhs
    for i in range(6):
        l[rows[0] + i] = q_now[i]
        u[rows[0] + i] = q_now[i]
    p_pow = p[P_P_MAX]
    u_corner = p_pow / p[P_FX_MAX]  # below this speed the force limit binds before the power limit
    for k in range(n + 1):
        # tangent of P / Ux at max(Ubar, u_corner): a global under-estimator that stays above fx_min
        ub = max(qbar[k, 1], u_corner)
        if k == 0:
            ub = max(q_now[1], 1e-3)
        a_pow[2 * k + 1] = p_pow / (s_f * ub * ub)
        u[rows[4] + k] = 2.0 * p_pow / (s_f * ub)
        l[rows[4] + k] = -np.inf
        # input bounds
        lo_d, hi_d = -d_max / s_d, d_max / s_d
        if k == 0:
            h0 = period
            lo_d = max(lo_d, (u_prev[0] - rate * h0) / s_d)
            hi_d = min(hi_d, (u_prev[0] + rate * h0) / s_d)
        l[rows[3] + 2 * k] = lo_d
        u[rows[3] + 2 * k] = hi_d
        l[rows[3] + 2 * k + 1] = p[P_FX_MIN] / s_f
        u[rows[3] + 2 * k + 1] = p[P_FX_MAX] / s_f
    for k in range(1, n + 1):
        h = tau[k] - tau[k - 1]
        l[rows[2] + k - 1] = ux_min
        u[rows[2] + k - 1] = ux_max
        l[rows[5] + k - 1] = -rate * h / s_d
        u[rows[5] + k - 1] = rate * h / s_d
        ub = max(qbar[k, 1], ux_min, ENVELOPE_UX_FLOOR)
        g_beta = tan_sl * ub
        g_r = p[P_MU] * p[P_G] / ub
        r0 = rows[6] + 4 * (k - 1)
        for i in range(4):
            l[r0 + i] = -np.inf
        u[r0] = g_beta
        u[r0 + 1] = g_beta
        u[r0 + 2] = g_r
        u[r0 + 3] = g_r
        p_err[3 * (k - 1)] = 2.0 * q_ds * h
        p_err[3 * (k - 1) + 1] = 2.0 * q_dpsi * h
        p_err[3 * (k - 1) + 2] = 2.0 * q_e * h
    # input differences: sum_k r (u_k - u_{k-1})^2 / h_k, k = 0..N, u_{-1} = u_prev, h_0 = period
    for c_i in range(2):
        r_w = r_dd if c_i == 0 else r_df
        for k in range(n + 1):
            h_here = period if k == 0 else tau[k] - tau[k - 1]
            val = 2.0 * r_w / h_here
            if k < n:
                val += 2.0 * r_w / (tau[k + 1] - tau[k])
            p_udiag[2 * k + c_i] = val + 2.0 * w_prox
            if k >= 1:
                p_uoff[2 * (k - 1) + c_i] = -2.0 * r_w / h_here
    q_lin[:] = 0.0
    for k in range(n + 1):  # proximal term w_prox |u~_k - ubar~_k|^2 about the linearisation inputs
        q_lin[var[0] + 2 * k] = -2.0 * w_prox * ubar[k, 0] / s_d
        q_lin[var[0] + 2 * k + 1] = -2.0 * w_prox * ubar[k, 1] / s_f
    q_lin[var[0]] += -2.0 * r_dd / period * u_prev[0] / s_d
    q_lin[var[0] + 1] += -2.0 * r_df / period * u_prev[1] / s_f
    for k in range(1, n + 1):
        h = tau[k] - tau[k - 1]
        q_lin[var[1] + 2 * (k - 1)] = h * w_beta
        q_lin[var[1] + 2 * (k - 1) + 1] = h * w_r
    for i in range(var[3]):
        q_lin[var[2] + i] = w_hji
    return np.isfinite(f).all() and np.isfinite(a_m).all() and np.isfinite(b_m).all()


def rear_slip_limit(params: VehicleParams) -> float:
    """tan(alpha_sl,r) = 3 mu Fzr / C_alpha_r with the static rear load Fzr = m g a / L."""
    fzr = params.mass * params.g * params.a / params.wheelbase
    return 3.0 * params.mu * fzr / params.c_alpha_r


def _csc(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, order: np.ndarray, shape) -> sp.csc_matrix:
    """CSC matrix whose data array is ``vals[order]`` exactly (explicit zeros kept)."""
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=shape[1]))])
    return sp.csc_matrix((vals[order], rows[order], indptr), shape=shape)


@dataclass(frozen=True)
class QPSolution:
    """One OSQP solve: status, iterations, solve time [s] and the horizon in SI units."""

    status: str
    iterations: int
    solve_time: float
    q: np.ndarray
    """(N+1, 6) path states."""
    u: np.ndarray
    """(N+1, 2) controls (delta [rad], Fx [N])."""
    env_slack: np.ndarray
    """(N, 2) envelope slacks (sigma_beta, sigma_r)."""
    hji_slack: np.ndarray
    """(max_humans, n_hji_steps) HJI slacks."""
    ok: bool
    """Solved (or solved inaccurate, or stopped at max_iter with primal residual <= accept_prim_res) and
    finite."""


class TrackingQP:
    """The MPC QP in one OSQP instance, set up on the first ``update`` and updated in place afterwards."""

    def __init__(self, params: VehicleParams, settings: MPCSettings):
        self.params = params
        self.settings = settings
        s = settings
        self.layout, (self._ra, self._ca, vals), (self._rp, self._cp) = build_structure(s, params.b)
        lay = self.layout
        self._a_vals = vals.astype(float)
        self._p_vals = np.zeros(self._rp.size)
        self._q = np.zeros(lay.n_var)
        self._l = np.full(lay.n_con, -np.inf)
        self._u = np.full(lay.n_con, np.inf)
        self._l[slice(*lay.rows["slack"])] = 0.0
        self._scale = np.array([s.delta_scale, s.fx_scale])
        self._weights = np.array([s.q_ds, s.q_dpsi, s.q_e, s.r_ddelta, s.r_dfx, s.w_beta, s.w_r, s.delta_scale,
                                  s.fx_scale, s.ux_min, s.ux_max, s.period, params.delta_rate_max,
                                  params.delta_max, rear_slip_limit(params), s.w_hji, s.w_prox])
        self._rows = np.array([lay.rows[k][0] for k in ("init", "dyn", "ux", "ubound", "power", "rate", "env")])
        self._var = np.array([lay.var_u, lay.var_env_slack, lay.var_hji_slack, lay.n_hji_rows])
        self._packed = params.packed()
        self._blend = packed_blend(LowSpeedSettings() if s.low_speed else None)
        blk = lay.a_blocks
        self._a_dyn = self._a_vals[blk["dyn"]]  # views: the kernel writes straight into the triplet values
        self._a_pow = self._a_vals[blk["power"]]
        self._a_hji = self._a_vals[blk["hji"]].reshape(lay.n_hji_rows, 3)
        pb = lay.p_blocks
        self._p_err, self._p_udiag, self._p_uoff = (self._p_vals[pb[k]] for k in ("err", "udiag", "uoff"))
        self._hji_rows = slice(*lay.rows["hji"])
        self._hji_slacks = slice(lay.var_hji_slack, lay.var_hji_slack + lay.n_hji_rows)
        self._solver = None
        self.n_setups = 0
        """OSQP setups so far (1 after the first step: every later step updates in place)."""
        self.n_updates = 0
        self._x_warm = np.zeros(lay.n_var)
        z_scale = np.ones(lay.n_var)
        if s.osqp_steer_reach:
            z_scale[lay.var_u:lay.var_u + NU * s.n_hji_steps:NU] = params.delta_rate_max * s.period / s.delta_scale
        self._z_scale = z_scale
        """S of the preconditioning (module docstring): OSQP's variables are z / S."""
        self._a_mult = z_scale[self._ca[lay.a_order]]
        self._p_mult = z_scale[self._rp[lay.p_order]] * z_scale[self._cp[lay.p_order]]
        self._dualgap = int(settings.osqp_check_dualgap)
        """OSQP's check_dualgap for the assembled step (``osqp_check_dualgap`` or, with HJI rows, ``_hji``)."""

    def triplets(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, values) of the constraint matrix in construction order (a copy; see ``qp_layout.Layout``)."""
        return self._ra.copy(), self._ca.copy(), self._a_vals.copy()

    def cost(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, values) of the cost matrix P's upper triangle in construction order and q (copies)."""
        return self._rp.copy(), self._cp.copy(), self._p_vals.copy(), self._q.copy()

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(l, u) of the constraint rows (copies)."""
        return self._l.copy(), self._u.copy()

    def assemble(self, tau, ref, qbar, ubar, q_now, u_prev, hji_m, hji_lower, w_prox: float | None = None,
                 hji_weight: np.ndarray | None = None) -> bool:
        """Linearise and refill all step-dependent data in place (same sparsity).

        ``tau`` (N+1,) node times, ``ref`` (N+1, 8) trajectory samples there, ``qbar`` (N+1, 6) and ``ubar``
        (N+1, 2) the linearisation points (SI), ``q_now`` (6,), ``u_prev`` (2,) the applied control,
        ``hji_m`` (n_hji_rows, 2) the HJI row coefficients (per rad, per N) and ``hji_lower`` (n_hji_rows,)
        = -b (-inf for an inactive slot); ``w_prox`` overrides ``settings.w_prox`` for this step;
        ``hji_weight`` (n_hji_rows,) multiplies w_hji on each row's slack (default 1).
        Returns False if the linearisation is not finite.
        """
        self._weights[16] = self.settings.w_prox if w_prox is None else float(w_prox)
        ok = assemble_kernel(tau, ref, qbar, ubar, q_now, u_prev, self.settings.n_short, self._packed,
                             self.settings.steer_terms, self._blend, self._weights, self._a_dyn, self._a_pow, self._l,
                             self._u, self._p_err, self._p_udiag, self._p_uoff, self._q, self._rows, self._var)
        if hji_weight is not None:
            self._q[self._hji_slacks] *= hji_weight
        self._a_hji[:, 0:2] = hji_m * self._scale
        self._l[self._hji_rows] = hji_lower
        s = self.settings
        self._dualgap = int(s.osqp_check_dualgap_hji if np.isfinite(hji_lower).any() else s.osqp_check_dualgap)
        return bool(ok)

    def cap_speed(self, upper: np.ndarray) -> None:
        """After ``assemble``: Ux_k <= min(ux_max, upper[k - 1]) for k = 1..N (the "ux" rows)."""
        rows = slice(*self.layout.rows["ux"])
        np.minimum(self._u[rows], upper, out=self._u[rows])

    def push(self) -> None:
        """Hand the assembled data to OSQP: setup on the first call, in-place update afterwards, with
        OSQP's duality-gap test set for the step (``MPCSettings.osqp_check_dualgap`` / ``_hji``).

        After the setup the updates and solves call the extension object behind ``osqp.OSQP`` (osqp 1.x,
        its ``_solver``) directly: the wrapper's copies, bound clipping and result namespace cost about
        40 us a step, 10 % of a typical step."""
        lay = self.layout
        if self._solver is None:
            s = self.settings
            self._solver = osqp.OSQP()
            self.n_setups += 1
            zs = self._z_scale
            self._solver.setup(_csc(self._rp, self._cp, self._p_vals * zs[self._rp] * zs[self._cp], lay.p_order,
                                    (lay.n_var, lay.n_var)), self._q * zs,
                               _csc(self._ra, self._ca, self._a_vals * zs[self._ca], lay.a_order,
                                    (lay.n_con, lay.n_var)), self._l, self._u, verbose=False, warm_starting=True,
                               polishing=False, eps_abs=s.osqp_eps_abs, eps_rel=s.osqp_eps_rel,
                               max_iter=s.osqp_max_iter, rho=s.osqp_rho, alpha=s.osqp_alpha,
                               scaling=int(s.osqp_scaling), adaptive_rho_interval=s.osqp_adaptive_rho_interval,
                               check_termination=5, check_dualgap=self._dualgap)
            self._ext = self._solver._solver
            self._infinity = float(osqp.constant("OSQP_INFTY"))
            self._l_osqp, self._u_osqp = np.empty(lay.n_con), np.empty(lay.n_con)
        else:
            self.n_updates += 1
            np.maximum(self._l, -self._infinity, out=self._l_osqp)  # OSQP's update takes bounds within +-OSQP_INFTY
            np.minimum(self._u, self._infinity, out=self._u_osqp)
            self._ext.update_data_vec(q=self._q * self._z_scale, l=self._l_osqp, u=self._u_osqp)
            self._ext.update_data_mat(P_x=self._p_vals[lay.p_order] * self._p_mult, P_i=None,
                                      A_x=self._a_vals[lay.a_order] * self._a_mult, A_i=None)
            if self._solver.settings.check_dualgap != self._dualgap:
                self._solver.update_settings(check_dualgap=self._dualgap)

    def solve(self, q_warm: np.ndarray, u_warm: np.ndarray, reset_dual: bool = False) -> QPSolution:
        """Solve from the primal warm start (q_warm (N+1, 6), u_warm (N+1, 2) SI; slacks 0)."""
        lay = self.layout
        x = self._x_warm
        x[:] = 0.0
        x[lay.var_q:lay.var_u] = q_warm.reshape(-1)
        x[lay.var_u:lay.var_env_slack] = (u_warm / self._scale).reshape(-1)
        x /= self._z_scale
        self._ext.warm_start(x, np.zeros(lay.n_con) if reset_dual else None)
        self._ext.solve()
        info = self._ext.info
        if info.status_val == osqp.SolverStatus.OSQP_SIGINT:  # OSQP caught Ctrl-C (``interrupt``): stop, never a hold
            raise KeyboardInterrupt("OSQP solve interrupted by SIGINT")
        status = info.status
        z = self._ext.solution.x * self._z_scale
        usable = status in OSQP_SOLVED or (status == OSQP_MAX_ITER and info.prim_res <= self.settings.accept_prim_res)
        ok = usable and bool(np.isfinite(z).all())
        if not ok:
            z = np.full(lay.n_var, np.nan)
        n = lay.n_steps
        return QPSolution(status=status, iterations=int(info.iter), solve_time=float(info.solve_time),
                          q=z[lay.var_q:lay.var_u].reshape(n + 1, NQ),
                          u=z[lay.var_u:lay.var_env_slack].reshape(n + 1, NU) * self._scale,
                          env_slack=z[lay.var_env_slack:lay.var_hji_slack].reshape(n, 2),
                          hji_slack=z[lay.var_hji_slack:].reshape(self.settings.max_humans,
                                                                   self.settings.n_hji_steps), ok=ok)
