"""Bayesian filtering of the human's intent from the observed joint history.

Intent follows a Markov chain that switches to a uniformly drawn intent at ``switch_rate`` [1/s]; each
observed transition (human k -> k+1, robot at k) has likelihood

    N(a_obs; a_i, obs_sigma_a^2) N(c_obs; c_i, obs_sigma_vy^2)

where a_obs = (v_{k+1} - v_k) / dt, c_obs = vy_k + (vy_{k+1} - vy_k) / min(dt / tau, 1) is the lateral
speed command implied by the first-order lateral response, and a_i, c_i are intent i's predictions
(``human_model.intent_command`` with the robot extrapolated at constant speed for the anticipation).
Observed at the model's step, the residuals are exactly the model's process noise (sigma_a, sigma_vy).  The forward recursion is

    p <- (1 - eps) p + eps / 4,  eps = 1 - exp(-switch_rate dt);   p_i <- p_i L_i / sum_k p_k L_k.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .human_model import H_ANTICIP, H_TAU_Y, N_INTENTS, HumanModelParams, intent_command


@njit(cache=True)
def _loglik_kernel(human, robot, dts, y_own, y_goal, lane_width, length, p, sig_a, sig_vy):
    n = dts.shape[0]
    out = np.empty((n, N_INTENTS))
    for k in range(n):
        s, y, v, vy = human[k, 0], human[k, 1], human[k, 2], human[k, 3]
        s_r, y_r, v_r = robot[k, 0], robot[k, 1], robot[k, 2]
        dt = dts[k]
        a_obs = (human[k + 1, 2] - v) / dt
        for i in range(N_INTENTS):
            a, vy_cmd = intent_command(i, s, y, v, s_r, y_r, v_r, s_r + v_r * p[H_ANTICIP], y_own[k],
                                       y_goal[k], lane_width, length, p, 1.0, 1.0)
            if v + a * dt < 0.0:  # stopped: the applied acceleration is what brings v to 0
                a = -v / dt
            ea = (a_obs - a) / sig_a
            ey = (vy + (human[k + 1, 3] - vy) / min(dt / p[H_TAU_Y], 1.0) - vy_cmd) / sig_vy
            out[k, i] = -0.5 * (ea * ea + ey * ey) - math.log(2.0 * math.pi * sig_a * sig_vy)
    return out


def transition_log_likelihoods(params: HumanModelParams, human: np.ndarray, robot: np.ndarray, dts: np.ndarray,
                               y_own: np.ndarray, y_goal: np.ndarray, lane_width: float,
                               length: float) -> np.ndarray:
    """log L (N, 4) of N observed transitions: ``human`` (N + 1, 4) road-frame states (s, y, v, vy),
    ``robot`` (N, 3) (s, y, v) at the transitions' starts, ``dts`` (N,) > 0 [s], the human's own / goal
    lane y (N,) per transition."""
    human = np.ascontiguousarray(human, dtype=float)
    robot = np.ascontiguousarray(robot, dtype=float)
    dts = np.ascontiguousarray(dts, dtype=float)
    n = dts.shape[0]
    if human.shape != (n + 1, 4) or robot.shape != (n, 3):
        raise ValueError(f"need human (N + 1, 4) and robot (N, 3) for N = {n} transitions, got "
                         f"{human.shape} and {robot.shape}")
    if n and not (dts > 0).all():
        raise ValueError("transition durations dts must be > 0 s")
    return _loglik_kernel(human, robot, dts, np.ascontiguousarray(y_own, dtype=float),
                          np.ascontiguousarray(y_goal, dtype=float), float(lane_width), float(length),
                          params.packed(), params.obs_sigma_a, params.obs_sigma_vy)


def filter_each(posteriors: np.ndarray, loglik: np.ndarray, dts: np.ndarray, switch_rate: float) -> np.ndarray:
    """One transition of each of N independent intent posteriors (N, 4): log-likelihoods ``loglik`` (N, 4)
    over ``dts`` (N,) [s]; the module docstring's recursion, row by row the same operations."""
    logp = np.log(np.maximum(np.asarray(posteriors, dtype=float), 1e-300))
    eps = np.array([1.0 - math.exp(-switch_rate * dt) for dt in dts]).reshape(-1, 1)
    p = np.exp(logp - logp.max(axis=1, keepdims=True))
    p = (1.0 - eps) * p / p.sum(axis=1, keepdims=True) + eps / N_INTENTS
    logp = np.log(p) + loglik
    logp -= logp.max(axis=1, keepdims=True)
    p = np.exp(logp)
    return p / p.sum(axis=1, keepdims=True)


def filter_posterior(posterior: np.ndarray, loglik: np.ndarray, dts: np.ndarray, switch_rate: float) -> np.ndarray:
    """Forward recursion of the intent posterior (4,) over transitions ``loglik`` (N, 4) of ``dts`` (N,)."""
    p = np.asarray(posterior, dtype=float).reshape(1, N_INTENTS)
    for i in range(len(dts)):
        p = filter_each(p, loglik[i:i + 1], dts[i:i + 1], switch_rate)
    return p[0] if len(dts) else p[0] / p[0].sum()
