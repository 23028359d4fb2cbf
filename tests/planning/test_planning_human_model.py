"""Human intent mixture: vectorised sampling size, tree sharing exact, each intent's law on simple
cases, plan-dependent reactions, common random numbers and systematic intent resampling."""

import numpy as np
import pytest

from weaving_cosim.planning.actions import ActionLibrary, candidate_commands, rollout
from weaving_cosim.planning.human_model import (ACCELERATE, CARELESS, KEEP, YIELD, HumanModelParams, HumanSamples,
                                                draw_samples, sample_human, score_interaction)
from weaving_cosim.planning.reward import RewardWeights

LIB = ActionLibrary()
L, W, LANE = 3.797, 1.87, 3.7


def library_rollout(v0=8.0):
    _, acc, yt = candidate_commands(LIB, (0.0, 0.0), (0.0, LANE))
    return rollout(LIB, (0.0, 0.0, v0, 0.0, 0.0), acc, yt)


def quiet(intent, n_steps=15):
    return HumanSamples(intents=np.array([intent]), scales=np.ones((1, 2)), noise=np.zeros((1, n_steps, 2)))


def test_sixteen_samples_by_4096_candidates_by_15_steps_in_one_call():
    p = HumanModelParams()
    samples = draw_samples(np.random.default_rng(0), p.prior_array(), 16, 15, p)
    out = sample_human(p, samples, (1.0, LANE, 8.0, 0.0), library_rollout(), (LANE, 0.0), LANE, L, 0.1)
    assert out.shape == (16, 4096, 16, 4) and np.isfinite(out).all()
    r, hit = score_interaction(p, samples, (1.0, LANE, 8.0, 0.0), library_rollout(), np.zeros((4096, 16)),
                               (LANE, 0.0), LANE, L, W, 0.1, RewardWeights())
    assert r.shape == hit.shape == (16, 4096)


def test_tree_shared_rollout_equals_independent_rollouts():
    p = HumanModelParams()
    samples = draw_samples(np.random.default_rng(1), p.prior_array(), 8, 15, p)
    _, acc, yt = candidate_commands(LIB, (0.0, 0.0), (0.0, LANE))
    full_robot = rollout(LIB, (0.0, 0.0, 8.0, 0.0, 0.0), acc, yt)
    full = sample_human(p, samples, (2.0, LANE, 8.0, 0.0), full_robot, (LANE, 0.0), LANE, L, 0.1)
    for c in np.random.default_rng(2).integers(0, 4096, 40):
        one_robot = rollout(LIB, (0.0, 0.0, 8.0, 0.0, 0.0), acc[c:c + 1], yt[c:c + 1])
        one = sample_human(p, samples, (2.0, LANE, 8.0, 0.0), one_robot, (LANE, 0.0), LANE, L, 0.1)
        assert np.array_equal(one[:, 0], full[:, c])


@pytest.mark.parametrize("human0", [(2.0, LANE, 8.0, 0.0), (-7.0, LANE, 9.5, -0.2), (9.0, 1.2, 7.0, -0.4)])
def test_tree_shared_scores_equal_independent_scores(human0):
    """The scoring tree reuses steps across candidates (shared plies, and look-ahead-only steps whose
    command is unchanged): bit-for-bit what each candidate scored on its own gives, proximity and
    collisions included."""
    p = HumanModelParams(anticipation=0.3)
    w = RewardWeights()
    samples = draw_samples(np.random.default_rng(4), p.prior_array(), 8, 15, p)
    _, acc, yt = candidate_commands(LIB, (1.0, 0.0), (0.0, LANE))
    full_robot = rollout(LIB, (0.0, 0.0, 8.0, 0.0, 0.0), acc, yt)
    cross = np.full(full_robot.s.shape, 2.0)
    full = score_interaction(p, samples, human0, full_robot, cross, (LANE, 0.0), LANE, L, W, 0.1, w)
    assert full[1].any() and not full[1].all()  # some outcomes collide: the test sees the collision flag
    for c in np.random.default_rng(5).integers(0, 4096, 60):
        one_robot = rollout(LIB, (0.0, 0.0, 8.0, 0.0, 0.0), acc[c:c + 1], yt[c:c + 1])
        one = score_interaction(p, samples, human0, one_robot, cross[c:c + 1], (LANE, 0.0), LANE, L, W, 0.1,
                                w)
        assert np.array_equal(one[0][:, 0], full[0][:, c]) and np.array_equal(one[1][:, 0], full[1][:, c])


def test_keep_intent_without_noise_holds_speed_and_lane():
    # human ahead of every robot candidate: nothing to follow, no gap logic for KEEP
    out = sample_human(HumanModelParams(), quiet(KEEP), (30.0, LANE, 9.0, 0.0), library_rollout(), (LANE, 0.0),
                       LANE, L, 0.1)
    assert np.allclose(out[..., 2], 9.0) and np.allclose(out[..., 1], LANE)
    assert np.allclose(out[0, 0, :, 0], 30.0 + 9.0 * 0.1 * np.arange(16))


def test_yield_brakes_at_a_yield_then_merges_behind_an_accelerating_robot():
    p = HumanModelParams(a_yield=2.0, merge_gap=6.0, anticipation=0.5)
    robot = rollout(LIB, (0.0, 0.0, 8.0, 0.0, 0.0), np.full((1, 40), 2.0), np.zeros((1, 40)))
    out = sample_human(p, quiet(YIELD, 40), (0.0, LANE, 8.0, 0.0), robot, (LANE, 0.0), LANE, L, 0.1)[0, 0]
    a = np.diff(out[:, 2]) / 0.1
    lead = robot.s[0, np.minimum(np.arange(40) + 5, 40)] - out[:-1, 0]
    braking = lead <= 6.0
    assert np.allclose(a[braking], -2.0)
    assert braking[0] and not braking[-1]
    first_ok = int(np.argmax(~braking))
    assert (out[first_ok + 2:, 3] < 0).all()  # lateral speed toward the goal lane (y = 0) once the gap is open
    assert (out[:first_ok + 1, 1] == LANE).all()


def test_reaction_depends_on_the_robot_plan():
    """Gap acceptance: an accelerating human merges ahead sooner when the robot brakes."""
    p = HumanModelParams(a_accel=1.5, merge_gap=3.0)
    _, acc, yt = candidate_commands(LIB, (0.0, 0.0), (0.0, LANE))
    robot = rollout(LIB, (0.0, 0.0, 8.0, 0.0, 0.0), acc, yt)
    out = sample_human(p, quiet(ACCELERATE), (0.0, LANE, 8.0, 0.0), robot, (LANE, 0.0), LANE, L, 0.1)[0]
    brake = 6 * (8 ** 3 + 8 ** 2 + 8 + 1)  # action 6 = (-6 m/s^2, own lane) in all plies
    keep = 0
    assert (out[keep, :, 1] == LANE).all()  # no gap ahead of a constant-speed robot within the horizon
    assert out[brake, -1, 1] < LANE - 0.03  # merging toward y = 0 once the braking robot opens the gap
    assert out[keep, -1, 2] > out[brake, -1, 2]  # still accelerating against the constant-speed robot


def test_careless_drifts_toward_the_robot():
    p = HumanModelParams(careless_speed=0.8)
    out = sample_human(p, quiet(CARELESS), (0.0, LANE, 8.0, 0.0), library_rollout(), (LANE, 0.0), LANE, L,
                       0.1)[0, 0]
    assert out[-1, 1] < LANE - 0.5 and np.allclose(out[:, 2], 8.0)
    assert (out[:, 3] >= -0.8 - 1e-9).all()


def test_follows_the_robot_when_it_is_ahead_in_its_lane():
    p = HumanModelParams()
    robot = rollout(LIB, (10.0, LANE, 5.0, 0.0, 0.0), np.zeros((1, 15)), np.full((1, 15), LANE))
    out = sample_human(p, quiet(KEEP), (0.0, LANE, 10.0, 0.0), robot, (LANE, 0.0), LANE, L, 0.1)[0, 0]
    assert (np.diff(out[:, 2]) < 0).all()


def test_systematic_intent_resampling_and_common_noise():
    p = HumanModelParams()
    s = draw_samples(np.random.default_rng(3), [0.5, 0.25, 0.25, 0.0], 16, 15, p)
    assert list(np.bincount(s.intents, minlength=4)) == [8, 4, 4, 0]
    assert s.noise.shape == (16, 15, 2) and s.scales.shape == (16, 2)
    with pytest.raises(ValueError, match="posterior"):
        draw_samples(np.random.default_rng(0), [1.0, -1.0, 0.0, 0.0], 16, 15, p)


def test_params_validation():
    with pytest.raises(ValueError, match="prior"):
        HumanModelParams(prior=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="a_yield"):
        HumanModelParams(a_yield=-1.0)
    with pytest.raises(ValueError, match="lateral_lag"):
        HumanModelParams(lateral_lag=0.0)
