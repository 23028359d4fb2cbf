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
from .chunks import run_chunks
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


@njit(cache=True, inline="always")  # shared with fastmath kernels (``_numba_cache``: fastmath callers)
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
    a_follow = (p[H_K_GAP] * (s_r - s - length - p[H_MIN_GAP] - p[H_HEADWAY] * v)
                + p[H_K_V] * (v_r - v))
    follow = (intent != CARELESS) & (s_r > s) & (abs(y_r - y) < 0.75 * lane_width)  # a select, not a branch
    a = min(a, a_follow) if follow else a
    return min(max(a, -p[H_BRAKE]), p[H_ACCEL_MAX]), vy_cmd


@njit(cache=True, inline="always")  # shared with fastmath kernels (``_numba_cache``: fastmath callers)
def human_advance(s, y, v, vy, a, vy_cmd, dt, tau):
    """One step of the human's along-road double integrator and first-order lateral speed response."""
    v1 = max(v + a * dt, 0.0)
    vy1 = vy + (vy_cmd - vy) * min(dt / tau, 1.0)
    return s + 0.5 * (v + v1) * dt, y + 0.5 * (vy + vy1) * dt, v1, vy1


@njit(cache=True)
def _first_change(bits, c):
    """First column at which row c of ``bits`` (a float array's int64 view: exact) differs from row c - 1
    (the row length if none)."""
    for i in range(bits.shape[1]):
        if bits[c, i] != bits[c - 1, i]:
            return i
    return bits.shape[1]


@njit(cache=True, fastmath=True, nogil=True)
def _tree_kernel(c0, c1, intents, scales, noise, h0, rs, ry, rv, cross, bits_s, bits_y, bits_v, bits_x, n_look,
                 lanes, lane_width, length, width, p, dt, wv, disc, store, out, reward, hit_any):
    """Every sample j against the candidates c0 <= c < c1, sharing work with candidate c - 1 (the candidates of an
    action tree in lexicographic order share the states of their common plies; the lateral and the
    longitudinal command are separate, so siblings often share the robot's s and v to the end).  Step k
    of the human reads the robot's (s, y, v) at k and s at k + n_look; with m the first robot state at
    which c's (s, y, v) differ from c - 1's (exact comparisons of ``bits``, the int64 views of rs, ry,
    rv and cross), the steps k < kc = min(m, m_s - n_look) (m_s: first differing s; KEEP and CARELESS,
    which ignore the look-ahead: kc = m) have c - 1's command and human state; the score of step k (which
    reads state k + 1 and the crossover weight there) is c - 1's while k + 1 < rf = min(m, m_cross).  From
    kc on, while each step's command comes out equal to c - 1's, the human states are c - 1's too (same
    state, same command, same noise): reused whole while k + 1 < rf, else rescored.  Candidates outer,
    samples inner: each candidate's robot states are read once.

    Candidate c0 shares nothing (a chunk: ``chunks``), so any split gives the same numbers.  Writes
    the discounted interaction reward and the collided flag into columns c0 .. c1 - 1 of ``reward`` and
    ``hit_any`` (S, C), and the human states into ``out`` (S, C, T + 1, 4) when ``store``."""
    n_s, t1 = intents.shape[0], rs.shape[1]
    buf = np.empty((n_s, t1, 4))
    cmd = np.empty((n_s, t1, 2))
    cum = np.zeros((n_s, t1))
    cum_hit = np.zeros((n_s, t1), dtype=np.bool_)
    sig_a, sig_vy, tau = p[H_SIGMA_A], p[H_SIGMA_VY], p[H_TAU_Y]
    for j in range(n_s):
        buf[j, 0, 0], buf[j, 0, 1], buf[j, 0, 2], buf[j, 0, 3] = h0[0], h0[1], h0[2], h0[3]
    kc_look, kc_now, rf = 0, 0, 0
    for c in range(c0, c1):
        if c > c0:
            m_s = _first_change(bits_s, c)
            m = min(m_s, _first_change(bits_y, c), _first_change(bits_v, c))
            kc_look, kc_now = max(min(m, m_s - n_look), 0), m
            rf = min(m, _first_change(bits_x, c)) if cross.size else m
        for j in range(n_s):
            intent, scale_a, scale_gap = intents[j], scales[j, 0], scales[j, 1]
            kc = kc_look if intent == YIELD or intent == ACCELERATE else kc_now
            k0 = max(min(kc, rf - 1), 0)
            s, y, v, vy = buf[j, k0, 0], buf[j, k0, 1], buf[j, k0, 2], buf[j, k0, 3]
            reuse = c > c0
            for k in range(k0, t1 - 1):
                if k < kc:
                    s, y, v, vy = buf[j, k + 1, 0], buf[j, k + 1, 1], buf[j, k + 1, 2], buf[j, k + 1, 3]
                else:
                    kl = min(k + n_look, t1 - 1)
                    a, vy_cmd = intent_command(intent, s, y, v, rs[c, k], ry[c, k], rv[c, k], rs[c, kl], lanes[0],
                                               lanes[1], lane_width, length, p, scale_a, scale_gap)
                    if reuse and a == cmd[j, k, 0] and vy_cmd == cmd[j, k, 1]:
                        s, y, v, vy = buf[j, k + 1, 0], buf[j, k + 1, 1], buf[j, k + 1, 2], buf[j, k + 1, 3]
                        if k + 1 < rf:
                            continue
                    else:
                        reuse = False
                        cmd[j, k, 0], cmd[j, k, 1] = a, vy_cmd
                        s, y, v, vy = human_advance(s, y, v, vy, a + sig_a * noise[j, k, 0],
                                                    vy_cmd + sig_vy * noise[j, k, 1], dt, tau)
                        buf[j, k + 1, 0], buf[j, k + 1, 1], buf[j, k + 1, 2], buf[j, k + 1, 3] = s, y, v, vy
                r, h = interaction_step(s - rs[c, k + 1], y - ry[c, k + 1], rv[c, k + 1],
                                        cross[c, k + 1] if cross.size else 0.0, length, width, wv)
                cum[j, k + 1] = cum[j, k] + disc[k] * r
                cum_hit[j, k + 1] = cum_hit[j, k] | h
            reward[j, c], hit_any[j, c] = cum[j, t1 - 1], cum_hit[j, t1 - 1]
            if store:
                out[j, c] = buf[j]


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


def _run_tree(params, samples, human0, robot, cross, lanes, lane_width, length, width, dt, wv, disc, store,
              threads=1):
    h0 = np.asarray(human0, dtype=float)
    if h0.shape != (4,) or not np.isfinite(h0).all():
        raise ValueError(f"human0 must be a finite (s, y, v, vy) state, got {human0!r}")
    n_c, t1 = robot.s.shape
    if samples.noise.shape[1] < t1 - 1:
        raise ValueError(f"samples hold {samples.noise.shape[1]} noise steps, the rollout needs {t1 - 1}")
    cross = np.zeros((0, 0)) if cross is None else np.ascontiguousarray(cross, dtype=float)
    if cross.size and cross.shape != (n_c, t1):
        raise ValueError(f"cross must be (C, T + 1) = {(n_c, t1)} crossover weights, got shape {cross.shape}")
    n_look = int(round(params.anticipation / dt))
    out = np.empty((samples.intents.size, n_c, t1, 4) if store else (1, 1, 1, 4))
    bits = [np.ascontiguousarray(a).view(np.int64) for a in (robot.s, robot.y, robot.v, cross)]
    reward = np.zeros((samples.intents.size, n_c))
    hit = np.zeros((samples.intents.size, n_c), dtype=np.bool_)
    args = (samples.intents, samples.scales, samples.noise, h0, robot.s, robot.y, robot.v, cross, *bits, n_look,
            np.asarray(lanes, dtype=float), float(lane_width), float(length), float(width), params.packed(), float(dt),
            np.asarray(wv, dtype=float), np.asarray(disc, dtype=float), store, out, reward, hit)
    run_chunks(_tree_kernel, n_c, threads, 1, args)
    return reward, hit, out


def sample_human(params: HumanModelParams, samples: HumanSamples, human0, robot: RobotRollout,
                 lanes: tuple[float, float], lane_width: float, length: float, dt: float) -> np.ndarray:
    """Human trajectories (S, C, T + 1, 4) of (s, y, v, vy) for every sample against every robot
    candidate; ``lanes`` = (human's own lane y, human's goal lane y) [m], ``length`` the car length [m].
    Work is shared with the previous candidate where the robot's states agree (``_tree_kernel``): the
    candidates of ``ActionLibrary.sequences()``, in their order, share most of it."""
    zero = RewardWeights(w_proximity=0.0, w_collision=0.0)
    return _run_tree(params, samples, human0, robot, None, lanes, lane_width, length, 1.0,
                     dt, zero.interaction_vector(length), np.ones(robot.s.shape[1] - 1), True)[2]


def score_interaction(params: HumanModelParams, samples: HumanSamples, human0, robot: RobotRollout,
                      cross: np.ndarray | None, lanes: tuple[float, float], lane_width: float, length: float,
                      width: float, dt: float, weights: RewardWeights, threads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Discounted interaction reward (S, C) of each sample against each candidate and whether that
    outcome collides (S, C): the ``sample_human`` rollout scored by ``reward.interaction_step`` on the
    fly (no trajectory storage); ``cross`` (C, T + 1) from ``reward.crossover_weight`` (None: no crossover
    bonus), ``width`` the car width of the overlap test; the candidates in ``threads`` chunks on as many
    threads (``chunks``: the same numbers)."""
    return _run_tree(params, samples, human0, robot, cross, lanes, lane_width, length, width, dt,
                     weights.interaction_vector(length), discounts(weights, robot.s.shape[1] - 1), False, threads)[:2]
