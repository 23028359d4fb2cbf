"""Stand-in generative model of the human driver: a mixture of interpretable intents.

Replaces the paper's learned conditional model (CVAE) with four intents, each a feedback law over the
joint state that reacts to the robot's *candidate* future (the robot position ``anticipation`` s ahead):

- YIELD: brake at ``a_yield`` until the robot is ``merge_gap`` ahead, then match its speed and merge
  behind it into the human's goal lane (gap acceptance);
- ACCELERATE: accelerate at ``a_accel`` until ``merge_gap`` ahead of the robot, then merge in front;
- KEEP: hold speed and lane;
- CARELESS: drift laterally toward the robot at ``careless_speed``, ignoring it longitudinally.

All but CARELESS also follow the robot when it is ahead in their lane: a <= k_g (gap - g0 - T_h v)
+ k_v (v_R - v).  Road coordinates (s along the road, y lateral); the human's state is (s, y, v, y')
with v the along-road speed.  One step of ``dt``:

  a = clip(a_intent, -brake_max, accel_max) + sigma_a eps_a,   v+ = max(v + a dt, 0)
  y'_cmd = clip(k_y (y_target - y), +-v_lat),   y'+ = y' + (y'_cmd + sigma_vy eps_y - y') min(dt / tau, 1)

Samples share their noise and intent across robot candidates (common random numbers), which is what
hindsight optimisation needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..validation import check_number_fields
from .actions import RobotRollout
from .reward import RewardWeights, discounts, interaction_step

YIELD, ACCELERATE, KEEP, CARELESS = 0, 1, 2, 3
INTENTS = ("yield", "accelerate", "keep", "careless")
N_INTENTS = 4

# Packed parameter indices (``HumanModelParams.packed``).
(H_A_YIELD, H_A_ACCEL, H_MERGE_GAP, H_ANTICIP, H_K_Y, H_V_LAT, H_V_CARELESS, H_TAU_Y, H_K_V, H_HEADWAY,
 H_MIN_GAP, H_K_GAP, H_BRAKE, H_ACCEL_MAX, H_SIGMA_A, H_SIGMA_VY) = range(16)


@dataclass(frozen=True)
class HumanModelParams:
    """Parameters of the intent mixture (SI units).  ``fit_human_model`` estimates them from logs."""

    prior: tuple[float, float, float, float] = (0.3, 0.3, 0.3, 0.1)
    """Prior intent probabilities (yield, accelerate, keep, careless)."""
    a_yield: float = 2.0
    """Braking of a yielding human [m/s^2] (> 0)."""
    a_accel: float = 1.5
    """Acceleration of a human going ahead [m/s^2]."""
    merge_gap: float = 7.0
    """Centre-to-centre longitudinal offset [m] past which the human merges."""
    anticipation: float = 0.3
    """How far ahead [s] along the robot's plan the human looks when accepting a gap."""
    lateral_gain: float = 1.0
    """k_y [1/s]."""
    lane_change_speed: float = 1.0
    """Peak lateral speed of a lane change [m/s]."""
    careless_speed: float = 0.8
    """Lateral drift speed of a careless human [m/s]."""
    lateral_lag: float = 0.3
    """tau [s] of the lateral speed response."""
    speed_gain: float = 0.5
    """k_v [1/s]: speed matching."""
    headway: float = 1.0
    """T_h [s] when following the robot."""
    min_gap: float = 2.0
    """g0 [m] bumper to bumper when following."""
    gap_gain: float = 0.5
    """k_g [1/s^2]."""
    brake_max: float = 6.0
    accel_max: float = 3.0
    sigma_a: float = 0.4
    """Process noise of the acceleration [m/s^2]."""
    sigma_vy: float = 0.15
    """Process noise of the lateral speed command [m/s]."""
    obs_sigma_a: float = 1.0
    """Std of an observed acceleration about an intent's prediction [m/s^2] (intent filter)."""
    obs_sigma_vy: float = 0.3
    """Std of an observed lateral speed about an intent's prediction [m/s] (intent filter)."""
    switch_rate: float = 0.1
    """Intent switching rate [1/s] of the filter's Markov chain."""
    spread: float = 0.25
    """Log-normal std of the per-sample scale of a_yield / a_accel and of merge_gap."""

    def __post_init__(self) -> None:
        prior = tuple(float(p) for p in self.prior)
        object.__setattr__(self, "prior", prior)
        if len(prior) != N_INTENTS or not all(math.isfinite(p) and p >= 0 for p in prior) or sum(prior) <= 0:
            raise ValueError(f"HumanModelParams.prior must be {N_INTENTS} non-negative numbers "
                             f"{INTENTS} with a positive sum, got {prior!r}")
        check_number_fields(self, skip=("prior",), nonnegative=True,
                            positive=("lateral_lag", "obs_sigma_a", "obs_sigma_vy", "brake_max"))

    def prior_array(self) -> np.ndarray:
        p = np.asarray(self.prior)
        return p / p.sum()

    def packed(self) -> np.ndarray:
        """Vector for the compiled kernels (indices ``H_*``)."""
        return np.array([self.a_yield, self.a_accel, self.merge_gap, self.anticipation, self.lateral_gain,
                         self.lane_change_speed, self.careless_speed, self.lateral_lag, self.speed_gain,
                         self.headway, self.min_gap, self.gap_gain, self.brake_max, self.accel_max,
                         self.sigma_a, self.sigma_vy])


@njit(cache=True)
def intent_command(intent, s, y, v, s_r, y_r, v_r, s_look, y_own, y_goal, lane_width, length, p,
                   scale_a, scale_gap):
    """Mean (acceleration [m/s^2], lateral speed command [m/s]) of ``intent`` at human (s, y, v), robot
    (s_r, y_r, v_r) now and at s_look (the robot's position ``anticipation`` ahead)."""
    gap = p[H_MERGE_GAP] * scale_gap
    if intent == YIELD:
        if s_look - s > gap:
            a, tgt = p[H_K_V] * (v_r - v), y_goal
        else:
            a, tgt = -p[H_A_YIELD] * scale_a, y_own
    elif intent == ACCELERATE:
        if s - s_look > gap:
            a, tgt = 0.0, y_goal
        else:
            a, tgt = p[H_A_ACCEL] * scale_a, y_own
    elif intent == KEEP:
        a, tgt = 0.0, y_own
    else:
        a, tgt = 0.0, y_r
    v_lat = p[H_V_CARELESS] if intent == CARELESS else p[H_V_LAT]
    vy_cmd = min(max(p[H_K_Y] * (tgt - y), -v_lat), v_lat)
    if intent != CARELESS and s_r > s and abs(y_r - y) < 0.75 * lane_width:
        a_follow = (p[H_K_GAP] * (s_r - s - length - p[H_MIN_GAP] - p[H_HEADWAY] * v)
                    + p[H_K_V] * (v_r - v))
        a = min(a, a_follow)
    return min(max(a, -p[H_BRAKE]), p[H_ACCEL_MAX]), vy_cmd


@njit(cache=True)
def human_advance(s, y, v, vy, a, vy_cmd, dt, tau):
    """One step of the human's along-road double integrator and first-order lateral speed response."""
    v1 = max(v + a * dt, 0.0)
    vy1 = vy + (vy_cmd - vy) * min(dt / tau, 1.0)
    return s + 0.5 * (v + v1) * dt, y + 0.5 * (vy + vy1) * dt, v1, vy1


@njit(cache=True, fastmath=True)
def _tree_kernel(intents, scales, noise, h0, rs, ry, rv, cross, n_look, lanes, lane_width, length, width, p,
                 dt, wv, disc, branching, n_plies, first_step, robot_first, store, out):
    """Every sample j against every candidate c, sharing work along the action tree: candidates are
    lexicographic, so c and c - 1 agree on their first L plies; steps k < first_step[L] (whose human and
    robot states depend on those plies only) are reused from candidate c - 1.  From there on, while each
    step's command comes out equal to c - 1's, the human states are c - 1's too (same state, same command,
    same noise); such a step is reused whole while k + 1 < robot_first[L] (the new plies reach it only
    through the look-ahead s_look), and only rescored against the new robot state after that.

    Returns the discounted interaction reward and the collided flag (S, C); fills ``out`` (S, C, T + 1, 4)
    with the human states when ``store``."""
    n_s, (n_c, t1) = intents.shape[0], rs.shape
    reward = np.zeros((n_s, n_c))
    hit_any = np.zeros((n_s, n_c), dtype=np.bool_)
    sig_a, sig_vy, tau = p[H_SIGMA_A], p[H_SIGMA_VY], p[H_TAU_Y]
    for j in range(n_s):
        buf = np.empty((t1, 4))
        cmd = np.empty((t1, 2))
        cum = np.zeros(t1)
        cum_hit = np.zeros(t1, dtype=np.bool_)
        buf[0, 0], buf[0, 1], buf[0, 2], buf[0, 3] = h0[0], h0[1], h0[2], h0[3]
        intent, scale_a, scale_gap = intents[j], scales[j, 0], scales[j, 1]
        for c in range(n_c):
            k0, rf = 0, 0
            if c > 0:
                z, q = 0, c
                while q % branching == 0 and z < n_plies:
                    z += 1
                    q //= branching
                k0, rf = first_step[n_plies - 1 - z], robot_first[n_plies - 1 - z]
            s, y, v, vy = buf[k0, 0], buf[k0, 1], buf[k0, 2], buf[k0, 3]
            reuse = c > 0
            for k in range(k0, t1 - 1):
                kl = min(k + n_look, t1 - 1)
                a, vy_cmd = intent_command(intent, s, y, v, rs[c, k], ry[c, k], rv[c, k], rs[c, kl],
                                           lanes[0], lanes[1], lane_width, length, p, scale_a, scale_gap)
                if reuse and a == cmd[k, 0] and vy_cmd == cmd[k, 1]:
                    s, y, v, vy = buf[k + 1, 0], buf[k + 1, 1], buf[k + 1, 2], buf[k + 1, 3]
                    if k + 1 < rf:
                        continue
                else:
                    reuse = False
                    cmd[k, 0], cmd[k, 1] = a, vy_cmd
                    s, y, v, vy = human_advance(s, y, v, vy, a + sig_a * noise[j, k, 0],
                                                vy_cmd + sig_vy * noise[j, k, 1], dt, tau)
                    buf[k + 1, 0], buf[k + 1, 1], buf[k + 1, 2], buf[k + 1, 3] = s, y, v, vy
                r, h = interaction_step(s - rs[c, k + 1], y - ry[c, k + 1], rv[c, k + 1], cross[c, k + 1], length,
                                        width, wv)
                cum[k + 1] = cum[k] + disc[k] * r
                cum_hit[k + 1] = cum_hit[k] or h
            reward[j, c] = cum[t1 - 1]
            hit_any[j, c] = cum_hit[t1 - 1]
            if store:
                out[j, c] = buf
    return reward, hit_any


def first_steps(steps_per_ply: int, n_plies: int, n_steps: int, n_look: int) -> tuple[np.ndarray, np.ndarray]:
    """(first_step, robot_first), each indexed by L = 0 .. n_plies: the first step k whose result depends
    on more than the first L chosen plies, and the first robot state i that does (n_steps, n_steps + 1 if
    none).  Robot state i depends on max(0, floor((i - 1) / steps_per_ply)) chosen plies (segment 0 is the
    committed ply); step k reads robot states k, k + 1 and k + n_look."""
    def plies_of(i):
        return min(max(0, (i - 1) // steps_per_ply), n_plies)
    dep = np.maximum.accumulate([max(plies_of(k + 1), plies_of(min(k + n_look, n_steps))) for k in range(n_steps)])
    states = [plies_of(i) for i in range(n_steps + 1)]
    first = [int(np.searchsorted(dep, L, side="right")) for L in range(n_plies + 1)]
    robot = [int(np.searchsorted(states, L, side="right")) for L in range(n_plies + 1)]
    return np.array(first, dtype=np.int64), np.array(robot, dtype=np.int64)


@dataclass(frozen=True)
class HumanSamples:
    """Common random numbers of S human samples: intent (S,), scales (S, 2) of (a_yield or a_accel,
    merge_gap), and standard-normal noise (S, T, 2) of (acceleration, lateral speed)."""

    intents: np.ndarray
    scales: np.ndarray
    noise: np.ndarray


def draw_samples(rng: np.random.Generator, posterior, n_samples: int, n_steps: int,
                 params: HumanModelParams) -> HumanSamples:
    """Intents by systematic resampling of ``posterior`` (4,) (each intent gets round(S p) samples up to
    one), per-sample log-normal scales and N(0, 1) noise."""
    post = np.asarray(posterior, dtype=float)
    if post.shape != (N_INTENTS,) or not np.isfinite(post).all() or (post < 0).any() or post.sum() <= 0:
        raise ValueError(f"posterior must be {N_INTENTS} non-negative probabilities, got {posterior!r}")
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples!r}")
    cdf = np.cumsum(post / post.sum())
    u = (rng.random() + np.arange(n_samples)) / n_samples
    intents = np.minimum(np.searchsorted(cdf, u, side="right"), N_INTENTS - 1).astype(np.int64)
    scales = np.exp(params.spread * rng.standard_normal((n_samples, 2)))
    noise = rng.standard_normal((n_samples, n_steps, 2))
    return HumanSamples(intents=intents, scales=scales, noise=noise)


def _run_tree(params, samples, human0, robot, cross, lanes, lane_width, length, width, dt, tree, wv, disc, store):
    h0 = np.asarray(human0, dtype=float)
    if h0.shape != (4,) or not np.isfinite(h0).all():
        raise ValueError(f"human0 must be a finite (s, y, v, vy) state, got {human0!r}")
    n_c, t1 = robot.s.shape
    branching, n_plies, steps_per_ply = tree
    if branching ** n_plies != n_c:
        raise ValueError(f"tree {branching} ** {n_plies} does not match {n_c} robot candidates")
    if samples.noise.shape[1] < t1 - 1:
        raise ValueError(f"samples hold {samples.noise.shape[1]} noise steps, the rollout needs {t1 - 1}")
    n_look = int(round(params.anticipation / dt))
    first, robot_first = first_steps(steps_per_ply, n_plies, t1 - 1, n_look)
    out = np.empty((samples.intents.size, n_c, t1, 4) if store else (1, 1, 1, 4))
    reward, hit = _tree_kernel(samples.intents, samples.scales, samples.noise, h0, robot.s, robot.y, robot.v,
                               np.ascontiguousarray(cross, dtype=float), n_look, np.asarray(lanes, dtype=float), float(lane_width), float(length),
                               float(width), params.packed(), float(dt), np.asarray(wv, dtype=float),
                               np.asarray(disc, dtype=float), branching, n_plies, first, robot_first, store, out)
    return reward, hit, out


def sample_human(params: HumanModelParams, samples: HumanSamples, human0, robot: RobotRollout,
                 lanes: tuple[float, float], lane_width: float, length: float, dt: float,
                 tree: tuple[int, int, int]) -> np.ndarray:
    """Human trajectories (S, C, T + 1, 4) of (s, y, v, vy) for every sample against every robot
    candidate; ``lanes`` = (human's own lane y, human's goal lane y) [m], ``length`` the car length [m],
    ``tree`` = (actions per ply, plies, steps per ply) of the candidates (``ActionLibrary``)."""
    zero = RewardWeights(w_proximity=0.0, w_collision=0.0)
    return _run_tree(params, samples, human0, robot, np.zeros(robot.s.shape), lanes, lane_width, length, 1.0,
                     dt, tree, zero.interaction_vector(length), np.ones(robot.s.shape[1] - 1), True)[2]


def score_interaction(params: HumanModelParams, samples: HumanSamples, human0, robot: RobotRollout,
                      cross: np.ndarray, lanes: tuple[float, float], lane_width: float, length: float,
                      width: float, dt: float, tree: tuple[int, int, int],
                      weights: RewardWeights) -> tuple[np.ndarray, np.ndarray]:
    """Discounted interaction reward (S, C) of each sample against each candidate and whether that
    outcome collides (S, C): the ``sample_human`` rollout scored by ``reward.interaction_step`` on the
    fly (no trajectory storage); ``cross`` (C, T + 1) from ``reward.crossover_weight``, ``width`` the car
    width of the overlap test."""
    return _run_tree(params, samples, human0, robot, cross, lanes, lane_width, length, width, dt, tree,
                     weights.interaction_vector(length), discounts(weights, robot.s.shape[1] - 1), False)[:2]
