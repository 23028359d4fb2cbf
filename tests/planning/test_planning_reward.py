"""Reward terms against hand computations, the collision flag against the foundation's box distance,
and weight validation."""

import math

import numpy as np
import pytest

from weaving_cosim.geometry import box_signed_distance
from weaving_cosim.planning.actions import ActionLibrary, rollout
from weaving_cosim.planning.reward import (RewardWeights, crossover_weight, interaction_step, obstacle_reward,
                                           robot_reward, urgency)
from weaving_cosim.road import WeavingRoad

ROAD = WeavingRoad((0.0, 3.7), 3.7, 0.0, 100.0)
L, W = 3.797, 1.87


def test_robot_reward_hand_computed():
    w = RewardWeights(w_lane=2.0, urgency_gain=3.0, w_speed=0.5, w_accel=0.1, w_jerk=0.01, v_min=6.0,
                      v_max=10.0, discount=0.9)
    lib = ActionLibrary()
    # constant speed 12 m/s in the goal lane's neighbour: lane, speed and (none) effort terms
    tr = rollout(lib, (50.0, 0.0, 12.0, 0.0, 0.0), np.zeros((1, 15)), np.zeros((1, 15)))
    r = robot_reward(w, tr, ROAD, goal_y=3.7, lane_y=0.0, dt=lib.dt, a_prev=0.0)
    s = tr.s[0, 1:]
    u = 1 + 3.0 * np.clip(s / 100.0, 0, 1) ** 2
    exp = sum(0.9 ** k * (-2.0 * u[k] * 1.0 - 0.5 * (12.0 - 10.0) ** 2) for k in range(15))
    assert r[0] == pytest.approx(exp)
    # one acceleration step: effort and jerk in and out
    acc = np.zeros((1, 15))
    acc[0, 4] = 2.0
    tr2 = rollout(lib, (50.0, 3.7, 8.0, 0.0, 0.0), acc, np.full((1, 15), 3.7))
    r2 = robot_reward(w, tr2, ROAD, goal_y=3.7, lane_y=3.7, dt=lib.dt, a_prev=0.0)
    exp2 = -0.1 * 4.0 * 0.9 ** 4 - 0.01 * 400.0 * (0.9 ** 4 + 0.9 ** 5)
    assert r2[0] == pytest.approx(exp2)


def test_urgency_grows_to_end_of_section():
    w = RewardWeights(urgency_gain=10.0)
    assert urgency(w, ROAD, np.array([-5.0, 0.0, 50.0, 100.0, 130.0])) == pytest.approx([1, 1, 3.5, 11, 11])


@pytest.mark.parametrize("ds,dy", [(0.0, 0.0), (3.0, 1.0), (3.797, 0.0), (3.9, 0.0), (0.0, 1.9), (5.0, 3.7),
                                   (-3.7, -1.8), (1.0, -2.5)])
def test_interaction_step_formula_and_overlap(ds, dy):
    w = RewardWeights()
    wv = w.interaction_vector(L)
    v = 9.0
    r, hit = interaction_step(ds, dy, v, 1.5, L, W, wv)
    gs, gy = max(abs(ds) - L, 0), max(abs(dy) - W, 0)
    sig = max(w.sigma_s_min, w.headway * v)
    exp = -w.w_proximity * math.exp(-(gs / sig) ** 2 - (gy / w.sigma_y) ** 2) + 1.5 * min(abs(ds) / (L + w.crossover_gap), 1)
    sd = float(box_signed_distance(np.array([ds, dy, 0.0]), L, W, L, W))
    assert hit == (sd <= 0.0)
    assert r == pytest.approx(exp - (w.w_collision if hit else 0.0))


def test_crossover_weight_uses_urgency():
    w = RewardWeights(w_crossover=2.0, urgency_gain=4.0)
    tr = rollout(ActionLibrary(), (50.0, 0.0, 10.0, 0.0, 0.0), np.zeros((2, 15)), np.zeros((2, 15)))
    assert np.allclose(crossover_weight(w, tr, ROAD), 2.0 * urgency(w, ROAD, tr.s))


def test_obstacle_reward_flags_the_colliding_candidate():
    lib = ActionLibrary()
    w = RewardWeights()
    acc = np.array([[0.0] * 15, [-6.0] * 15])
    tr = rollout(lib, (0.0, 0.0, 10.0, 0.0, 0.0), acc, np.zeros((2, 15)))
    k = np.arange(16) * lib.dt
    obs_s = 8.0 + 4.0 * k  # slower car ahead in the same lane
    r, hit = obstacle_reward(w, tr, obs_s, np.zeros(16), L, W)
    assert hit[0] and not hit[1]
    assert r[0] < r[1] - w.w_collision * 0.5


def test_no_lane_change_outside_the_section():
    w = RewardWeights(w_lane=0.0, w_speed=0.0, w_accel=0.0, w_jerk=0.0, w_outside=3.0, discount=1.0)
    lib = ActionLibrary()
    tr = rollout(lib, (-20.0, 0.0, 10.0, 0.0, 0.0), np.zeros((1, 15)), np.full((1, 15), 3.7))
    r = robot_reward(w, tr, ROAD, goal_y=3.7, lane_y=0.0, dt=lib.dt, a_prev=0.0)
    s, y = tr.s[0, 1:], tr.y[0, 1:]
    assert r[0] == pytest.approx(-3.0 * np.sum((s < 0) * (y / 3.7) ** 2)) and r[0] < 0


@pytest.mark.parametrize("name", ["w_proximity", "w_collision", "w_crossover", "w_lane", "urgency_gain", "w_outside",
                                  "w_speed", "w_accel", "w_jerk"])
def test_negative_weight_is_a_clear_error(name):
    with pytest.raises(ValueError, match=rf"RewardWeights\.{name} must be >= 0"):
        RewardWeights(**{name: -1.0})


@pytest.mark.parametrize("kwargs,msg", [(dict(discount=1.5), "discount"), (dict(discount=0.0), "discount"),
                                        (dict(sigma_y=0.0), "sigma_y"), (dict(v_min=10.0, v_max=5.0), "v_max"),
                                        (dict(w_lane=float("inf")), "w_lane")])
def test_other_weight_errors(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        RewardWeights(**kwargs)
