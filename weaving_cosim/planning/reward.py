"""Planner reward (Leung et al., section II), discounted gamma^k per step k of ``dt``.

Per step, with the robot state (s, y, v, y'') after the step, applied acceleration a, and the human's
centre offset (ds, dy) from the robot:

  r = - w_proximity exp(-(g_s / sigma_s)^2 - (g_y / sigma_y)^2)    g = gaps between the two boxes
      - w_collision [boxes overlap]
      + w_crossover u(s) min(|ds| / (length + crossover_gap), 1)    separation that lets the cars swap
      - w_lane u(s) ((y - y_goal) / lane_width)^2                   lane goal with urgency
      - w_outside [s outside the section] ((y - y_lane) / lane_width)^2  no lane change outside it
      - w_speed (max(v - v_max, 0)^2 + max(v_min - v, 0)^2)          speed band
      - w_accel (a^2 + y''^2) - w_jerk ((a_k - a_{k-1}) / dt)^2      effort

with y_lane the centre of the robot's lane at planning time, urgency u(s) = 1 + urgency_gain * clip((s - weave_start) / (weave_end - weave_start), 0, 1)^2 and
sigma_s = max(sigma_s_min, headway v).  The crossover bonus (against the interacting human only) pays
for the longitudinal separation without which the two cars cannot swap lanes.  The robot-only terms are the same for every human sample and are computed once per
candidate; the interaction terms per sample (``interaction_step``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..validation import check_number_fields
from .actions import RobotRollout
from ..road import WeavingRoad


@dataclass(frozen=True)
class RewardWeights:
    """Weights (all >= 0; penalties are subtracted, bonuses added) and shapes of the planner reward."""

    w_proximity: float = 20.0
    w_collision: float = 1000.0
    w_crossover: float = 2.0
    w_lane: float = 1.0
    urgency_gain: float = 10.0
    w_outside: float = 50.0
    w_speed: float = 1.0
    w_accel: float = 0.01
    w_jerk: float = 0.001
    v_min: float = 6.0
    """Speed band [m/s] (defaults: the paper's ~8 m/s test-track scale, the HJI grid's 12 m/s top speed)."""
    v_max: float = 12.0
    crossover_gap: float = 4.0
    """Bumper-to-bumper gap [m] beyond which the crossover bonus is full."""
    sigma_s_min: float = 2.0
    """Smallest longitudinal proximity length scale [m]."""
    headway: float = 0.3
    """Longitudinal proximity scale per speed [s]."""
    sigma_y: float = 0.5
    """Lateral proximity length scale [m]."""
    discount: float = 0.9
    """Per-step discount gamma in (0, 1]."""

    def __post_init__(self) -> None:
        check_number_fields(self, nonnegative=True, positive=("sigma_s_min", "sigma_y"),
                            why="(penalties are subtracted, bonuses added)")
        if not 0 < self.discount <= 1:
            raise ValueError(f"RewardWeights.discount must be in (0, 1], got {self.discount!r}")
        if self.v_max <= self.v_min:
            raise ValueError(f"RewardWeights.v_max ({self.v_max}) must exceed v_min ({self.v_min})")

    def interaction_vector(self, length: float) -> np.ndarray:
        """(w_proximity, w_collision, sigma_s_min, headway, sigma_y, length + crossover_gap) for
        ``interaction_step``; ``length`` [m] is the car length."""
        return np.array([self.w_proximity, self.w_collision, self.sigma_s_min, self.headway, self.sigma_y,
                         length + self.crossover_gap])


def discounts(w: RewardWeights, n_steps: int) -> np.ndarray:
    """gamma^k, k = 0 .. n_steps - 1."""
    return w.discount ** np.arange(n_steps)


def urgency(w: RewardWeights, road: WeavingRoad, s: np.ndarray) -> np.ndarray:
    """u(s) = 1 + urgency_gain clip((s - weave_start) / (weave_end - weave_start), 0, 1)^2."""
    frac = np.clip((s - road.weave_start_x) / (road.weave_end_x - road.weave_start_x), 0.0, 1.0)
    return 1.0 + w.urgency_gain * frac ** 2


def robot_reward(w: RewardWeights, traj: RobotRollout, road: WeavingRoad, goal_y: float, lane_y: float, dt: float,
                 a_prev: float) -> np.ndarray:
    """Discounted sum of the robot-only terms per candidate, (C,); ``lane_y`` is the centre of the robot's
    lane at planning time, ``a_prev`` [m/s^2] the acceleration applied just before the plan (first jerk)."""
    s, y, v, ay, a = traj.s[:, 1:], traj.y[:, 1:], traj.v[:, 1:], traj.ay[:, 1:], traj.a
    off = (y - goal_y) / road.lane_width
    outside = (s < road.weave_start_x) | (s > road.weave_end_x)
    jerk = np.diff(a, axis=1, prepend=a_prev) / dt
    r = (-w.w_lane * urgency(w, road, s) * off ** 2 - w.w_outside * outside * ((y - lane_y) / road.lane_width) ** 2
         - w.w_speed * (np.maximum(v - w.v_max, 0.0) ** 2 + np.maximum(w.v_min - v, 0.0) ** 2)
         - w.w_accel * (a ** 2 + ay ** 2) - w.w_jerk * jerk ** 2)
    return r @ discounts(w, r.shape[1])


def crossover_weight(w: RewardWeights, traj: RobotRollout, road: WeavingRoad) -> np.ndarray:
    """w_crossover u(s) per candidate and state (C, T + 1)."""
    return np.ascontiguousarray(w.w_crossover * urgency(w, road, traj.s))


@njit(cache=True)
def interaction_step(ds, dy, v_robot, cross_w, length, width, wv):
    """(reward, collided) of one step for centre offsets (ds, dy) [m] of two aligned boxes of
    ``length`` x ``width``; ``cross_w`` from ``crossover_weight``, ``wv`` from ``interaction_vector``."""
    gs = max(abs(ds) - length, 0.0)
    gy = max(abs(dy) - width, 0.0)
    sigma_s = max(wv[2], wv[3] * v_robot)
    q = (gs / sigma_s) ** 2 + (gy / wv[4]) ** 2
    r = -wv[0] * math.exp(-q) if q < 40.0 else 0.0
    r += cross_w * min(abs(ds) / wv[5], 1.0)
    hit = gs == 0.0 and gy == 0.0
    if hit:
        r -= wv[1]
    return r, hit


@njit(cache=True)
def _obstacle_kernel(s, y, v, obs_s, obs_y, length, width, wv, disc):
    c, t = s.shape[0], s.shape[1] - 1
    out = np.zeros(c)
    hit_any = np.zeros(c, dtype=np.bool_)
    for i in range(c):
        for k in range(t):
            r, hit = interaction_step(obs_s[k + 1] - s[i, k + 1], obs_y[k + 1] - y[i, k + 1], v[i, k + 1],
                                      0.0, length, width, wv)
            out[i] += disc[k] * r
            hit_any[i] |= hit
    return out, hit_any


def obstacle_reward(w: RewardWeights, traj: RobotRollout, obs_s: np.ndarray, obs_y: np.ndarray,
                    length: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Discounted proximity/collision reward and any-collision flag per candidate (C,) against one
    deterministic obstacle trajectory ``obs_s``, ``obs_y`` (T + 1,) [m] (a car at constant velocity)."""
    obs_s = np.ascontiguousarray(obs_s, dtype=float)
    obs_y = np.ascontiguousarray(obs_y, dtype=float)
    if obs_s.shape != (traj.s.shape[1],) or obs_y.shape != obs_s.shape:
        raise ValueError(f"obstacle trajectory must have shape ({traj.s.shape[1]},), got {obs_s.shape}, {obs_y.shape}")
    return _obstacle_kernel(traj.s, traj.y, traj.v, obs_s, obs_y, float(length), float(width),
                            w.interaction_vector(length), discounts(w, traj.s.shape[1] - 1))
