"""The planner in traffic (issue 15, item 3): the constant-velocity prediction against the analytic
tracks, the sampled set capped whatever the density (far and non-conflicting cars not sampled), and
cars on a conflicting course, sampled or only predicted, still make the planner avoid them."""

import math

import numpy as np
import pytest

import weaving_cosim.planning.planner as planner_module
from weaving_cosim.geometry import box_signed_distance
from weaving_cosim.planning import InteractionPlanner, PlannerSettings
from weaving_cosim.planning.closed_loop import run_closed_loop
from weaving_cosim.planning.planner import robot_road_state
from weaving_cosim.planning.traffic import constant_velocity, select_cars
from weaving_cosim.road import WeavingRoad

ROAD = WeavingRoad((0.0, 3.7, 7.4), 3.7, 0.0, 300.0)
L, W, DT = 3.797, 1.87, 0.1


def test_constant_velocity_is_the_analytic_track():
    cars = np.array([[10.0, 3.7, 8.0, 0.0], [-5.0, 0.5, 12.0, -1.0], [30.0, 6.0, 0.0, 2.0]])
    tr = constant_velocity(cars, 15, 0.1, (0.0, 7.4))
    t = 0.1 * np.arange(16)
    assert tr.shape == (3, 16, 2)
    np.testing.assert_allclose(tr[0], np.stack([10.0 + 8.0 * t, np.full(16, 3.7)], axis=1), atol=1e-12)
    np.testing.assert_allclose(tr[1, :, 0], -5.0 + 12.0 * t, atol=1e-12)
    np.testing.assert_allclose(tr[1, :, 1], np.maximum(0.5 - t, 0.0), atol=1e-12)  # held at the outer lane
    np.testing.assert_allclose(tr[2, :, 1], np.minimum(6.0 + 2.0 * t, 7.4), atol=1e-12)
    with pytest.raises(ValueError, match="finite"):
        constant_velocity(np.array([[0.0, 0.0, np.nan, 0.0]]), 15, 0.1, (0.0, 7.4))


def traffic(n, rng, x0=0.0):
    """``n`` cars in three lanes around x0 (within 60 m), 7-10 m/s, as (x, y, psi, v) rows."""
    x = x0 + rng.uniform(-55.0, 55.0, n)
    y = ROAD.lane_y[0] + ROAD.lane_width * rng.integers(0, 3, n)
    return np.stack([x, y, np.zeros(n), rng.uniform(7.0, 10.0, n)], axis=1)


@pytest.mark.parametrize("n", [0, 20, 60])
def test_sampled_cars_are_capped_whatever_the_density(n, monkeypatch):
    """The designated human first, then the nearest conflicting car; every other car predicted (or
    ignored out of range): one scoring-tree call per sampled car, at most ``max_sampled``."""
    calls = []
    score = planner_module.score_interaction
    monkeypatch.setattr(planner_module, "score_interaction", lambda *a, **k: calls.append(a[1]) or score(*a, **k))
    rng = np.random.default_rng(n)
    cars = np.vstack([[[-30.0, 3.7, 0.0, 8.0], [8.0, 3.7, 0.0, 9.0]], traffic(n, rng), [[200.0, 3.7, 0.0, 8.0]]])
    ids = ["h", "next"] + [f"c{i}" for i in range(n)] + ["far"]
    planner = InteractionPlanner(PlannerSettings(goal_lane=1), designated=["h"])
    planner.plan(0.0, [0.0, 0.0, 0.0, 8.0, 0.0, 0.0], cars, ROAD, ids)
    info = planner.last_info
    assert len(calls) == len(info.sampled) == 2 and info.sampled[0] == "h" and info.interacting == "h"
    assert [s.intents.size for s in calls] == [16, 4]  # a traffic car: traffic_samples distinct samples
    assert "far" in info.ignored and "far" not in info.sampled
    assert set(info.sampled) | set(info.obstacles) | set(info.ignored) == set(ids)


def test_far_and_non_conflicting_cars_are_not_sampled():
    """Robot in the middle lane heading for the left one (candidate lanes y = 3.7, 7.4), all cars traffic."""
    st = PlannerSettings(max_sampled=3)
    r0 = robot_road_state(np.array([0.0, 3.7, 0.0, 8.0, 0.0, 0.0]))
    cars = np.array([[5.0, 0.0, 8.0, 0.0],     # beside in the right lane: not a candidate lane
                     [45.0, 3.7, 12.0, 0.0],   # ahead in the robot's lane and pulling away
                     [-50.0, 7.4, 8.0, 0.0],   # far behind in the target lane at the same speed
                     [-12.0, 7.4, 11.0, 0.0],  # behind in the target lane, closing: conflicts
                     [8.0, 3.7, 7.0, 0.0],     # just ahead in the robot's lane, slower: conflicts
                     [80.0, 7.4, 8.0, 0.0]])   # out of range
    keys = ["right", "ahead", "behind_far", "closing", "slower", "out"]
    sel = select_cars(r0, cars, keys, frozenset(), ROAD, (3.7, 7.4), st)
    assert [k for k, _ in sel.sampled] == ["slower", "closing"]  # nearest first
    assert {k for k, _ in sel.predicted} == {"right", "ahead", "behind_far"} and sel.ignored == ["out"]
    capped = select_cars(r0, cars, keys, frozenset(), ROAD, (3.7, 7.4), PlannerSettings(max_sampled=1))
    assert [k for k, _ in capped.sampled] == ["slower"] and len(capped.predicted) == 4
    # every car a designated human (designated=None): the nearest in range are sampled, conflicting or not
    legacy = select_cars(r0, cars, keys, None, ROAD, (3.7, 7.4), st)
    assert [k for k, _ in legacy.sampled] == ["slower", "right", "closing"]


def min_distance(log, k):
    rel = log.humans[:, k, :3] - log.robot[:, :3]
    c, s = np.cos(-log.robot[:, 2]), np.sin(-log.robot[:, 2])
    local = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1], rel[:, 2]], axis=1)
    return float(box_signed_distance(local, L, W, L, W).min())


def straight(t, h, r):
    """A car that ignores the robot: constant velocity along its heading."""
    x, y, psi, v = h
    return np.array([x + v * math.cos(psi) * DT, y + v * math.sin(psi) * DT, psi, v])


def cut_in(t, h, r):
    """From lane 1 into lane 0 at 1 m/s from t = 0.5 s, at constant 5 m/s, ignoring the robot."""
    x, y = h[0], h[1]
    vy = -1.0 if t >= 0.5 and y > 0.0 else 0.0
    return np.array([x + 5.0 * DT, max(y + vy * DT, 0.0), math.atan2(vy, 5.0), math.hypot(5.0, vy)])


def test_closing_traffic_car_in_the_target_lane_is_let_by():
    """A traffic car 6 m behind in the goal lane at 11 m/s: sampled as conflicting, the robot (8 m/s)
    merges behind it, no contact."""
    planner = InteractionPlanner(PlannerSettings(goal_lane=1, seed=4), designated=[])
    log = run_closed_loop(planner, ROAD, [50, 0, 0, 8, 0, 0], [[44, 3.7, 0, 11]], [straight], 8.0)
    assert all(0 in i.sampled for i in log.infos[:5])
    assert min_distance(log, 0) > 0.5
    k = int(np.argmax(log.robot[:, 1] > 1.85))
    assert log.robot[:, 1].max() > 1.85 and log.humans[k, 0, 0] - log.robot[k, 0] > L  # merged behind it


@pytest.mark.parametrize("seen", [True, False])
def test_cut_in_by_a_predicted_car_is_avoided(seen):
    """Robot at 8 m/s keeping its lane; a designated human takes the one sampled slot, so a traffic car
    cutting in 10 m ahead at 5 m/s is only predicted at constant velocity: the robot still keeps clear.
    Without the car in its input (``seen`` False) the same run collides: the check can fail."""
    st = PlannerSettings(goal_lane=0, max_sampled=1, seed=5)
    planner = InteractionPlanner(st, designated=[0])
    humans = [[-20.0, 3.7, 0.0, 8.0], [10.0 + L, 3.7, 0.0, 5.0]]
    if seen:
        log = run_closed_loop(planner, ROAD, [0, 0, 0, 8, 0, 0], humans, [straight, cut_in], 6.0)
        assert all(i.sampled == (0,) for i in log.infos) and any(1 in i.obstacles for i in log.infos)
        assert min_distance(log, 1) > 0.3
    else:
        blind = _Blind(planner)
        log = run_closed_loop(blind, ROAD, [0, 0, 0, 8, 0, 0], humans, [straight, cut_in], 6.0)
        assert min_distance(log, 1) < 0.0


class _Blind:
    """The planner fed only the first car (the human), for the counterfactual run."""

    def __init__(self, planner):
        self.planner = planner

    def __getattr__(self, name):
        return getattr(self.planner, name)

    def plan(self, t, robot, humans, road):
        return self.planner.plan(t, robot, humans[:1], road)

    def observe(self, t, robot, humans, road):
        return self.planner.observe(t, robot, humans[:1], road)
