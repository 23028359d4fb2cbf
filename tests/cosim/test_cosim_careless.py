"""The paper's careless-human finding in the SUMO co-simulation: the human drifts into the robot's lane
at 1 m/s inside the weaving section.  Tracking-only MPC collides (or lets V drop below 0); MPC + HJI
(SafeMPC) does not collide.

Value function: the scenario's (``value_function.path``); the shipped scenarios use the analytic
look-ahead stand-in (``reachability.analytic.AnalyticValueFunction``) until the HJI cache is built.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from weaving_cosim.cosim import run_scenario
from weaving_cosim.scenario import load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[2] / "sumo_scenarios" / "scenarios"


def run(name: str, controller: str, value_function: dict | None = None) -> dict:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    d = sc.to_dict()
    d["robot"]["controller"] = controller
    d["value_function"].update(value_function or {})
    if d["value_function"]["path"] == "analytic":  # the paper's trigger: see ``MPCSettings.hji_lead``
        d["robot"].setdefault("mpc", {})["hji_lead"] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the MPC warns on each fallback step, OSQP on each solve
        return run_scenario(scenario_from_dict(d, sc.source)).summary


ANALYTIC = {"path": "analytic", "eps": 0.05}
"""The analytic stand-in (``reachability.analytic``) instead of the scenarios' paper-grid V, for speed: the
paper grid takes ~8 minutes to build; the finding with a solved V is the slow test below and the demo."""


def check_finding(name: str) -> None:
    tracking, safe = run(name, "tracking", ANALYTIC), run(name, "safe", ANALYTIC)
    assert tracking["collided"] or tracking["min_V"] < 0
    assert tracking["collided"] and tracking["sumo_collision"]  # both checks see it
    assert not safe["collided"] and not safe["sumo_collision"] and safe["min_distance"] > 0.0


def test_careless_human_merge():
    check_finding("merge_careless")


@pytest.mark.slow
def test_careless_human_weave():
    check_finding("weave_careless")


@pytest.mark.slow
def test_careless_human_merge_with_the_hji_value_function():
    """The same finding with the reachability solve (medium grid, built on first use, ~4 min) and the
    demo's eps = 0.4 m.  Only our oriented-box check is asserted for SafeMPC: SUMO's lane-aligned
    collision test reports a contact at a true gap of about 0.1 m while the robot is yawed."""
    hji = {"path": "auto:medium", "eps": 0.4}
    tracking, safe = run("merge_careless", "tracking", hji), run("merge_careless", "safe", hji)
    assert tracking["collided"] and tracking["min_V"] < 0
    assert not safe["collided"] and safe["min_distance"] > 0.05
