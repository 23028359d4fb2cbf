"""``backend = "highway-env"``: the careless-human finding on highway-env's road built from the SUMO merge
network (tracking-only MPC collides and highway-env reports the crash; MPC + HJI does not collide), the
same log schema as SUMO's runs, and the bad-input errors.  Value function: the analytic look-ahead stand-in
(``reachability.analytic.AnalyticValueFunction``; the shipped scenarios name the paper grid), eps 0.05."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from weaving_cosim.cosim import run_scenario
from weaving_cosim.runlog import COLUMNS
from weaving_cosim.scenario import load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[2] / "sumo_scenarios" / "scenarios"


def scenario(name: str, **top):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    d = sc.to_dict()
    d.update(top)
    d["value_function"].update(path="analytic", eps=0.05)  # the shipped scenario's paper grid takes ~8 min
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


def test_bad_backend_and_demand():
    d, src = scenario("merge_careless", backend="carla")
    with pytest.raises(ValueError, match=r"key 'backend'.*'sumo'.*'highway-env'"):
        scenario_from_dict(d, src)
    d, src = scenario("merge_careless", backend="highway-env")
    d["sumo"]["demand"] = "low"
    with pytest.raises(ValueError, match=r"key 'sumo.demand' must be 'none' with backend = 'highway-env'"):
        run_scenario(scenario_from_dict(d, src))
