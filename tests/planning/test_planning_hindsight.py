"""Hindsight optimisation: a hand-made case where it differs from open-loop planning, a brute-force
re-derivation on random trees, and the never-all-colliding guarantee (property test)."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from weaving_cosim.planning.hindsight import hindsight_choice


def brute_force(returns, b, n):
    """Direct recursion over the tree with explicit index sets (independent of the reshape trick)."""
    chosen = []
    for p in range(n):
        best_val, best_a = -np.inf, None
        for a in range(b):
            prefix = tuple(chosen) + (a,)
            idx = [int(np.ravel_multi_index(prefix + rest, (b,) * n))
                   for rest in itertools.product(range(b), repeat=n - p - 1)]
            val = returns[:, idx].max(axis=1).mean()
            if val > best_val:
                best_val, best_a = val, a
        chosen.append(best_a)
    return tuple(chosen)


def test_hindsight_prefers_information_keeping_first_action():
    # 2 samples, 2 actions, 2 plies. Action 0 first keeps both options open: the best continuation
    # differs per sample (10 in each). Action 1 first commits to a plan good on average (6 both).
    r = np.array([[10.0, 0.0, 6.0, 6.0],
                  [0.0, 10.0, 6.0, 6.0]])
    ch = hindsight_choice(r, 2, 2)
    assert ch.actions[0] == 0 and ch.values[0] == pytest.approx(10.0) and ch.values[1] == pytest.approx(6.0)
    # open-loop (best mean sequence) would have chosen action 1 first
    assert int(np.argmax(r.mean(axis=0))) // 2 == 1


@pytest.mark.parametrize("seed", range(5))
def test_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(6, 3 ** 4))
    ch = hindsight_choice(r, 3, 4)
    assert ch.actions == brute_force(r, 3, 4)
    assert ch.candidate == int(np.ravel_multi_index(ch.actions, (3,) * 4))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(1, 5), st.floats(0.0, 0.95))
def test_never_chooses_all_colliding_plan_when_collision_free_exists(seed, n_samples, p_hit):
    rng = np.random.default_rng(seed)
    b, n = 2, 3
    col = rng.random((n_samples, b ** n)) < p_hit
    # returns unrelated to collisions, so only the guard can help
    r = rng.normal(size=col.shape) * 10.0 + 5.0 * col
    ch = hindsight_choice(r, b, n, col)
    hits = col.sum(axis=0)
    if (~col).any():  # some candidate avoids collision in some sample: never an all-colliding plan
        assert not col[:, ch.candidate].all()
    if (hits == 0).any():  # a plan collision-free in every sample exists: one is chosen
        assert hits[ch.candidate] == 0
    assert hits[ch.candidate] == hits.min() and ch.n_excluded == int((hits > hits.min()).sum())
    # among the eligible candidates the choice is the plain hindsight one
    masked = np.where((hits > hits.min())[None, :], -np.inf, r)
    assert ch.actions == brute_force(masked, b, n)


def test_guard_inactive_when_everything_collides_alike():
    r = np.array([[1.0, 2.0, 3.0, 4.0]])
    ch = hindsight_choice(r, 2, 2, np.ones((1, 4), bool))
    assert ch.candidate == 3 and ch.n_excluded == 0


def test_shape_errors():
    with pytest.raises(ValueError, match="returns must have shape"):
        hindsight_choice(np.zeros((2, 5)), 2, 2)
    with pytest.raises(ValueError, match="collided must have shape"):
        hindsight_choice(np.zeros((2, 4)), 2, 2, np.zeros((1, 4), bool))
