"""Reward terms against hand computations, the collision flag against the foundation's box distance,
the tree-shared candidate pass against an independent numpy evaluation, and weight validation."""

import math

import numpy as np
import pytest

from weaving_cosim.geometry import box_signed_distance
from weaving_cosim.planning.actions import ActionLibrary, rollout
from weaving_cosim.planning.actions import candidate_commands
from weaving_cosim.planning.reward import RewardWeights, _step_bounds, candidate_reward, crossover_weight, interaction_step, urgency
from weaving_cosim.road import WeavingRoad

ROAD = WeavingRoad((0.0, 3.7), 3.7, 0.0, 100.0)
L, W = 3.797, 1.87


def test_robot_reward_hand_computed():
    w = RewardWeights(w_lane=2.0, urgency_gain=3.0, w_speed=0.5, w_accel=0.1, w_jerk=0.01, v_min=6.0,
                      v_max=10.0, discount=0.9)
    lib = ActionLibrary()
    # constant speed 12 m/s in the goal lane's neighbour: lane, speed and (none) effort terms
    tr = rollout(lib, (50.0, 0.0, 12.0, 0.0, 0.0), np.zeros((1, 15)), np.zeros((1, 15)))
    r = candidate_reward(w, tr, ROAD, goal_y=3.7, lane_y=0.0, dt=lib.dt, a_prev=0.0)[0]
    s = tr.s[0, 1:]
    u = 1 + 3.0 * np.clip(s / 100.0, 0, 1) ** 2
    exp = sum(0.9 ** k * (-2.0 * u[k] * 1.0 - 0.5 * (12.0 - 10.0) ** 2) for k in range(15))
    assert r[0] == pytest.approx(exp)
    # one acceleration step: effort and jerk in and out
    acc = np.zeros((1, 15))
    acc[0, 4] = 2.0
    tr2 = rollout(lib, (50.0, 3.7, 8.0, 0.0, 0.0), acc, np.full((1, 15), 3.7))
    r2 = candidate_reward(w, tr2, ROAD, goal_y=3.7, lane_y=3.7, dt=lib.dt, a_prev=0.0)[0]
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
    assert np.array_equal(crossover_weight(w, tr, ROAD), 2.0 * urgency(w, ROAD, tr.s))


def test_car_track_flags_the_colliding_candidate():
    lib = ActionLibrary()
    w = RewardWeights()
    acc = np.array([[0.0] * 15, [-6.0] * 15])
    tr = rollout(lib, (0.0, 0.0, 10.0, 0.0, 0.0), acc, np.zeros((2, 15)))
    k = np.arange(16) * lib.dt
    car = np.stack([8.0 + 4.0 * k, np.zeros(16)], axis=1)[None]  # slower car ahead in the same lane
    free, _ = candidate_reward(w, tr, ROAD, 0.0, 0.0, lib.dt, 0.0)
    r, hit = candidate_reward(w, tr, ROAD, 0.0, 0.0, lib.dt, 0.0, car, L, W)
    assert hit[0] and not hit[1]
    assert r[0] - free[0] < r[1] - free[1] - w.w_collision * 0.5


def numpy_reward(w, tr, goal_y, lane_y, dt, a_prev, cars):
    """Independent evaluation of ``candidate_reward``: every term of every candidate, no tree, no skipping."""
    s, y, v, ay, a = tr.s[:, 1:], tr.y[:, 1:], tr.v[:, 1:], tr.ay[:, 1:], tr.a
    u = urgency(w, ROAD, s)
    outside = (s < ROAD.weave_start_x) | (s > ROAD.weave_end_x)
    jerk = np.diff(a, axis=1, prepend=a_prev) / dt
    r = (-w.w_lane * u * ((y - goal_y) / 3.7) ** 2 - w.w_outside * outside * ((y - lane_y) / 3.7) ** 2
         - w.w_speed * (np.maximum(v - w.v_max, 0.0) ** 2 + np.maximum(w.v_min - v, 0.0) ** 2)
         - w.w_accel * (a ** 2 + ay ** 2) - w.w_jerk * jerk ** 2)
    hit = np.zeros(s.shape, dtype=bool)
    sig = np.maximum(w.sigma_s_min, w.headway * v)
    for car in cars:
        gs = np.maximum(np.abs(car[1:, 0] - s) - L, 0.0)
        gy = np.maximum(np.abs(car[1:, 1] - y) - W, 0.0)
        r = r - w.w_proximity * np.exp(-(gs / sig) ** 2 - (gy / w.sigma_y) ** 2)
        h = (gs == 0.0) & (gy == 0.0)
        r, hit = r - w.w_collision * h, hit | h
    return r @ w.discount ** np.arange(s.shape[1]), hit.any(axis=1)


def test_tree_shared_candidate_pass_equals_numpy_evaluation():
    """4096 candidates from the middle of the section with cars near (some overlap) and far (skipped)."""
    lib = ActionLibrary()
    w = RewardWeights()
    _, acc, yt = candidate_commands(lib, (2.0, 3.7), (0.0, 3.7))
    tr = rollout(lib, (40.0, 0.4, 9.0, 0.3, 0.0), acc, yt)
    k = np.arange(16) * lib.dt
    cars = np.array([np.stack([x0 + vx * k, np.full(16, y0)], axis=1)
                     for x0, y0, vx in [(52.0, 0.0, 5.0), (36.0, 3.7, 10.0), (48.0, 3.7, 9.0), (120.0, 0.0, 9.0),
                                        (40.0, 11.1, 9.0)]])
    r, hit = candidate_reward(w, tr, ROAD, 3.7, 0.0, lib.dt, 1.0, cars, L, W, (8, 4, 3))
    r_ref, hit_ref = numpy_reward(w, tr, 3.7, 0.0, lib.dt, 1.0, cars)
    assert hit.any() and not hit.all()
    assert np.array_equal(hit, hit_ref)
    np.testing.assert_allclose(r, r_ref, rtol=1e-12, atol=1e-9)
    # the far cars (80 m ahead, three lanes over) are skipped at every step, the near ones are not
    wv = w.interaction_vector(L)
    near, n_near = _step_bounds(tr.s, tr.y, tr.v, np.ascontiguousarray(cars[:, :, 0]),
                                np.ascontiguousarray(cars[:, :, 1]), L, W, wv)
    listed = {int(m) for i in range(16) for m in near[i, :n_near[i]]}
    assert listed == {0, 1, 2}


def test_group_skipping_drops_only_exact_zeros_in_dense_traffic():
    """About 25 cars around the candidates: the tree pass (per last-ply group, only the cars near that group)
    equals the candidate-by-candidate pass over every car near any candidate, bit for bit."""
    lib = ActionLibrary()
    _, acc, yt = candidate_commands(lib, (0.0, 3.7), (3.7, 7.4))
    tr = rollout(lib, (40.0, 3.9, 8.0, 0.1, 0.0), acc, yt)
    rng = np.random.default_rng(7)
    k = np.arange(16) * lib.dt
    cars = np.array([np.stack([40.0 + ds + v * k, np.full(16, 3.7 * lane)], axis=1)
                     for ds, v, lane in [(9.0, 5.0, 1)] + list(zip(rng.uniform(-45, 45, 30), rng.uniform(7, 9, 30),
                                                                   rng.integers(0, 3, 30)))
                     if abs(ds) > 12.0 or lane == 0 or v == 5.0])  # a slow car 9 m ahead in the robot's lane
    road = WeavingRoad((0.0, 3.7, 7.4), 3.7, 0.0, 100.0)
    tree = candidate_reward(RewardWeights(), tr, road, 7.4, 3.7, lib.dt, 0.0, cars, L, W, (8, 4, 3))
    flat = candidate_reward(RewardWeights(), tr, road, 7.4, 3.7, lib.dt, 0.0, cars, L, W)
    assert tree[1].any() and not tree[1].all()
    assert np.array_equal(tree[0], flat[0]) and np.array_equal(tree[1], flat[1])


def test_no_lane_change_outside_the_section():
    w = RewardWeights(w_lane=0.0, w_speed=0.0, w_accel=0.0, w_jerk=0.0, w_outside=3.0, discount=1.0)
    lib = ActionLibrary()
    tr = rollout(lib, (-20.0, 0.0, 10.0, 0.0, 0.0), np.zeros((1, 15)), np.full((1, 15), 3.7))
    r = candidate_reward(w, tr, ROAD, goal_y=3.7, lane_y=0.0, dt=lib.dt, a_prev=0.0)[0]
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
