"""InteractionPlanner end to end: merging ahead of a yielding human and behind an accelerating one
(scripted drivers written independently of the planner's model), reaching the goal lane on a free
road, the never-all-colliding guarantee, the output trajectory, the committed ply, and bad input."""

import math

import numpy as np
import pytest

from weaving_cosim.control.trajectory import NominalTrajectory
from weaving_cosim.geometry import box_signed_distance
from weaving_cosim.planning import InteractionPlanner, PlannerSettings, RewardWeights
from weaving_cosim.planning.actions import rollout
from weaving_cosim.planning.human_model import INTENTS, HumanModelParams
from weaving_cosim.planning.intent_filter import filter_posterior, transition_log_likelihoods
from weaving_cosim.planning.planner import human_road_state, robot_road_state
from weaving_cosim.road import WeavingRoad
from weaving_cosim.planning.closed_loop import run_closed_loop

ROAD = WeavingRoad((0.0, 3.7), 3.7, 0.0, 135.0)
L, W, DT = 3.797, 1.87, 0.1


def scripted(kind, gap=8.0, acc=2.0, lat=1.0):
    """A driver in lane y = 3.7 that wants y = 0: 'yield' brakes until the robot is ``gap`` ahead then
    matches its speed; 'accelerate' speeds up until ``gap`` ahead; either then changes lane at ``lat``."""
    def policy(t, h, r):
        x, y, _, v = h
        ahead = r[0] - x
        open_ = ahead > gap if kind == "yield" else -ahead > gap
        a = (0.5 * (r[3] - v) if open_ else -acc) if kind == "yield" else (0.0 if open_ else acc)
        vy = -lat if open_ and y > 0.0 else 0.0
        v1 = max(v + a * DT, 0.0)
        return np.array([x + 0.5 * (v + v1) * DT, max(y + vy * DT, 0.0), math.atan2(vy, max(v1, 1e-3)),
                         math.hypot(v1, vy)])
    return policy


def min_box_distance(log, k=0):
    rel = log.humans[:, k, :3] - log.robot[:, :3]
    c, s = np.cos(-log.robot[:, 2]), np.sin(-log.robot[:, 2])
    local = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1], rel[:, 2]], axis=1)
    return float(box_signed_distance(local, L, W, L, W).min())


def crossing(log):
    """Index of the first step with the robot's centre past the lane boundary."""
    over = log.robot[:, 1] > 1.85
    assert over.any(), "robot never left its lane"
    return int(np.argmax(over))


def test_yielding_human_robot_merges_ahead():
    planner = InteractionPlanner(PlannerSettings(seed=1))
    log = run_closed_loop(planner, ROAD, [10, 0, 0, 8, 0, 0], [[10, 3.7, 0, 8]], [scripted("yield")], 12.0)
    k = crossing(log)
    assert log.robot[k, 0] - log.humans[k, 0, 0] > L  # robot fully ahead when it crosses over
    assert abs(log.robot[-1, 1] - 3.7) < 0.3 and log.robot[-1, 0] < ROAD.weave_end_x
    assert min_box_distance(log) > 0.5
    mid = [i for i in log.infos if 0.6 <= i.t <= 2.1]  # the clear braking phase
    assert all(max(i.intent_posterior, key=i.intent_posterior.get) == "yield" for i in mid)


def test_accelerating_human_robot_merges_behind():
    planner = InteractionPlanner(PlannerSettings(seed=2))
    log = run_closed_loop(planner, ROAD, [10, 0, 0, 8, 0, 0], [[10, 3.7, 0, 8]], [scripted("accelerate")], 12.0)
    k = crossing(log)
    assert log.humans[k, 0, 0] - log.robot[k, 0] > L  # human fully ahead when the robot crosses over
    assert abs(log.robot[-1, 1] - 3.7) < 0.3
    assert min_box_distance(log) > 0.5
    mid = [i for i in log.infos if 1.0 <= i.t <= 2.0]
    assert all(max(i.intent_posterior, key=i.intent_posterior.get) == "accelerate" for i in mid)


def constant(h):
    def policy(t, state, r):
        x, y, psi, v = state
        return np.array([x + v * math.cos(psi) * DT, y + v * math.sin(psi) * DT, psi, v])
    return policy


@pytest.mark.parametrize("x0,v0", [(0.0, 8.0), (60.0, 8.0), (100.0, 12.0)])
def test_free_road_reaches_goal_lane_before_section_end(x0, v0):
    planner = InteractionPlanner()
    log = run_closed_loop(planner, ROAD, [x0, 0, 0, v0, 0, 0], np.empty((0, 4)), [], 8.0)
    in_goal = np.abs(log.robot[:, 1] - 3.7) < 0.5 * ROAD.lane_width
    assert in_goal.any()
    assert log.robot[int(np.argmax(in_goal)), 0] < ROAD.weave_end_x
    assert abs(log.robot[-1, 1] - 3.7) < 0.1
    assert all(i.intent_source == "none" for i in log.infos)


def test_far_human_is_ignored_and_said_so():
    planner = InteractionPlanner()
    log = run_closed_loop(planner, ROAD, [0, 0, 0, 8, 0, 0], [[200, 3.7, 0, 8]], [constant(None)], 6.0)
    assert all(i.ignored == (0,) and i.interacting is None for i in log.infos)
    assert "ignored" in log.infos[0].notes[-1]
    assert abs(log.robot[-1, 1] - 3.7) < 0.2


def test_short_history_falls_back_to_the_prior_and_says_so():
    planner = InteractionPlanner()
    planner.plan(0.0, [0, 0, 0, 8, 0, 0], [[0, 3.7, 0, 8]], ROAD)
    info = planner.last_info
    assert info.intent_source == "prior" and "prior" in info.notes[0]
    assert info.intent_posterior == pytest.approx(dict(zip(("yield", "accelerate", "keep", "careless"),
                                                           planner.settings.human.prior_array())))
    for k in range(1, 4):
        planner.observe(0.1 * k, [0.8 * k, 0, 0, 8, 0, 0], [[0.8 * k, 3.7, 0, 8]], ROAD)
    planner.plan(0.4, [3.2, 0, 0, 8, 0, 0], [[3.2, 3.7, 0, 8]], ROAD)
    assert planner.last_info.intent_source == "filter"


@pytest.mark.parametrize("gap", [15.0, 17.0])
def test_never_picks_an_all_colliding_plan_when_a_collision_free_one_exists(gap):
    """Stopped car ``gap`` m ahead in the robot's lane at 12 m/s; hard braking avoids it within the scored
    1.5 s.  With the collision and proximity penalties off and the speed band and lane term both
    rewarding 'carry on', the best-return plans all collide: only the hindsight guard keeps the chosen
    plan collision-free."""
    w = RewardWeights(w_collision=0.0, w_proximity=0.0, w_crossover=0.0, w_lane=5.0, v_min=11.5, v_max=14.0)
    planner = InteractionPlanner(PlannerSettings(reward=w, goal_lane=0, seed=3))
    for k in range(-6, 0):  # half a second of history: the car stands still
        planner.observe(0.1 * k, [1.2 * k, 0, 0, 12, 0, 0], [[gap + L, 0.0, 0, 0.0]], ROAD)
    traj = planner.plan(0.0, [0, 0, 0, 12, 0, 0], [[gap + L, 0.0, 0, 0.0]], ROAD)
    info = planner.last_info
    assert info.intent_source == "filter"
    assert info.n_excluded > 0 and info.p_collision == 0.0
    assert any(a < 0 for a, _ in info.actions)  # 'carry on' (18 m in 1.5 s) would collide in every sample
    # independent check on the returned trajectory against the stopped car over the scored 1.5 s
    s = traj.sample(np.arange(0, 1.5001, 0.01))
    rel = np.stack([gap + L - s.x, 0.0 - s.y, -s.heading], axis=1)
    c, sn = np.cos(-s.heading), np.sin(-s.heading)
    local = np.stack([c * rel[:, 0] - sn * rel[:, 1], sn * rel[:, 0] + c * rel[:, 1], rel[:, 2]], axis=1)
    assert float(box_signed_distance(local, L, W, L, W).min()) > 0.0


def test_output_trajectory_is_consistent_and_covers_the_mpc_horizon():
    planner = InteractionPlanner(PlannerSettings(horizon=2.2))
    traj = planner.plan(3.0, [20, 0.3, 0.05, 9, 0.1, 0.02], [[15, 3.7, 0, 9]], ROAD)
    assert isinstance(traj, NominalTrajectory)
    assert traj.t[0] == 3.0 and traj.t[-1] == pytest.approx(5.2) and np.allclose(np.diff(traj.t), 0.1)
    assert traj.x[0] == 20 and traj.y[0] == pytest.approx(0.3)
    # kinematic consistency: displacement ~ speed along heading (trapezoid, 0.1 s steps)
    dx, dy = np.diff(traj.x), np.diff(traj.y)
    mid_h = 0.5 * (traj.heading[1:] + traj.heading[:-1])
    mid_v = 0.5 * (traj.v[1:] + traj.v[:-1])
    assert np.allclose(dx, mid_v * np.cos(mid_h) * 0.1, atol=0.02)
    assert np.allclose(dy, mid_v * np.sin(mid_h) * 0.1, atol=0.02)
    assert np.allclose(np.diff(traj.s), np.hypot(dx, dy), atol=0.02)
    # curvature ~ d heading / ds
    dh = np.diff(traj.heading) / np.maximum(np.diff(traj.s), 1e-9)
    assert np.allclose(dh, 0.5 * (traj.curvature[1:] + traj.curvature[:-1]), atol=0.01)


@pytest.mark.parametrize("goal_lane", [0, 1])
def test_replans_every_ply_with_the_committed_action_prepended(goal_lane):
    """The second plan's first ply (3 steps of 0.1 s) is the first plan's chosen action, rolled out from the
    new state: compared with ``actions.rollout`` of that command, and its direction follows the target
    lane (towards y = 3.7 for the other lane, staying at y = 0 for the own lane)."""
    planner = InteractionPlanner(goal_lane=goal_lane)
    assert planner.replan_period == pytest.approx(0.3) and planner.due(0.0)
    planner.plan(0.0, [0, 0, 0, 8, 0, 0], [], ROAD)
    first = planner.last_info
    assert first.committed == (0.0, 0.0) and not planner.due(0.2) and planner.due(0.3)
    robot = [2.4, 0, 0, 8, 0, 0]
    traj = planner.plan(0.3, robot, [], ROAD)
    assert planner.last_info.committed == first.actions[0]
    a0, y0 = first.actions[0]
    assert y0 == ROAD.lane_y[goal_lane]  # free road: the first ply heads for the goal lane
    lib = planner.settings.actions
    ply = rollout(lib, robot_road_state(np.array(robot, dtype=float)), np.full((1, 3), a0), np.full((1, 3), y0))
    np.testing.assert_allclose(traj.y[:4], ply.y[0], atol=1e-9)
    np.testing.assert_allclose(traj.v[:4], np.hypot(ply.v[0], ply.vy[0]), atol=1e-9)
    if y0 > 0.0:
        assert (np.diff(traj.y[:4]) > 0).all()
    else:
        assert np.abs(traj.y[:4]).max() < 1e-9
    assert ply.v[0, 3] - ply.v[0, 0] == pytest.approx(a0 * 0.3, abs=1e-9)  # v_{k+1} = v_k + a dt while v > 0


def test_history_keyed_by_id_survives_reordering():
    planner = InteractionPlanner()
    for k in range(5):
        t = 0.1 * k
        humans = [[0.8 * k + 30, 3.7, 0, 8], [7.0 * t, 3.7, 0, 7 - 2 * t]]
        ids = ["far", "near"]
        if k % 2:
            humans, ids = humans[::-1], ids[::-1]
        planner.observe(t, [0.8 * k, 0, 0, 8, 0, 0], humans, ROAD, human_ids=ids)
    planner.plan(0.5, [4.0, 0, 0, 8, 0, 0], [[3.3, 3.7, 0, 6.0]], ROAD, human_ids=["near"])
    assert planner.last_info.interacting == "near" and planner.last_info.intent_source == "filter"


THREE_LANES = WeavingRoad((0.0, 3.5, 7.0), 3.5, 0.0, 300.0)


def test_bad_input_is_a_clear_error():
    p = InteractionPlanner()
    with pytest.raises(ValueError, match="robot_state"):
        p.plan(0.0, [0, 0, 0, 8, 0], [], ROAD)
    with pytest.raises(ValueError, match="robot_state"):
        p.plan(0.0, [0, 0, 0, float("nan"), 0, 0], [], ROAD)
    with pytest.raises(ValueError, match="human_states"):
        p.plan(0.0, [0, 0, 0, 8, 0, 0], [[0, 3.7, 0, float("inf")]], ROAD)
    with pytest.raises(ValueError, match="human_ids"):
        p.plan(0.0, [0, 0, 0, 8, 0, 0], [[0, 3.7, 0, 8]], ROAD, human_ids=["a", "b"])
    with pytest.raises(ValueError, match="goal_lane"):
        p.plan(0.0, [0, 0, 0, 8, 0, 0], [], ROAD, goal_lane=5)
    with pytest.raises(ValueError, match="goal_lane must be given"):
        InteractionPlanner().plan(0.0, [0, 0, 0, 8, 0, 0], [], THREE_LANES)
    with pytest.raises(ValueError, match="must be a weaving_cosim.road.WeavingRoad"):
        InteractionPlanner().plan(0.0, [0, 0, 0, 8, 0, 0], [], object())
    with pytest.raises(ValueError, match="road must be given"):
        InteractionPlanner().plan(0.0, [0, 0, 0, 8, 0, 0], [])
    with pytest.raises(ValueError, match="n_samples"):
        PlannerSettings(n_samples=0)
    with pytest.raises(ValueError, match="weave_end_x"):
        WeavingRoad((0.0, 3.7), 3.7, 10.0, 5.0)


def test_three_lane_road_with_goal_lane_and_constructor_road():
    planner = InteractionPlanner(road=THREE_LANES, goal_lane=2)
    log_y = []
    x = 0.0
    for k in range(40):
        traj = planner.plan(0.3 * k, [x, 0.0 if k == 0 else log_y[-1][0], log_y[-1][1] if k else 0.0, 10, 0, 0], [])
        s = traj.sample(0.3 * k + 0.3)
        x = s.x
        log_y.append((s.y, s.heading))
    assert abs(log_y[-1][0] - 7.0) < 0.3  # two lane changes, one lane at a time


def test_intent_posterior_filtered_on_demand_equals_filtering_every_observation():
    """A car's intent is filtered only when the planner samples it (its pending transitions in one
    log-likelihood call, at most ``max_pending`` of them): bit for bit the posterior of filtering every
    observation as it comes (the recursion of ``intent_filter``, restated here)."""
    p = HumanModelParams()
    n = InteractionPlanner.max_pending + 9
    planner = InteractionPlanner(road=ROAD)
    post, prev = p.prior_array(), None
    rng = np.random.default_rng(3)
    for k in range(n + 1):
        t = 0.1 * k
        robot = [8.0 * t, 0.2, 0.0, 8.0, 0.0, 0.0]
        human = [2.0 + 7.5 * t - 0.4 * t * t, 3.7 - 0.02 * k, -0.01, 7.5 - 0.8 * t + 0.05 * rng.standard_normal()]
        hs = human_road_state(human)
        if prev is not None:
            own = ROAD.lane_y[ROAD.lane_at(prev[2][1])]
            ll = transition_log_likelihoods(p, np.array([prev[2], hs]), np.array([prev[1]]), np.array([t - prev[0]]),
                                            np.array([own]), np.array([0.0]), ROAD.lane_width, L)
            post = filter_posterior(post, ll, np.array([t - prev[0]]), p.switch_rate)
        if k < n:
            planner.observe(t, robot, [human], human_ids=["h"])
            assert len(planner._tracks["h"].pending) < InteractionPlanner.max_pending
        else:
            planner.plan(t, robot, [human], human_ids=["h"])
        prev = (t, robot_road_state(robot)[:3], hs)
    assert planner.last_info.intent_source == "filter"
    assert planner.last_info.intent_posterior == dict(zip(INTENTS, (float(x) for x in post)))
