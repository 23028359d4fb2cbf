"""The real-scale highway network: 2+1 lanes, a 500 m weaving section at 30 m/s, demand at 1200-1800
veh/h per main lane (issue 18, item 3)."""

import xml.etree.ElementTree as ET

import pytest

from weaving_cosim.cosim.network import SCENARIO_ROOT, build_network
from weaving_cosim.cosim.road import load_network_map


def test_highway_weave_is_real_scale():
    net = build_network("highway")
    m = load_network_map(net)
    assert m.road.n_lanes == 3
    lanes = {lane.get("id"): lane for lane in ET.parse(net).getroot().iter("lane")}
    weave = [lanes[f"weave_{i}"] for i in range(3)]
    assert all(400.0 <= float(lane.get("length")) <= 600.0 for lane in weave)
    assert all(27.8 <= float(lanes[k].get("speed")) <= 33.3 for k in ("main_in_0", "main_in_1", "weave_1", "main_out_1"))
    assert m.lane_length("main_in", 1) > 800.0  # room to reach the weave at 30 m/s after a start-up


@pytest.mark.parametrize("level, per_lane", [("low", 1200), ("medium", 1500), ("high", 1800)])
def test_highway_demand_per_main_lane(level, per_lane):
    root = ET.parse(SCENARIO_ROOT / "demand" / f"highway_{level}.rou.xml").getroot()
    rates = {f.get("id"): float(f.get("period")[4:-1]) * 3600 for f in root.iter("flow")}
    main = sum(q for k, q in rates.items() if k.startswith("main_in"))
    assert main / 2 == pytest.approx(per_lane, rel=1e-3)


@pytest.mark.slow
def test_safe_mpc_keeps_v_at_eps_at_highway_speed():
    """highway_careless at 28 m/s on the 8-D speed bands (bands-slew-speed, built on first use, ~97 min on 2
    cores): MPC+HJI holds V >= eps (0.4 m) as the careless human drifts in 4 m ahead; tracking-only MPC
    lets V fall well below it (measured: 0.398 against -0.166; on bands-slew-medium 0.394 against -0.310, on
    bands-cheap 0.400 against 0.004)."""
    import warnings

    from weaving_cosim.cosim import run_scenario
    from weaving_cosim.scenario import load_scenario, scenario_from_dict

    sc = load_scenario(SCENARIO_ROOT / "scenarios" / "highway_careless.toml")
    out = {}
    for controller in ("safe", "tracking"):
        d = sc.to_dict()
        d["robot"]["controller"] = controller
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out[controller] = run_scenario(scenario_from_dict(d, sc.source)).summary
    eps = sc.value_function.eps
    assert not out["safe"]["collided"] and not out["safe"]["off_road"]
    assert out["safe"]["min_V"] >= eps - 0.05 and out["safe"]["clamped_steps"] == out["safe"]["unverified_steps"] == 0
    assert out["tracking"]["min_V"] < eps / 2


@pytest.mark.slow
@pytest.mark.parametrize("seed", [15, 35])
def test_the_look_ahead_trigger_stops_the_rear_attack_at_highway_speed(seed):
    """The highway sweep's aggressive seeds 15 and 35 (bands-slew-speed, built on first use): the human closes
    from 6-7 m behind-left at 2-3 m/s faster and cuts in at 29-32 m/s; V (3-4 m at the start) falls 2-3 m/s
    under the robot's best input before it is within eps, so with the paper's trigger (hji_lead 0) the first
    rows come too late and the cars collide; with the scenario's look-ahead (robot.mpc.hji_lead) they do not."""
    import warnings

    from weaving_cosim.batch import load_sweep
    from weaving_cosim.cosim import run_scenario
    from weaving_cosim.scenario import scenario_from_dict

    sweep = load_sweep(SCENARIO_ROOT / "sweeps" / "highway.toml")
    case = next(c for c in sweep.cases if c.seed == seed and dict(c.overrides) == {
        "robot.controller": "safe", "humans.0.behaviour": "aggressive"})
    sc = sweep.scenario(case)
    assert dict(sc.robot.mpc).get("hji_lead", 0.0) > 0
    out = {}
    for lead in (0.0, dict(sc.robot.mpc)["hji_lead"]):
        d = sc.to_dict()
        d["robot"]["mpc"]["hji_lead"] = lead
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out[lead] = run_scenario(scenario_from_dict(d, sc.source)).summary
    assert all(s["safe_start"] for s in out.values())
    assert out[0.0]["collided"] and not out[dict(sc.robot.mpc)["hji_lead"]]["collided"]


def test_the_interaction_planner_keeps_highway_speed():
    """``highway_traffic`` with the interaction planner and tracking-only MPC (no value function), 4 s from the
    ramp's straight end at 25 m/s: the section's 30 m/s limit sets the planner's speed band to 24-30 m/s
    (``cosim.components.planner_settings``), so the plan holds the robot's speed.  With the 6-12 m/s default
    band (set explicitly) the robot is down to 8.5 m/s after the same 4 s."""
    from weaving_cosim.cosim import run_scenario
    from weaving_cosim.scenario import load_scenario, scenario_from_dict

    d = load_scenario(SCENARIO_ROOT / "scenarios" / "highway_traffic.toml").to_dict()
    d["robot"].update(controller="tracking", planner="interaction")
    d["value_function"]["path"] = ""
    d["sumo"].update(demand="none", warmup=0.0)
    d["duration"] = 4.0
    d["humans"][0]["position"] = 800.0  # behind the robot's start, out of the way
    result = run_scenario(scenario_from_dict(d, "highway_planner.toml"))
    log = result.log
    assert log.ref_v.min() > 23.0 and log.ux.min() > 23.0
    assert not result.summary["collided"] and not result.summary["off_road"]


def _highway_traffic_summary(seed: int, planner: str) -> dict:
    """The summary of ``sweeps/highway_traffic.toml``'s MPC+HJI case of ``seed`` with ``planner``, run here."""
    import warnings

    from weaving_cosim.batch.sweep import load_sweep
    from weaving_cosim.cosim import run_scenario

    sweep = load_sweep(SCENARIO_ROOT / "sweeps" / "highway_traffic.toml")
    case = next(c for c in sweep.cases if c.seed == seed and dict(c.overrides)["robot.controller"] == "safe"
                and dict(c.overrides)["robot.planner"] == planner)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_scenario(sweep.scenario(case)).summary


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 19])
def test_mpc_hji_with_the_interaction_planner_stays_on_the_road_in_highway_traffic(seed):
    """``sweeps/highway_traffic.toml``, MPC+HJI with the interaction planner (bands-slew-speed, built on first use),
    seeds 11 and 19: with a 15-30 m/s band and the whole avoidance input against unverified traffic both left the
    road (a car passing 10 m/s faster spans two of V's bands); with the 24-30 m/s band and the force-only fallback
    neither does, and neither collides (README, "Highway speeds")."""
    summary = _highway_traffic_summary(seed, "interaction")
    assert not summary["collided"] and not summary["off_road"] and summary["weave_completed"]


@pytest.mark.slow
@pytest.mark.parametrize("seed, planner", [(3, "interaction"), (6, "fixed")])
def test_the_cross_boxes_judge_the_pairs_of_unequal_speed_in_highway_traffic(seed, planner):
    """``sweeps/highway_traffic.toml``, MPC+HJI (bands-slew-speed with its cross boxes, built on first use). On the four
    diagonal bands alone: seed 3 with the interaction planner merged at 13-18 m/s beside 25-27 m/s traffic, 198
    unverified steps, min V -28.8 m, weave not completed; seed 6 with the fixed plan, 53 unverified steps (the robot at
    24 m/s beside a 17 m/s car from the ramp), collided.  With Ux 10-22 x v_H 20-32 and Ux 20-32 x v_H 10-22 every
    pair is judged, and neither run collides (README, "Highway speeds")."""
    summary = _highway_traffic_summary(seed, planner)
    assert summary["unverified_steps"] == 0
    assert not summary["collided"] and not summary["off_road"] and summary["weave_completed"]
    assert summary["min_V"] > -0.5
