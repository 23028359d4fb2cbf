"""Settings of the tracking MPC (Leung et al., section III-B, the MPC+HJI QP; Brown et al. 2017)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..validation import check_number_fields


@dataclass(frozen=True)
class MPCSettings:
    """Horizon, cost weights, limits and solver options of the MPC.

    Cost (inputs normalised by ``delta_scale``, ``fx_scale``; h_k = tau_k - tau_{k-1}):
    sum_k h_k (q_ds ds_k^2 + q_dpsi dpsi_k^2 + q_e e_k^2 + w_beta sigma_beta,k + w_r sigma_r,k)
    + (r_ddelta Ddelta_k^2 + r_dfx DFx_k^2) / h_k + w_hji sum sigma_HJI.
    """

    period: float = 0.01
    """Control period [s] (time between two calls of ``step``; h of the first input change)."""
    n_short: int = 5
    dt_short: float = 0.01
    """Short steps [s], zero-order hold."""
    n_long: int = 10
    dt_long: float = 0.2
    """Long steps [s], first-order hold, aligned to multiples of dt_long in absolute time."""
    q_ds: float = 1.0
    q_dpsi: float = 1.0
    q_e: float = 1.0
    r_ddelta: float = 0.1
    r_dfx: float = 0.5
    w_beta: float = 286.5
    w_r: float = 50.0
    w_hji: float = 500.0
    traffic_hji_weight: float = 0.01
    """On a step where a designated human has HJI rows, the slack weight of a following traffic car's rows
    (behind the robot: x_rel < 0 in the robot's frame) as a fraction of w_hji (``TrackingMPC.step``'s
    ``n_designated``: the pairs after the designated humans are traffic).  Every other row weighs w_hji: the
    humans', a traffic car's ahead or beside, and a follower's when no designated human has rows.  SUMO's car
    following keeps a follower's gap to the car ahead, the robot included; the designated humans (careless,
    aggressive, adversarial) need not.  Where a follower's row and a human's conflict (a car closing from
    behind while the robot brakes for the human ahead), the human's holds (issue 14: on the demo's 10
    safe-start aggressive and adversarial MPC+HJI runs, 5 collisions with the human at equal weights, 3 at
    0.1, 0 at 0.01; none with traffic).  On such a step an ``UNVERIFIED`` follower takes no fallback
    (``mpc.followers``)."""
    traffic_force_only: bool = False
    """The HJI rows of SUMO traffic (the pairs after the designated humans) act through the drive force alone,
    read with the steering held (``safety.safety_rows_kernel``): against traffic the robot brakes or speeds up
    but does not swerve.  False (the default): through both inputs, as for the humans.  SUMO's cars keep their
    lanes and change lanes into gaps, so the worst-case lateral attack the game assumes is not what they do;
    against a car in the next lane the swerve it asks for buys little V and takes the robot off the road
    (``sweeps/highway_traffic.toml``, README "Highway speeds": off road 8 -> 0 of 20 runs with it).  The
    fallback for an unverified pair follows it: while only traffic is unverified, the avoidance input's drive
    force with the MPC's steering (``SafeMPC._unverified``)."""
    w_prox: float = 1.0
    """Proximal weight on |u~_k - ubar~_k|^2 (normalised inputs) about the linearisation inputs (not in
    the paper; a trust region for the single SQP iteration)."""
    w_prox_hji: float = 50.0
    """The proximal weight on steps with an HJI row (keeps ADMM at ~40 instead of ~270 median iterations
    there with the coarse cache, and V higher; on every step it would slow plan changes, 10x the
    lane-change error)."""
    delta_scale: float = 0.314
    """Steering normalisation [rad]."""
    fx_scale: float = 16793.7
    """Force normalisation [N]."""
    ux_min: float = 0.0
    ux_max: float = 40.0
    """Speed bounds [m/s] (the paper's test track used 15 m/s; highway speeds need more).  ux_min = 0: the
    robot may stop (the plant's low-speed form, ``vehicles.low_speed``, does not reverse)."""
    viability_margin: float = 0.0
    """Viability (``SafeMPC``): Ux is kept this far [m/s] below the value function's upper Ux face while a
    human is within its position extent.  0: the face itself.  The games saturate both speeds at their faces
    (Neumann), so V credits the robot with driving at the face; a margin takes that speed away, and a human
    at its own top speed (the v_H face, ``humans.N.max_speed``) then closes from behind at the margin's rate
    until it hits (issue 14: 0.5 m/s made rear-end chases of the acceptance sweep collide from V(x0) = 4.4)."""
    viability_decel: float = 2.0
    """... by a speed cap that starts at the robot's speed and falls at this rate [m/s^2] to the face less
    the margin (reachable by braking, so the QP stays feasible)."""
    low_speed: bool = True
    """The QP's bicycle model in the plant's low-speed form (``vehicles.low_speed`` with its default
    ``LowSpeedSettings``: kinematic below 1 m/s, blended to 3 m/s, the QP's Ux >= ux_min row in place of the
    standstill hold), linearised at Ux >= ux_min; False: the dynamic bicycle linearised at Ux >=
    ``inputs.MODEL_UX_FLOOR`` (it divides by Ux).  Identical above 3 m/s."""
    eps: float = 0.05
    """Safety buffer: the HJI row is added when V(x_rel) <= eps."""
    hji_lead: float = 0.0
    """Look-ahead [s] of the HJI trigger (``SafeMPC``'s rows, the switching baseline's avoidance): a pair is also
    critical while V + hji_lead min(0, H) <= eps, with H the best dV/dt the robot can reach within one period
    against the worst-case human (``safety.best_rate_kernel``).  On a converged V, H >= 0 outside the unsafe
    set and the trigger is the paper's; on a finite-horizon tube H < 0 where V falls whatever the robot does,
    and the safety layer acts before V is within eps.  0: the paper's rule (merge and highway scenarios: 1 s,
    README "Highway speeds").  For the designated humans only: the traffic keeps the paper's trigger (SUMO
    followers closing at 7-9 m/s read H ~ -9 m/s, so with the look-ahead their rows came at V = 9 m and pushed
    the robot off the road, README "Highway speeds", in SUMO traffic).  For a reachability V only: the
    analytic stand-in (``reachability.analytic``) is not one, its H is negative along much of its zero level
    (two cars side by side at V = 0.5 read H = -3.9),
    so the look-ahead fires from afar and the swerves it starts end in a collision on ``merge_careless``."""
    n_hji_steps: int = 3
    """Number of inputs u_0 .. u_{n-1} that carry the HJI row."""
    hji_reach_fraction: float = 0.9
    """An unreachable HJI row is capped at this fraction of the reachable improvement (see ``SafeMPC``)."""
    max_humans: int = 4
    """HJI row slots (the most critical humans get them)."""
    steer_terms: bool = True
    """Keep the cos/sin(delta) terms in the MPC's bicycle model."""
    brake_fx: float = -8000.0
    """Fallback braking force [N] when no value function is available."""
    osqp_eps_abs: float = 1e-3
    osqp_eps_rel: float = 1e-3
    osqp_max_iter: int = 200
    """Bounded solve time (a capped solve takes ~1.4 ms): an iterate stopped here is used if its primal
    residual <= accept_prim_res."""
    accept_prim_res: float = 0.05
    osqp_rho: float = 0.1
    osqp_alpha: float = 1.4
    """ADMM relaxation.  Over eight closed loops (lane changes and an arc tracked, the swerve on the analytic,
    coarse and slew-medium V, the worst-case human on slew-medium; 4,100 steps) with the steering
    preconditioned: 1.4 -> 45 mean iterations on steps without HJI rows (1.6: 62), 70 with them (1.6: 76),
    15 capped solves (1.6: 41), no hold step (1.6: 14)."""
    osqp_scaling: int = 5
    """Ruiz equilibration passes (OSQP redoes them, and refactorises, on every matrix update)."""
    osqp_steer_reach: bool = True
    """Precondition the QP for OSQP: the steering of the inputs that carry HJI rows in units of its slew reach
    over one period (``qp`` module docstring; 8-D swerve: 200 -> 80 median iterations on the steps with HJI
    rows, the first input 20x closer to the exact QP solution; 7-D: unchanged)."""
    osqp_adaptive_rho_interval: int = 50
    """Iterations between rho updates (fixed, so that runs are deterministic)."""
    osqp_check_dualgap: bool = True
    """OSQP 1.x's duality-gap test on top of the residual tests |r_prim| <= eps_abs + eps_rel max(|Ax|, |z|),
    |r_dual| <= eps_abs + eps_rel max(|Px|, |A'y|, |q|), on steps without HJI rows: there the exact-penalty
    weights in q (w_hji = 500 on the idle HJI slacks) make the dual tolerance 0.5, and the residual tests
    alone stopped 25 m/s tracking at 4.8 cm lateral error (1.4 cm with the gap test)."""
    osqp_check_dualgap_hji: bool = False
    """The same on steps with HJI rows, where the residual tests alone are used (OSQP 0.6's rule): the gap,
    dominated by the L1 HJI slack terms and the large duals of the slew-rate rows they load, closes slowly:
    98 iterations median on those steps of the coarse-cache swerve with it, 50 without."""

    def __post_init__(self) -> None:
        check_number_fields(self, positive=("period", "dt_short", "dt_long", "delta_scale", "fx_scale",
                                            "ux_max", "osqp_eps_abs", "osqp_eps_rel", "osqp_rho",
                                            "osqp_alpha", "accept_prim_res", "viability_decel"))
        if int(self.osqp_scaling) != self.osqp_scaling or self.osqp_scaling < 0:
            raise ValueError(f"MPCSettings.osqp_scaling must be an integer >= 0, got {self.osqp_scaling!r}")
        for name in ("n_short", "n_long", "n_hji_steps", "max_humans", "osqp_max_iter", "osqp_adaptive_rho_interval"):
            val = getattr(self, name)
            if int(val) != val or val < 1:
                raise ValueError(f"MPCSettings.{name} must be a positive integer, got {val!r}")
        for name in ("q_ds", "q_dpsi", "q_e", "r_ddelta", "r_dfx", "w_beta", "w_r", "w_hji", "w_prox", "w_prox_hji",
                     "traffic_hji_weight", "eps", "hji_lead", "ux_min", "viability_margin"):
            if getattr(self, name) < 0:
                raise ValueError(f"MPCSettings.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.n_hji_steps > self.n_short + 1:
            raise ValueError("MPCSettings.n_hji_steps must be <= n_short + 1 (the rows act on short-step inputs)")
        if not 0.0 < self.hji_reach_fraction < 1.0:
            raise ValueError(f"MPCSettings.hji_reach_fraction must be in (0, 1), got {self.hji_reach_fraction!r}")
        if self.ux_min >= self.ux_max:
            raise ValueError(f"MPCSettings: ux_min {self.ux_min} must be < ux_max {self.ux_max}")
        if self.brake_fx >= 0:
            raise ValueError(f"MPCSettings.brake_fx must be < 0 N (braking), got {self.brake_fx!r}")

    @property
    def n_steps(self) -> int:
        return int(self.n_short + self.n_long)


@njit(cache=True)
def _node_times_kernel(t, n_short, dt_short, n_long, dt_long, tau):
    for k in range(n_short + 1):
        tau[k] = t + dt_short * k
    first = dt_long * math.ceil((tau[n_short] + dt_short) / dt_long - 1e-9)
    for k in range(n_long):
        tau[n_short + 1 + k] = first + dt_long * k


def node_times(t: float, settings: MPCSettings) -> np.ndarray:
    """Horizon node times tau_0 .. tau_N [s]: t, n_short steps of dt_short, then n_long steps ending on
    multiples of dt_long (the first long step lies in [dt_short, dt_long + dt_short))."""
    s = settings
    tau = np.empty(s.n_steps + 1)
    _node_times_kernel(float(t), s.n_short, s.dt_short, s.n_long, s.dt_long, tau)
    return tau
