"""``backend = "highway-env"``: the careless-human finding on highway-env's road built from the SUMO merge
network (tracking-only MPC collides and highway-env reports the crash; MPC + HJI does not collide), the
same log schema as SUMO's runs, the background traffic from the demand file (its count against SUMO's after
the same warm-up, seeding, the planner and the traffic file seeing it), and the bad-input errors.  Value
function: the analytic look-ahead stand-in (``reachability.analytic.AnalyticValueFunction``; the shipped
scenarios name the paper grid), eps 0.05."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import numpy as np

from weaving_cosim.cosim import run_scenario
from weaving_cosim.cosim.highway_backend import highway_run
from weaving_cosim.cosim.highway_traffic import TrafficCar, read_flows, read_vtypes
from weaving_cosim.cosim.setup import prepare
from weaving_cosim.cosim.sumo_io import close_sumo, start_sumo
from weaving_cosim.runlog import COLUMNS
from weaving_cosim.runlog.traffic import RECORD_RANGE
from weaving_cosim.scenario import load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[2] / "sumo_scenarios" / "scenarios"


def scenario(name: str, **top):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    d = sc.to_dict()
    d.update(top)
    d["value_function"].update(path="analytic", eps=0.05)  # the shipped scenario's paper grid takes ~8 min
    d["robot"].setdefault("mpc", {})["hji_lead"] = 0.0  # with the paper's trigger (``MPCSettings.hji_lead``)
    return d, sc.source


def run(name: str, controller: str):
    d, src = scenario(name, backend="highway-env")
    d["robot"]["controller"] = controller
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_scenario(scenario_from_dict(d, src))


def test_careless_human_merge_on_highway_env():
    tracking, safe = run("merge_careless", "tracking"), run("merge_careless", "safe")
    assert tracking.summary["collided"] and tracking.summary["sumo_collision"]  # our check and highway-env's
    assert not safe.summary["collided"] and not safe.summary["sumo_collision"]
    assert safe.summary["min_distance"] > 0.0
    d, src = scenario("merge_careless", duration=1.0)  # the same scenario on SUMO: the same log columns
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sumo = run_scenario(scenario_from_dict(d, src))
    assert list(safe.log.columns) == list(sumo.log.columns)
    assert {c.name for c in COLUMNS} <= set(safe.log.columns)
    assert safe.summary["steps"] == len(safe.log) == round(safe.scenario.duration / safe.scenario.robot.control_dt)


def test_unsupported_highway_env_version_names_the_supported_ones(monkeypatch):
    import highway_env

    monkeypatch.setattr(highway_env, "__version__", "1.9.1")
    d, src = scenario("merge_careless", backend="highway-env")
    with pytest.raises(ValueError, match=r"merge_careless.toml: backend = 'highway-env' supports highway-env "
                                         r"1\.12\.x; found highway-env 1\.9\.1"):
        run_scenario(scenario_from_dict(d, src))


def test_bad_backend_and_demand(tmp_path):
    d, src = scenario("merge_careless", backend="carla")
    with pytest.raises(ValueError, match=r"key 'backend'.*'sumo'.*'highway-env'"):
        scenario_from_dict(d, src)
    bad = tmp_path / "bad.rou.xml"
    bad.write_text('<routes><route id="r" edges="in_left weave"/><flow id="f" route="r" period="2"/></routes>')
    with pytest.raises(ValueError, match=r"bad.rou.xml: flow 'f': the highway-env backend runs Poisson flows"):
        read_flows(bad)
    bad.write_text('<routes><flow id="f" route="nowhere" period="exp(0.1)"/></routes>')
    with pytest.raises(ValueError, match=r"flow 'f' names route 'nowhere', not defined"):
        read_flows(bad)


def background(demand: str, seed: int):
    """The highway-env road of ``weave_traffic`` after the warm-up, and the same scenario's SUMO count."""
    d, src = scenario("weave_traffic", backend="highway-env", seed=seed)
    d["sumo"]["demand"] = demand
    setup = prepare(scenario_from_dict(d, src))
    run = highway_run(setup)
    cars = [v for v in run.world.road.vehicles if isinstance(v, TrafficCar)]
    return setup, run, cars


def sumo_count(setup) -> int:
    conn = start_sumo(setup.options)
    try:
        conn.simulation.step(setup.scenario.sumo.warmup)
        return conn.vehicle.getIDCount()
    finally:
        close_sumo(conn)


def expected_count(setup) -> float:
    """Free flow: each flow holds rate * min(warm-up, travel time along its route at the mean desired speed)."""
    net, warmup = setup.netmap.net, setup.scenario.sumo.warmup
    mean_factor = read_vtypes()["car"].speed_factor[0]
    return sum(f.rate * min(warmup, sum(net.getEdge(e).getLength() / (net.getEdge(e).getSpeed() * mean_factor)
                                        for e in f.route))
               for f in read_flows(setup.options.route_file))


def test_background_traffic_follows_the_demand_level_and_the_seed():
    counts, runs = {}, {}
    for demand in ("low", "medium", "high"):
        setup, _, runs[demand] = background(demand, 3)
        counts[demand] = (len(runs[demand]), expected_count(setup), sumo_count(setup))
    assert counts["low"][0] < counts["medium"][0] < counts["high"][0]
    for ours, expected, _ in counts.values():  # Poisson count, less the start clearance and the queueing
        assert expected - 3 * np.sqrt(expected) - 3 <= ours <= expected + 3 * np.sqrt(expected), counts
    ours, sumo = sum(c[0] for c in counts.values()), sum(c[2] for c in counts.values())
    assert 0.6 * sumo <= ours <= 1.5 * sumo, counts  # SUMO after the same warm-up (queues in the weave)
    pos = lambda cars: [tuple(np.round(c.position, 6)) for c in cars]  # noqa: E731
    assert pos(runs["medium"]) == pos(background("medium", 3)[2]) != pos(background("medium", 4)[2])
    assert all(c.LENGTH == 4.5 and c.WIDTH == 1.8 for c in runs["medium"])  # the "car" vType's box


def test_background_traffic_is_seen_and_recorded():
    d, src = scenario("weave_traffic", backend="highway-env", duration=1.0)
    d["sumo"]["demand"] = "high"
    d["robot"]["planner"] = "interaction"
    sc = scenario_from_dict(d, src)
    planner, observed = prepare(sc).planner, set()

    class Spy:  # the scenario's interaction planner, recording the ids it is shown
        def __getattr__(self, name):
            return getattr(planner, name)

        def observe(self, t, robot, humans, road, ids):
            observed.update(ids)
            return planner.observe(t, robot, humans, road, ids)

        def plan(self, t, robot, humans, road, ids):
            observed.update(ids)
            return planner.plan(t, robot, humans, road, ids)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_scenario(sc, planner=Spy())
    tr = result.traffic
    assert len(tr) and tr["id"].str.fullmatch(r"hw\d+").all()
    assert tr["t"].nunique() == round(1.0 / result.scenario.sumo.step_length)  # one snapshot per SUMO step
    robot_x = result.log.set_index("t")["x"]
    assert (np.abs(tr["x"].to_numpy() - robot_x.reindex(tr["t"], method="nearest").to_numpy()) <= RECORD_RANGE).all()
    assert result.log["n_vehicles"].max() > len(result.scenario.humans)  # traffic in the context range
    assert set(tr["id"]) <= observed  # every recorded car was shown to the planner (as SUMO's traffic is)
