"""Bayesian intent filter: likelihood against an independent Gaussian evaluation, posterior
concentrating on the generating intent, and following an intent switch."""

import math

import numpy as np
import pytest

from weaving_cosim.planning.actions import ActionLibrary, rollout
from weaving_cosim.planning.human_model import (ACCELERATE, INTENTS, KEEP, YIELD, HumanModelParams, HumanSamples,
                                                sample_human)
from weaving_cosim.planning.intent_filter import filter_posterior, transition_log_likelihoods

LANE, L = 3.7, 3.797


def simulate(intent, p, n=20, seed=0, v0=8.0):
    lib = ActionLibrary()
    robot = rollout(lib, (0.0, 0.0, v0, 0.0, 0.0), np.zeros((1, n)), np.zeros((1, n)))
    rng = np.random.default_rng(seed)
    sm = HumanSamples(intents=np.array([intent]), scales=np.ones((1, 2)), noise=rng.standard_normal((1, n, 2)))
    h = sample_human(p, sm, (0.0, LANE, v0, 0.0), robot, (LANE, 0.0), LANE, L, 0.1)[0, 0]
    rob = np.stack([robot.s[0, :-1], robot.y[0, :-1], robot.v[0, :-1]], axis=1)
    return h, rob


def loglik(p, h, rob):
    n = rob.shape[0]
    return transition_log_likelihoods(p, h, rob, np.full(n, 0.1), np.full(n, LANE), np.zeros(n), LANE, L)


def test_keep_likelihood_is_the_gaussian_of_the_residuals():
    p = HumanModelParams(obs_sigma_a=0.5, obs_sigma_vy=0.2, lateral_lag=0.3)
    h = np.array([[0.0, LANE, 8.0, 0.0], [0.8, LANE + 0.01, 8.07, 0.03]])
    rob = np.array([[-30.0, 0.0, 8.0]])  # robot far behind: no following, no gap logic matters for KEEP
    ll = transition_log_likelihoods(p, h, rob, np.array([0.1]), np.array([LANE]), np.array([0.0]), LANE, L)
    a_obs = 0.7
    vy_cmd_obs = 0.0 + 0.03 / (0.1 / 0.3)
    vy_cmd_keep = 0.0  # target = own lane, at its centre
    exp = (-0.5 * ((a_obs / 0.5) ** 2 + ((vy_cmd_obs - vy_cmd_keep) / 0.2) ** 2)
           - math.log(2 * math.pi * 0.5 * 0.2))
    assert ll[0, KEEP] == pytest.approx(exp)


@pytest.mark.parametrize("intent", [YIELD, ACCELERATE, KEEP])
def test_posterior_concentrates_on_the_generating_intent(intent):
    p = HumanModelParams(sigma_a=0.3, sigma_vy=0.1)
    h, rob = simulate(intent, p, n=15, seed=intent)
    post = filter_posterior(p.prior_array(), loglik(p, h, rob), np.full(15, 0.1), p.switch_rate)
    assert post.sum() == pytest.approx(1.0)
    assert int(np.argmax(post)) == intent and post[intent] > 0.9, dict(zip(INTENTS, post))


def test_filter_follows_an_intent_switch():
    p = HumanModelParams(sigma_a=0.3, sigma_vy=0.1, switch_rate=0.2)
    h1, r1 = simulate(KEEP, p, n=15, seed=4)
    post = filter_posterior(p.prior_array(), loglik(p, h1, r1), np.full(15, 0.1), p.switch_rate)
    assert int(np.argmax(post)) == KEEP
    # then the human starts braking hard (a yielder): a few observations flip the belief
    h2 = h1[-1:].copy().repeat(11, axis=0)
    for k in range(1, 11):
        h2[k, 2] = h2[k - 1, 2] - 0.2
        h2[k, 0] = h2[k - 1, 0] + 0.1 * 0.5 * (h2[k, 2] + h2[k - 1, 2])
    r2 = np.stack([r1[-1, 0] + 0.8 * np.arange(1, 11), np.zeros(10), np.full(10, 8.0)], axis=1)
    post = filter_posterior(post, loglik(p, h2, r2), np.full(10, 0.1), p.switch_rate)
    assert int(np.argmax(post)) == YIELD


def test_no_transitions_keeps_the_prior_and_shapes_are_checked():
    p = HumanModelParams()
    assert np.allclose(filter_posterior(p.prior_array(), np.empty((0, 4)), np.empty(0), 0.1), p.prior_array())
    with pytest.raises(ValueError, match="transitions"):
        transition_log_likelihoods(p, np.zeros((3, 4)), np.zeros((1, 3)), np.ones(1), np.zeros(1), np.zeros(1), 3.7, L)
    with pytest.raises(ValueError, match="dts"):
        transition_log_likelihoods(p, np.zeros((2, 4)), np.zeros((1, 3)), np.zeros(1), np.zeros(1), np.zeros(1), 3.7, L)
