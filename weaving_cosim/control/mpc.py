"""100 Hz trajectory-tracking controllers: ``TrackingMPC`` and ``SafeMPC`` (MPC + HJI); ``switching`` holds
``SwitchingController``.

All share ``step(robot_state, humans, t, n_designated=None) -> (np.array([delta, Fx]), StepInfo)`` with
robot_state the global (x, y, psi, Ux, Uy, r), humans a sequence of global (x, y, psi, v) (the designated
humans first, then the traffic: ``n_designated`` of them designated, None for all) and t the absolute time [s].

One SQP iteration per step (Leung et al. sec. "The MPC+HJI Tracking Controller"): the QP of ``qp.TrackingQP``
is linearised about the previous solution shifted to the new node times (the nominal steady state on the first
step or after ``set_reference``); a re-timed reference (``set_reference(retime=True)``, the fixed plan) is
read on from the time of the robot's projection onto it.  ``TrackingMPC`` and ``SafeMPC`` solve the very same
QP; SafeMPC fills the HJI rows for every human with V(x_rel) <= eps (and in the value function's grid; with the
look-ahead ``MPCSettings.hji_lead`` > 0, for a designated human V + hji_lead min(0, H) <= eps, H the best dV/dt
reachable within one period: ``safety.RowModel.lead_values``), so with no human critical both produce
bit-identical controls.
Faults (solver failure, non-finite solution or linearisation): keep the previous control and relinearise
about the nominal next step; from the second consecutive fault on, a safe fallback (optimal avoidance if a value function is present and some human with a
usable V has V <= eps, else braking with the steering held) and a warning.  ``SafeMPC`` never judges a human
it cannot verify (``reachability.off_grid.UNVERIFIED``) safe: it applies ``inputs.unverified_avoidance``
instead of the QP's input and counts it; on a step where a designated human has HJI rows a following traffic
car (``followers``) is the exception, as its rows are (``MPCSettings.traffic_hji_weight``): still flagged in
the log, it is trusted to brake and the human's rows hold.

Speed floor (``actuate``): with ``ux_min`` > 0 no command may brake the robot below it within one period,
Fx >= drag(Ux) - m (Ux - ux_min) / period (ignoring the small r Uy and steering terms of dUx; below ux_min
this asks for traction back up to it).  The default ux_min = 0 lets the robot brake to a stop (the plant's
low-speed form, ``vehicles.low_speed``, does not reverse); the QP's model is that form
(``MPCSettings.low_speed``), linearised at the true Ux down to 0.  The HJI rows (on the robot's own model,
``safety``) and the avoidance inputs (on the game's) read the dynamic bicycle at Ux >= ``inputs.MODEL_UX_FLOOR``
(``inputs.model_states``) while V itself is read at the true state (below the face: ``off_grid``'s clamped
value); on a V whose game has the low-speed form (``ValueFunction.low_speed``) both read that form at the
true Ux.

Viability (``SafeMPC``): a speed cap keeps the robot inside V's Ux box while a human is near (``viability``).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
from numba import njit

from ..reachability.off_grid import UNVERIFIED
from ..reachability.value_function import ValueFunctionLike
from ..vehicles.actuators import clip_plant_input
from ..vehicles.bicycle import resistance
from ..vehicles.params import X1, HumanLimits, VehicleParams
from .inputs import (MODEL_UX_FLOOR, as_humans, as_robot, avoidance_input, critical, critical_mask, evaluate_humans,
                     most_critical, unverified_avoidance)
from .qp import TrackingQP
from .safety import RowModel
from .settings import MPCSettings, node_times
from .step_info import StepInfo
from .trajectory import I_A, I_CURVATURE, I_V, NominalTrajectory, retimed_errors_kernel, tracking_errors_kernel
from .viability import speed_cap, ux_face

@njit(cache=True)
def shift_kernel(tau_prev, q_prev, u_prev, tau, qbar, ubar):
    """Previous horizon (tau_prev, q_prev, u_prev) linearly interpolated to ``tau`` (held beyond its ends)."""
    n_p = tau_prev.shape[0]
    j = 0
    for k in range(tau.shape[0]):
        tq = tau[k]
        if tq <= tau_prev[0]:
            i0, i1, w = 0, 0, 0.0
        elif tq >= tau_prev[n_p - 1]:
            i0, i1, w = n_p - 1, n_p - 1, 0.0
        else:
            while tau_prev[j + 1] < tq:
                j += 1
            i0, i1 = j, j + 1
            w = (tq - tau_prev[j]) / (tau_prev[j + 1] - tau_prev[j])
        for c in range(6):
            qbar[k, c] = q_prev[i0, c] + w * (q_prev[i1, c] - q_prev[i0, c])
        for c in range(2):
            ubar[k, c] = u_prev[i0, c] + w * (u_prev[i1, c] - u_prev[i0, c])


def followers(x_rel: np.ndarray, n_designated: int) -> np.ndarray:
    """(N,) mask of the traffic cars (rows from ``n_designated`` on) behind the robot, x_rel < 0 in its frame:
    SUMO's car following keeps their gap to the car ahead, the robot included (``MPCSettings.traffic_hji_weight``)."""
    mask = np.asarray(x_rel)[:, 0] < 0.0
    mask[:n_designated] = False
    return mask


class TrackingMPC:
    """Tracking-only MPC (the paper's "MPC" baseline): the QP without the HJI rows.

    ``value_function`` (optional) is only monitored (V in ``StepInfo``) and used for the fallback.
    """

    def __init__(self, reference: NominalTrajectory | None = None, *, params: VehicleParams = X1,
                 settings: MPCSettings = MPCSettings(), value_function=None):
        if not isinstance(params, VehicleParams):
            raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
        if not isinstance(settings, MPCSettings):
            raise ValueError(f"settings must be an MPCSettings, got {type(settings).__name__}")
        self.params = params
        self._packed = params.packed()  # the robot's own model (also the HJI rows', ``safety``)
        self.settings = settings
        self.value_function = value_function
        self._qp = TrackingQP(params, settings)
        n = settings.n_steps + 1
        self._ref = np.empty((n, 8))
        self._qbar = np.empty((n, 6))
        self._ubar = np.empty((n, 2))
        n_rows = self._qp.layout.n_hji_rows
        self._hji_m = np.zeros((n_rows, 2))
        self._hji_lower = np.full(n_rows, -np.inf)
        self._hji_weight = np.ones(n_rows)
        self._traj: NominalTrajectory | None = None
        self._retime = False
        self._t_ref = math.nan
        self._shortfall = np.zeros(0)
        self._rate = np.zeros(0)
        self._slot_humans = np.zeros(0, dtype=np.int64)
        self._evaluation = (None, None)
        self.reset()
        if reference is not None:
            self.set_reference(reference)

    # ----------------------------------------------------------------- state
    def set_reference(self, traj: NominalTrajectory, retime: bool = False) -> None:
        """Track ``traj`` from the next step on (the linearisation restarts from its steady state).

        ``retime``: follow ``traj`` as a path with its speed profile: every step its clock is re-anchored at
        the time of the robot's projection onto it (ds = 0), so the MPC tracks the plan's speed and lateral
        position but never sprints or brakes to regain a position lost or won in an avoidance (the fixed
        plan's rule, scenario key ``robot.retime_plan``).  False: track ``traj`` in time (a planner that
        replans from the current state)."""
        if not isinstance(traj, NominalTrajectory):
            raise ValueError(f"reference must be a NominalTrajectory, got {type(traj).__name__}")
        self._traj = traj
        self._retime = bool(retime)
        self._prev = None

    def reset(self, control=None) -> None:
        """Forget the previous solution, fault counters and applied control (``control`` = (delta, Fx) if known)."""
        self._prev = None
        self._failures = 0
        self._failure_count = 0
        self._fallback_count = 0
        self._unverified_count = 0
        self._reset_dual = False
        self._u_applied = None if control is None else self._check_control(control)

    def set_applied_control(self, control) -> None:
        """Record the control actually applied this period (slew-rate row and input-change cost start from it)."""
        self._u_applied = self._check_control(control)

    @property
    def unverified_count(self) -> int:
        """Steps so far that applied the unverified-human fallback."""
        return self._unverified_count

    def count_unverified(self) -> None:
        """Count one step that applied the unverified-human fallback (``SwitchingController`` applies it)."""
        self._unverified_count += 1

    @property
    def last_evaluation(self):
        """(x_rel (k, 7 or 8), query) of the last step's humans (``inputs.evaluate_humans``; the steering
        angle of an 8-D state is the control applied before that step), or (None, None)."""
        return self._evaluation

    @property
    def qp(self) -> TrackingQP:
        """The controller's QP (one OSQP instance, see ``TrackingQP.n_setups``)."""
        return self._qp

    @property
    def applied_control(self) -> np.ndarray | None:
        return None if self._u_applied is None else self._u_applied.copy()

    @staticmethod
    def _check_control(control) -> np.ndarray:
        u = np.asarray(control, dtype=float).reshape(-1)
        if u.size != 2 or not np.isfinite(u).all():
            raise ValueError(f"control must be finite (delta [rad], Fx [N]), got {control!r}")
        return u.copy()

    # ------------------------------------------------------------ helpers
    def _steady_state(self, v: np.ndarray, kappa: np.ndarray, accel: np.ndarray) -> np.ndarray:
        """Steady cornering inputs: delta = (L + K V^2) kappa, Fx = drag(V) + m A, within the limits."""
        p = self.params
        delta = np.clip((p.wheelbase + p.understeer_gradient() * v**2) * kappa, -p.delta_max, p.delta_max)
        fx = np.clip(resistance(v, self._packed) + p.mass * accel, p.fx_min, p.fx_max)
        return np.stack([delta, fx], axis=-1)

    def actuate(self, control, ux: float, slew: bool = True, ux_cap: float | None = None) -> np.ndarray:
        """``control`` within the actuator limits: |delta| <= delta_max (and, with ``slew``, within the slew
        rate of the applied steering over one period), fx_min <= Fx <= min(fx_max, P_max / Ux), above the
        speed floor of the module docstring and, with ``ux_cap`` [m/s], below the force that reaches it in one
        period, Fx <= drag(Ux) + m (ux_cap - Ux) / period (the same approximation)."""
        p, s = self.params, self.settings
        delta, fx = float(control[0]), float(control[1])
        drag = resistance(ux, self._packed)
        if s.ux_min > 0.0:
            fx = max(fx, drag - p.mass * (ux - s.ux_min) / s.period)
        if ux_cap is not None:
            fx = min(fx, drag + p.mass * (ux_cap - ux) / s.period)
        if slew and self._u_applied is not None:
            delta = p.slew_steering(delta, self._u_applied[0], self.settings.period)
        return np.array(clip_plant_input(p, delta, fx, ux))

    def _safety_rows(self, x_rel, query, u_prev, n_designated: int) -> np.ndarray:
        """Fill the HJI rows (humans from index ``n_designated`` on are traffic); returns the per-human
        "constrained" mask.  Tracking-only: none."""
        return np.zeros(0 if x_rel is None else x_rel.shape[0], dtype=bool)

    def _unverified(self, u_cmd, mode, x_rel, query, n_designated: int, constrained: np.ndarray):
        """(control, mode) after the unverified-human rule (``constrained``: the humans with HJI rows).
        Tracking-only: unchanged (V is only monitored)."""
        return u_cmd, mode

    def _viability(self, tau, query):
        """The speed cap (N,) of the module docstring for this step, or None.  Tracking-only: None."""
        return None

    # ---------------------------------------------------------------- step
    def step(self, robot_state, humans=(), t: float = 0.0, n_designated: int | None = None):
        """One control period: returns (np.array([delta [rad], Fx [N]]), StepInfo).  ``n_designated``: the
        first that many rows of ``humans`` are designated humans, the rest traffic, whose HJI rows weigh
        ``MPCSettings.traffic_hji_weight`` (None: every row a designated human)."""
        t_start = time.perf_counter()
        robot = as_robot(robot_state)
        hum = as_humans(humans)
        if not math.isfinite(t):
            raise ValueError(f"t must be a finite time in s, got {t!r}")
        if n_designated is not None and not (int(n_designated) == n_designated and 0 <= n_designated <= hum.shape[0]):
            raise ValueError(f"n_designated must be an integer in [0, {hum.shape[0]}] (the number of humans), "
                             f"got {n_designated!r}")
        n_designated = hum.shape[0] if n_designated is None else int(n_designated)
        tau, extended, errors, q_now, u_prev = self._linearisation_point(robot, float(t))
        t_lin = time.perf_counter()
        x_rel, query = self._evaluation = evaluate_humans(self.value_function, robot, hum, u_prev[0])
        constrained = self._safety_rows(x_rel, query, u_prev, n_designated)
        t_safe = time.perf_counter()
        sol, status, iters, t_asm, t_upd = self._solve(tau, q_now, u_prev, constrained, self._viability(tau, query))
        t_solve = time.perf_counter()
        ok = sol is not None and sol.ok
        u_cmd, mode = self._command(sol if ok else None, tau, u_prev, status, x_rel, query, t)
        u_cmd, mode = self._unverified(u_cmd, mode, x_rel, query, n_designated, constrained)
        u_out = self.actuate(u_cmd, robot[3])
        self._u_applied = u_out
        times = dict(linearise_time=(t_lin - t_start) + (t_asm - t_safe), safety_time=t_safe - t_lin,
                     update_time=t_upd - t_asm, solve_time=t_solve - t_upd)
        info = self._info(mode, status, iters, sol if ok else None, hum.shape[0], query, constrained, extended,
                          errors, times, t_start)
        return u_out.copy(), info

    def _linearisation_point(self, robot: np.ndarray, t: float):
        """Node times, the reference on them, the tracking errors and the linearisation (qbar, ubar): the
        previous solution shifted to the new nodes, or the nominal steady state."""
        traj = self._traj
        if traj is None:
            raise ValueError("no reference trajectory: call set_reference(traj) first")
        s = self.settings
        if self._retime:
            self._t_ref, e, dpsi = retimed_errors_kernel(traj.data, robot[0], robot[1], robot[2])
            ds = 0.0
        else:
            self._t_ref = t
            ds, e, dpsi = tracking_errors_kernel(traj.data, robot[0], robot[1], robot[2], t)  # robot, t checked
        tau = node_times(t, s)
        extended = traj.sample_into(tau + (self._t_ref - t), self._ref)  # tau + 0.0 when tracked in time
        q_now = np.array([ds, robot[3], robot[4], robot[5], dpsi, e])
        ref = self._ref
        if self._u_applied is None:
            self._u_applied = self._steady_state(ref[0, I_V], ref[0, I_CURVATURE], ref[0, I_A])
        if self._prev is None:
            v = ref[:, I_V]
            self._qbar[:] = 0.0
            self._qbar[:, 1] = v
            self._qbar[:, 3] = v * ref[:, I_CURVATURE]
            self._ubar[:] = self._steady_state(v, ref[:, I_CURVATURE], ref[:, I_A])
        else:
            shift_kernel(*self._prev, tau, self._qbar, self._ubar)
        self._qbar[0] = q_now
        np.maximum(self._qbar[:, 1], s.ux_min if s.low_speed else max(s.ux_min, MODEL_UX_FLOOR), out=self._qbar[:, 1])
        return tau, extended, (ds, e, dpsi), q_now, self._u_applied

    def _solve(self, tau, q_now, u_prev, constrained, speed_cap=None):
        """Assemble, update and solve the QP: (solution or None, status, iterations, t_assembled, t_updated)."""
        s = self.settings
        ok = self._qp.assemble(tau, self._ref, self._qbar, self._ubar, q_now, u_prev, self._hji_m, self._hji_lower,
                               s.w_prox_hji if constrained.any() else s.w_prox, self._hji_weight)
        if speed_cap is not None:
            self._qp.cap_speed(speed_cap)
        t_asm = time.perf_counter()
        if not ok:
            return None, "not solved", 0, t_asm, t_asm
        self._qp.push()
        t_upd = time.perf_counter()
        sol = self._qp.solve(self._qbar, self._ubar, reset_dual=self._reset_dual)
        return sol, sol.status, sol.iterations, t_asm, t_upd

    def _command(self, sol, tau, u_prev, status, x_rel, query, t):
        """(control, mode): the QP's first input, else the fault rule of the module docstring."""
        s = self.settings
        if sol is not None:
            self._failures = 0
            self._reset_dual = False
            self._prev = (tau, sol.q, sol.u)
            return sol.u[0], "mpc"
        self._failures += 1
        self._failure_count += 1
        self._reset_dual = True
        self._prev = None  # relinearise about the nominal steady state next time
        if self._failures < 2:
            return u_prev, "hold"
        avoid = avoidance_input(self.value_function, x_rel, query, period=s.period) if critical(query, s.eps) else None
        if avoid is not None:
            u_cmd, mode = avoid, "fallback-avoid"
        else:
            u_cmd, mode = np.array([u_prev[0], s.brake_fx]), "fallback-brake"
        self._fallback_count += 1
        warnings.warn(f"{type(self).__name__}: {self._failures} consecutive QP failures (last status "
                      f"{status!r}) at t={t:.3f} s; applying {mode}", RuntimeWarning, stacklevel=3)
        return u_cmd, mode

    def _info(self, mode, status, iters, sol, k, query, constrained, extended, errors, times, t_start) -> StepInfo:
        s = self.settings
        if query is None:
            values, grid_status = np.full(k, np.nan), np.full(k, -1, dtype=np.int8)
        else:
            values, grid_status = np.asarray(query.value, dtype=float), np.asarray(query.status, dtype=np.int8)
        hji_slack = np.zeros(k)
        if sol is not None and constrained.any():
            per_slot = sol.hji_slack.max(axis=1)
            hji_slack[self._slot_humans] = per_slot[: self._slot_humans.size]
        return StepInfo(mode=mode, status=status, iterations=iters, values=values, grid_status=grid_status,
                        constrained=constrained, n_constraint_rows=int(constrained.sum()) * s.n_hji_steps,
                        hji_slack=hji_slack,
                        hji_shortfall=self._shortfall if self._shortfall.size == k else np.zeros(k),
                        hji_rate=self._rate if self._rate.size == k else np.full(k, np.nan),
                        env_slack=float(sol.env_slack.max()) if sol is not None else float("nan"),
                        failures=self._failures, failure_count=self._failure_count,
                        fallback_count=self._fallback_count, unverified_count=self._unverified_count,
                        reference_extended=bool(extended), reference_time=self._t_ref,
                        tracking_errors=tuple(float(v) for v in errors), **times,
                        total_time=time.perf_counter() - t_start)


class SafeMPC(TrackingMPC):
    """MPC + HJI (Leung et al.): for each human with a usable V(x_rel) <= eps (in the grid or clamped,
    ``reachability.off_grid``; with ``MPCSettings.hji_lead``, V + hji_lead min(0, H) <= eps; the most critical
    ``max_humans``), rows M u_j + b >= -sigma_HJI, j < n_hji_steps, with M, b from ``safety``.
    On an 8-D value function (the slew game's, the applied steering angle as its last state) the rows act
    through the steering rate (delta_j - delta_applied) / tau_j and Fx (``safety.slew_step_rows``).

    Where -b exceeds what the actuators can reach by step j (steering slew rate, steering and force
    limits), the bound is capped at ``hji_reach_fraction`` of the way from M u_prev to the best reachable
    M u_j (``StepInfo.hji_shortfall`` reports the excess).  For any W_HJI large enough to matter the
    paper's L1 slack gives the most the actuators can do; the cap asks for nearly that while keeping the
    duals at the scale of the tracking cost and the row off the corner of the input box: with the slack
    alone (duals ~ W_HJI |M| ~ 1e4-1e5) or a cap at 100 % (a degenerate vertex) ADMM needed thousands of
    iterations.  sigma_HJI (weight W_HJI) still covers what the cap does not (the power limit at the
    predicted speed).

    ``value_function``: a ``reachability.value_function.ValueFunctionLike`` (``evaluate(x_rel) -> ValueQuery``,
    ``params``, ``human_limits``, ``steer_terms``).
    """

    def __init__(self, value_function, reference: NominalTrajectory | None = None, *, params: VehicleParams = X1,
                 settings: MPCSettings = MPCSettings()):
        if not isinstance(value_function, ValueFunctionLike):
            missing = [a for a in ("evaluate", "params", "human_limits", "steer_terms") if not hasattr(value_function, a)]
            raise ValueError(f"value_function needs .{missing[0]} (reachability.value_function.ValueFunctionLike)")
        if not isinstance(value_function.params, VehicleParams):
            raise ValueError("value_function.params must be the VehicleParams the value function was solved with")
        if not isinstance(value_function.human_limits, HumanLimits):
            raise ValueError("value_function.human_limits must be the HumanLimits the value function was solved with")
        super().__init__(reference, params=params, settings=settings, value_function=value_function)
        self._ux_face = ux_face(value_function)
        self._row_model = RowModel.of(value_function, self.params, self.settings)

    def _safety_rows(self, x_rel, query, u_prev, n_designated) -> np.ndarray:
        self._hji_m[:] = 0.0
        self._hji_lower[:] = -np.inf
        self._hji_weight[:] = 1.0
        n_h = 0 if x_rel is None else x_rel.shape[0]
        self._slot_humans = np.zeros(0, dtype=np.int64)
        self._shortfall = np.zeros(n_h)
        self._rate = np.full(n_h, np.nan)
        if query is None:
            return np.zeros(n_h, dtype=bool)
        values = np.asarray(query.value, dtype=float)
        s = self.settings
        x_rel, grad = np.ascontiguousarray(x_rel, dtype=float), np.ascontiguousarray(query.gradient, dtype=float)
        if s.hji_lead > 0.0:
            values, self._rate = self._row_model.lead_values(values, query.status, x_rel, grad, u_prev, n_designated)
        critical = critical_mask(values, query.status, s.eps)
        constrained = np.zeros(n_h, dtype=bool)
        if not critical.any():
            return constrained
        idx = most_critical(values, critical, s.max_humans)
        self._slot_humans = idx
        traffic = idx >= n_designated
        shortfall = self._row_model.rows(x_rel, grad, idx, u_prev, self._hji_m, self._hji_lower,
                                         traffic if s.traffic_force_only else None)
        self._shortfall[idx] = shortfall
        follower = followers(x_rel, n_designated)[idx]
        if follower.any() and not traffic.all():  # beside a designated human's rows: MPCSettings.traffic_hji_weight
            n_j = self.settings.n_hji_steps
            for slot in np.flatnonzero(follower):
                self._hji_weight[slot * n_j:(slot + 1) * n_j] = self.settings.traffic_hji_weight
        constrained[idx] = True
        return constrained

    def _viability(self, tau, query):
        if query is None:
            return None
        return speed_cap(self._ux_face, self.settings, tau, self._qbar[0, 1], self._ref[:, I_V].max(), query.status)

    def _unverified(self, u_cmd, mode, x_rel, query, n_designated, constrained):
        """Any human ``UNVERIFIED``: the optimal avoidance input against it (``inputs.unverified_avoidance``), but
        for the followers (``followers``) while a designated human has rows.  With ``traffic_force_only`` and
        only SUMO traffic unverified, its drive force with the MPC's steering: against traffic the fallback
        brakes or speeds up as the rows do, and does not swerve."""
        trusted = followers(x_rel, n_designated) if query is not None and constrained[:n_designated].any() else None
        avoid = unverified_avoidance(self.value_function, x_rel, query, self.settings.period, trusted)
        if avoid is None:
            return u_cmd, mode
        self.count_unverified()
        if self.settings.traffic_force_only and not (np.asarray(query.status[:n_designated]) == UNVERIFIED).any():
            avoid = np.array([u_cmd[0], avoid[1]])
        return avoid, "unverified-avoid"
