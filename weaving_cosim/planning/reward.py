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
from .chunks import run_chunks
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


def crossover_weight(w: RewardWeights, traj: RobotRollout, road: WeavingRoad) -> np.ndarray:
    """w_crossover u(s) per candidate and state (C, T + 1) (compiled ``urgency``, the same operations)."""
    out = np.empty(traj.s.shape)
    _crossover_kernel(traj.s, float(road.weave_start_x), float(road.weave_end_x - road.weave_start_x),
                      float(w.urgency_gain), float(w.w_crossover), out)
    return out


@njit(cache=True)
def _crossover_kernel(s, start, span, gain, weight, out):
    for i in range(s.shape[0]):
        for k in range(s.shape[1]):
            frac = min(max((s[i, k] - start) / span, 0.0), 1.0)
            out[i, k] = weight * (1.0 + gain * (frac * frac))


@njit(cache=True, inline="always")  # shared with fastmath kernels (``_numba_cache``: fastmath callers)
def interaction_step(ds, dy, v_robot, cross_w, length, width, wv):
    """(reward, collided) of one step for centre offsets (ds, dy) [m] of two aligned boxes of
    ``length`` x ``width``; ``cross_w`` from ``crossover_weight``, ``wv`` from ``interaction_vector``."""
    gs = max(abs(ds) - length, 0.0)
    gy = max(abs(dy) - width, 0.0)
    sigma_s = max(wv[2], wv[3] * v_robot)
    q = (gs / sigma_s) ** 2 + (gy / wv[4]) ** 2
    r = -wv[0] * math.exp(-q) if q < 40.0 else 0.0
    r += cross_w * min(abs(ds) / wv[5], 1.0)
    hit = (gs == 0.0) & (gy == 0.0)  # bitwise, no branch: whether the boxes overlap is data, not control flow
    r -= wv[1] * hit
    return r, hit


def _robot_vector(w: RewardWeights, road: WeavingRoad, goal_y: float, lane_y: float, dt: float,
                  a_prev: float) -> np.ndarray:
    return np.array([w.w_lane, w.urgency_gain, w.w_outside, w.w_speed, w.v_min, w.v_max, w.w_accel, w.w_jerk,
                     road.weave_start_x, road.weave_end_x, road.lane_width, goal_y, lane_y, dt, a_prev])


@njit(cache=True, inline="always")  # shared with fastmath kernels (``_numba_cache``: fastmath callers)
def _near_cars(s, y, v, c0, c1, i, obs_s, obs_y, cars, n_cars, length, width, wv, out):
    """How many of the cars ``cars[:n_cars]`` may at state i be within the proximity or overlap of some
    candidate c0 .. c1 - 1, written in their order into ``out``.  The others have q >= 40 in
    ``interaction_step`` against every one of those candidates (q bounded below from the candidates'
    extremes of s, y and v, with a margin far above rounding): reward exactly 0, no overlap."""
    s_lo, s_hi, y_lo, y_hi, v_hi = s[c0, i], s[c0, i], y[c0, i], y[c0, i], v[c0, i]
    for c in range(c0 + 1, c1):
        s_lo, s_hi = min(s_lo, s[c, i]), max(s_hi, s[c, i])
        y_lo, y_hi, v_hi = min(y_lo, y[c, i]), max(y_hi, y[c, i]), max(v_hi, v[c, i])
    sigma_s = max(wv[2], wv[3] * v_hi)
    n = 0
    for idx in range(n_cars):
        m = cars[idx]
        ds = max(obs_s[m, i] - s_hi, s_lo - obs_s[m, i], 0.0)
        dy = max(obs_y[m, i] - y_hi, y_lo - obs_y[m, i], 0.0)
        gs, gy = max(ds - length, 0.0), max(dy - width, 0.0)
        if (gs / sigma_s) ** 2 + (gy / wv[4]) ** 2 < 40.0 + 1e-6:
            out[n] = m
            n += 1
    return n


@njit(cache=True)
def _step_bounds(s, y, v, obs_s, obs_y, length, width, wv):
    """(near, n_near): near[i, :n_near[i]] lists the cars that at state i may be within the proximity or
    overlap of some candidate (``_near_cars`` over all candidates)."""
    n_c, t1 = s.shape
    near = np.zeros((t1, obs_s.shape[0]), dtype=np.int64)
    n_near = np.zeros(t1, dtype=np.int64)
    every = np.arange(obs_s.shape[0])
    for i in range(1, t1):
        n_near[i] = _near_cars(s, y, v, 0, n_c, i, obs_s, obs_y, every, every.size, length, width, wv, near[i])
    return near, n_near


@njit(cache=True, fastmath=True, nogil=True)
def _candidate_kernel(c0, c1, s, y, v, ay, a, rv, obs_s, obs_y, near, n_near, length, width, wv, disc, branching,
                      n_plies, robot_first, out, hit_any):
    """Robot-only terms plus every near car's proximity and overlap (pairs beyond q = 40 on one axis
    skipped), per candidate; with ``n_plies`` > 0 the candidates are a lexicographic tree and step k of candidate c (which reads states k .. k + 1)
    is reused from c - 1 when state k + 1 depends only on shared plies (k + 1 < robot_first[L]).  The
    states that differ among the ``branching`` candidates of one last-ply group check only the cars
    ``_near_cars`` finds near that group.  Writes candidates c0 .. c1 - 1 (c0 a multiple of ``branching``,
    sharing nothing: a chunk, ``chunks``) into ``out`` and ``hit_any`` (C,)."""
    t1 = s.shape[1]
    (w_lane, gain, w_out, w_speed, v_min, v_max, w_acc, w_jerk, ws, we, lw, goal_y, lane_y, dt, a_prev) = rv
    reach = math.sqrt(40.0) * (1.0 + 1e-9)  # beyond reach * sigma on either axis q >= 40: terms exactly 0
    cut_y = width + reach * wv[4]
    cum = np.zeros(t1)
    cum_hit = np.zeros(t1, dtype=np.bool_)
    i_group = robot_first[n_plies - 1] if n_plies > 0 else t1
    group, n_group = np.zeros_like(near), np.zeros_like(n_near)
    for c in range(c0, c1):
        k0 = 0
        if c > c0 and n_plies > 0:
            z, q = 0, c
            while q % branching == 0 and z < n_plies:
                z += 1
                q //= branching
            k0 = robot_first[n_plies - 1 - z] - 1
        if c % branching == 0:
            for i in range(i_group, t1):
                n_group[i] = _near_cars(s, y, v, c, c + branching, i, obs_s, obs_y, near[i], n_near[i], length,
                                        width, wv, group[i])
        for k in range(k0, t1 - 1):
            i = k + 1
            cars, n_cars = (group[i], n_group[i]) if i >= i_group else (near[i], n_near[i])
            frac = min(max((s[c, i] - ws) / (we - ws), 0.0), 1.0)
            off = (y[c, i] - goal_y) / lw
            r = -w_lane * (1.0 + gain * frac * frac) * off * off
            if s[c, i] < ws or s[c, i] > we:
                r -= w_out * ((y[c, i] - lane_y) / lw) ** 2
            r -= w_speed * (max(v[c, i] - v_max, 0.0) ** 2 + max(v_min - v[c, i], 0.0) ** 2)
            jerk = (a[c, k] - (a[c, k - 1] if k > 0 else a_prev)) / dt
            r -= w_acc * (a[c, k] ** 2 + ay[c, i] ** 2) + w_jerk * jerk * jerk
            h = False
            cut_s = length + reach * max(wv[2], wv[3] * v[c, i])
            for n in range(n_cars):
                m = cars[n]
                if abs(obs_s[m, i] - s[c, i]) < cut_s and abs(obs_y[m, i] - y[c, i]) < cut_y:
                    r_m, h_m = interaction_step(obs_s[m, i] - s[c, i], obs_y[m, i] - y[c, i], v[c, i], 0.0, length,
                                                width, wv)
                    r += r_m
                    h = h | h_m
            cum[i] = cum[k] + disc[k] * r
            cum_hit[i] = cum_hit[k] | h
        out[c] = cum[t1 - 1]
        hit_any[c] = cum_hit[t1 - 1]


def candidate_reward(w: RewardWeights, traj: RobotRollout, road: WeavingRoad, goal_y: float, lane_y: float,
                     dt: float, a_prev: float, cars: np.ndarray | None = None, length: float = 0.0,
                     width: float = 0.0, tree: tuple[int, int, int] | None = None,
                     threads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Discounted robot-only terms plus the proximity/collision terms against deterministic car tracks,
    per candidate: (reward (C,), collides with a car (C,)).

    ``lane_y`` is the centre of the robot's lane at planning time, ``a_prev`` [m/s^2] the acceleration
    applied just before the plan (first jerk); ``cars`` (M, T + 1, 2) the (s, y) [m] of M predicted cars
    (``traffic.constant_velocity``), boxes ``length`` x ``width``.  ``tree`` = (actions per ply, plies,
    steps per ply) when the candidates are ``ActionLibrary.sequences()`` (work shared along the tree).
    Cars a step's candidates all pass at q >= 40 are skipped (their terms are exactly 0), so the cost
    grows with the cars near the robot only.  ``threads``: the candidates in as many chunks on as many
    threads (``chunks``: the same numbers)."""
    n_c, t1 = traj.s.shape
    cars = np.zeros((0, t1, 2)) if cars is None else np.asarray(cars, dtype=float)
    if cars.ndim != 3 or cars.shape[1:] != (t1, 2) or not np.isfinite(cars).all():
        raise ValueError(f"cars must be finite (M, {t1}, 2) tracks of (s, y), got shape {cars.shape}")
    if len(cars) and not (length > 0 and width > 0):
        raise ValueError(f"car length and width must be > 0, got {length!r}, {width!r}")
    branching, n_plies, steps_per_ply = (1, 0, 1) if tree is None else tree
    if tree is not None and branching ** n_plies != n_c:
        raise ValueError(f"tree {branching} ** {n_plies} does not match {n_c} robot candidates")
    robot_first = np.array([(L + 1) * steps_per_ply + 1 for L in range(n_plies)] + [t1], dtype=np.int64)
    wv = w.interaction_vector(length)
    obs_s, obs_y = np.ascontiguousarray(cars[:, :, 0]), np.ascontiguousarray(cars[:, :, 1])
    near, n_near = _step_bounds(traj.s, traj.y, traj.v, obs_s, obs_y, float(length), float(width), wv)
    out, hit = np.empty(n_c), np.zeros(n_c, dtype=np.bool_)
    args = (traj.s, traj.y, traj.v, traj.ay, np.ascontiguousarray(traj.a),
            _robot_vector(w, road, goal_y, lane_y, dt, a_prev), obs_s, obs_y, near, n_near, float(length),
            float(width), wv, discounts(w, t1 - 1), branching, n_plies, robot_first, out, hit)
    run_chunks(_candidate_kernel, n_c, threads, branching, args)
    return out, hit
