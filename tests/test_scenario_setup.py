"""Scenario setups that make no sense are refused before SUMO starts (file, key and vehicles named), the
[robot.mpc] / [robot.planner] tables, the seed reaching the planner, and the end of the road."""

import copy
import math

import numpy as np
import pytest

from weaving_cosim.cosim.components import make_controller, make_planner, mpc_settings, planner_settings
from weaving_cosim.cosim.setup import ENTRY_LANE_MARGIN, prepare
from weaving_cosim.planning.reward import RewardWeights
from weaving_cosim.road import WeavingRoad
from weaving_cosim.scenario import scenario_from_dict
from weaving_cosim.vehicles.params import X1

BASE = {"name": "setup", "duration": 2.0, "seed": 1,
        "sumo": {"network": "merge"},
        "robot": {"edge": "in_right", "lane": 0, "position": 250.0, "speed": 8.0, "goal_lane": 1,
                  "controller": "tracking"},
        "value_function": {"path": "analytic"},
        "humans": [{"id": "human", "edge": "in_left", "lane": 0, "position": 250.0, "speed": 8.0,
                    "behaviour": "careless", "params": {"drift_time": 1.0, "target_lane": 0}}]}


def scenario(**changes):
    d = copy.deepcopy(BASE)
    for key, value in changes.items():
        node = d
        *path, last = key.split("__")
        for part in path:
            node = node[int(part)] if isinstance(node, list) else node[part]
        node[last] = value
    return scenario_from_dict(d, "setup.toml")


def test_overlapping_start_poses_are_named():
    d = copy.deepcopy(BASE)
    d["humans"].append({"id": "twin", "edge": "in_left", "lane": 0, "position": 252.0, "speed": 8.0})
    with pytest.raises(ValueError, match=r"setup\.toml: the start poses of humans\.0 \(human\) and humans\.1 "
                                         r"\(twin\) overlap"):
        prepare(scenario_from_dict(d, "setup.toml"))


def test_careless_target_lane_beyond_the_road_is_refused():
    with pytest.raises(ValueError, match=r"setup\.toml: humans\.0\.params\.target_lane must be -1 .* \(0\.\.1\), got 2"):
        prepare(scenario(humans__0__params__target_lane=2))


def _distance_to_polyline(x, y, pts):
    a, b = pts[:-1], pts[1:]
    d = b - a
    u = np.clip(((x[:, None] - a[:, 0]) * d[:, 0] + (y[:, None] - a[:, 1]) * d[:, 1]) / (d ** 2).sum(1), 0, 1)
    return np.hypot(x[:, None] - a[:, 0] - u * d[:, 0], y[:, None] - a[:, 1] - u * d[:, 1]).min(axis=1)


def test_a_robot_on_the_ramps_bend_first_follows_its_lane_onto_the_road_along_x():
    """The weave network's on-ramp bends onto the x axis at 226 m.  From 100 m the fixed plan follows the ramp,
    rounds the bend within the lane (half its width less the car's and ENTRY_LANE_MARGIN off the centre line),
    and its lane change starts on the part along +x, where the planner may take over (plan_from_x); from the
    straight end (240 m, as the weave scenarios start) it is the lane change alone."""
    d = copy.deepcopy(BASE)
    d["sumo"]["network"], d["humans"] = "weave", []
    d["robot"].update(edge="ramp_in", position=100.0)
    run = prepare(scenario_from_dict(d, "setup.toml"))
    ref, lane = run.reference, run.netmap.lane_ahead("ramp_in", 0, 100.0)
    assert (ref.x[0], ref.y[0], ref.heading[0]) == pytest.approx(run.robot_pose, abs=1e-9)
    entry = ref.x < run.plan_from_x
    allowed = 0.5 * (3.7 - X1.width) - ENTRY_LANE_MARGIN
    assert _distance_to_polyline(ref.x[entry], ref.y[entry], lane).max() <= allowed + 1e-6
    assert _distance_to_polyline(ref.x[entry], ref.y[entry], lane).max() >= 0.9 * allowed  # the bend is rounded
    assert 420.22 < run.plan_from_x < 500.0  # the ramp's bend at x = 420.22 m, the weave from 500 m
    at_end = np.searchsorted(ref.x, run.plan_from_x)
    assert ref.y[at_end] == pytest.approx(-9.25, abs=1e-6) and ref.heading[at_end] == pytest.approx(0.0, abs=1e-9)
    assert np.abs(np.diff(ref.heading)).max() < 0.01 and np.all(np.diff(ref.t) > 0)
    assert ref.y[-1] == pytest.approx(run.road.centre_y(1), abs=1e-6)  # then the lane change to the goal lane
    d["robot"]["position"] = 240.0
    run = prepare(scenario_from_dict(d, "setup.toml"))
    assert run.robot_pose[2] == 0.0 and run.plan_from_x == -math.inf and ref.x[-1] > run.reference.x[0]
    d["humans"] = [{"id": "ramp", "edge": "ramp_in", "lane": 0, "position": 100.0, "speed": 8.0,
                    "behaviour": "careless"}]
    with pytest.raises(ValueError, match=r"setup\.toml: humans\.0 \(ramp\): key 'humans\.0\.position' = 100 m puts "
                                         r"the careless human where lane ramp_in_0 heads \+0\.23\d rad from \+x"):
        prepare(scenario_from_dict(d, "setup.toml"))
    d["humans"][0].update(behaviour="sumo", params={})  # SUMO drives it along its lane
    assert prepare(scenario_from_dict(d, "setup.toml")).human_poses[0][2] == pytest.approx(0.2347, abs=1e-3)
    d["humans"] = []
    d["robot"].update(edge="ramp_out", position=150.0, goal_lane=0)  # heading down to the end of the network
    with pytest.raises(ValueError, match=r"setup\.toml: key 'robot\.position' = 150 m: lane ramp_out_0 never runs "
                                         r"along \+x"):
        prepare(scenario_from_dict(d, "setup.toml"))


def test_duration_shorter_than_one_sumo_step_is_refused():
    with pytest.raises(ValueError, match=r"setup\.toml: key 'duration' \(0\.05 s\) must be at least one SUMO step"):
        scenario(duration=0.05)


def test_mpc_table_maps_onto_mpc_settings_with_file_and_key_errors():
    s = scenario(robot__mpc={"w_hji": 100.0, "n_long": 8, "osqp_check_dualgap": False})
    settings = mpc_settings(s)
    assert (settings.w_hji, settings.n_long, settings.osqp_check_dualgap) == (100.0, 8, False)
    assert settings.period == s.robot.control_dt and settings.eps == s.value_function.eps
    assert make_controller(s, None).settings == settings
    assert scenario_from_dict(s.to_dict(), s.source) == s
    with pytest.raises(ValueError, match=r"setup\.toml: unknown key 'robot\.mpc\.eps'"):
        scenario(robot__mpc={"eps": 0.1})  # set by value_function.eps
    with pytest.raises(ValueError, match=r"setup\.toml: key 'robot\.mpc\.n_long' must be an integer"):
        scenario(robot__mpc={"n_long": 2.5})
    with pytest.raises(ValueError, match=r"setup\.toml: key 'robot\.mpc': MPCSettings\.w_hji must be >= 0"):
        scenario(robot__mpc={"w_hji": -1.0})


def test_planner_table_maps_onto_planner_settings():
    s = scenario(robot__planner={"kind": "interaction", "n_samples": 8, "horizon": 3.0})
    ps = planner_settings(s)
    assert (s.robot.planner, ps.n_samples, ps.horizon, ps.seed) == ("interaction", 8, 3.0, 1)
    assert scenario_from_dict(s.to_dict(), s.source) == s
    assert scenario(robot__planner="interaction").robot.planner_settings == ()
    with pytest.raises(ValueError, match=r"setup\.toml: unknown key 'robot\.planner\.seed'"):
        scenario(robot__planner={"seed": 3})  # the scenario seed
    with pytest.raises(ValueError, match=r"setup\.toml: key 'robot\.planner': PlannerSettings\.n_samples"):
        scenario(robot__planner={"n_samples": 0})
    with pytest.raises(ValueError, match=r"setup\.toml: key 'robot\.planner': settings .* need kind = 'interaction'"):
        scenario(robot__planner={"kind": "fixed", "n_samples": 4})


def test_planner_reward_table_and_the_speed_band_of_a_fast_road():
    """``[robot.planner.reward]`` sets ``RewardWeights`` fields; with neither end of the speed band given, a
    section faster than the default v_max (12 m/s) gets the band [0.8 L, L] of its limit L, a slower one keeps the
    default (the weave and merge networks: 11 m/s)."""
    fast, slow = (WeavingRoad((0.0, 3.7), 3.7, 0.0, 500.0, speed_limit=limit) for limit in (30.0, 11.0))
    plain = scenario(robot__planner="interaction")
    assert (planner_settings(plain, fast).reward.v_min, planner_settings(plain, fast).reward.v_max) == (24.0, 30.0)
    assert planner_settings(plain, slow).reward == planner_settings(plain).reward == RewardWeights()
    assert make_planner(plain, fast).settings.reward.v_max == 30.0
    s = scenario(robot__planner={"kind": "interaction", "reward": {"v_max": 20.0, "w_lane": 2.0}})
    assert dict(s.robot.planner_settings)["reward"] == (("v_max", 20.0), ("w_lane", 2.0))  # the keys given
    reward = planner_settings(s, fast).reward
    assert (reward.v_min, reward.v_max, reward.w_lane) == (6.0, 20.0, 2.0)  # a band end given: no road rule
    assert scenario_from_dict(s.to_dict(), s.source) == s
    with pytest.raises(ValueError, match=r"setup\.toml: unknown key 'robot\.planner\.reward\.v_top'"):
        scenario(robot__planner={"reward": {"v_top": 20.0}})
    with pytest.raises(ValueError, match=r"setup\.toml: key 'robot\.planner\.reward': RewardWeights\.v_max \(5\.0\) "
                                         r"must exceed v_min"):
        scenario(robot__planner={"reward": {"v_max": 5.0}})
    with pytest.raises(ValueError, match=r"setup\.toml: key 'robot\.planner\.reward' must be a table"):
        scenario(robot__planner={"reward": 3.0})
    with pytest.raises(ValueError, match=r"WeavingRoad\.speed_limit must be a finite speed > 0"):
        WeavingRoad((0.0, 3.7), 3.7, 0.0, 500.0, speed_limit=0.0)


def test_two_seeds_give_different_planner_samples():
    road = WeavingRoad((0.0, 3.7), 3.7, 0.0, 135.0)
    draws = {}
    for seed in (1, 2):
        planner = make_planner(scenario(seed=seed, robot__planner="interaction"), road)
        assert planner.settings.seed == seed
        draws[seed] = planner._rng.standard_normal(8)  # the generator the human samples are drawn from
    again = make_planner(scenario(seed=1, robot__planner="interaction"), road)._rng.standard_normal(8)
    assert not np.array_equal(draws[1], draws[2]) and np.array_equal(draws[1], again)


def test_the_run_ends_at_the_end_of_the_road():
    from weaving_cosim.cosim import run_scenario

    # 250 m into in_right, then weave (135 m) and out_right (~300 m): the road ends after ~490 m at 12 m/s
    s = scenario(duration=60.0, robot__speed=12.0, humans=[])
    res = run_scenario(s)
    assert res.summary["ended"] == "end_of_road" and res.summary["sim_time"] < 50.0
    end = res.log.iloc[-1]
    assert end["x"] > 300.0


def test_interpolation_key_reaches_the_value_function(coarse):
    """``value_function.interpolation`` sets the loaded grid value function's mode (file and 'auto:' paths)."""
    from weaving_cosim.cosim.components import make_value_function

    path, _ = coarse
    for mode in ("multilinear", "conservative", "residual"):
        d = {"duration": 1.0, "sumo": {"network": "merge"},
             "robot": {"edge": "in_right", "lane": 0, "position": 250.0, "speed": 8.0, "goal_lane": 1},
             "value_function": {"path": str(path), "interpolation": mode}, "humans": []}
        assert make_value_function(scenario_from_dict(d, "s.toml")).interpolation == mode
        d["value_function"]["path"] = "auto:coarse"
        assert make_value_function(scenario_from_dict(d, "s.toml"), cache_dir=path.parent).interpolation == mode


@pytest.mark.parametrize("network, edge", [("weave", "ramp_in"), ("merge", "in_right"), ("merge", "in_left"),
                                           ("highway", "ramp_in")])
def test_every_start_along_an_entry_lane_gets_a_plan_onto_the_road_along_x(network, edge):
    """From 5 % to 95 % of each network's entry lanes (their bends included) the fixed plan starts at the
    robot's pose, stays within the lane's allowance of its centre line until the road runs along +x
    (``plan_from_x``), and ends in the goal lane heading along +x."""
    from weaving_cosim.cosim.network import build_network
    from weaving_cosim.cosim.road import load_network_map

    netmap = load_network_map(build_network(network))
    length = netmap.lane_length(edge, 0)
    allowed = 0.5 * (3.7 - X1.width) - ENTRY_LANE_MARGIN
    for pos in np.linspace(0.05, 0.95, 7) * length:
        d = copy.deepcopy(BASE)
        d["sumo"]["network"], d["humans"] = network, []
        d["robot"].update(edge=edge, position=float(pos), goal_lane=1, speed=25.0 if network == "highway" else 8.0)
        run = prepare(scenario_from_dict(d, "setup.toml"))
        ref = run.reference
        assert (ref.x[0], ref.y[0], ref.heading[0]) == pytest.approx(run.robot_pose, abs=1e-9)
        entry = ref.x < run.plan_from_x
        if entry.any():
            lane = netmap.lane_ahead(edge, 0, float(pos))
            assert _distance_to_polyline(ref.x[entry], ref.y[entry], lane).max() <= allowed + 1e-6
        assert ref.y[-1] == pytest.approx(run.road.centre_y(1), abs=1e-6) and abs(ref.heading[-1]) < 0.01
        assert np.all(np.diff(ref.t) > 0) and np.all(np.diff(ref.s) > 0)
