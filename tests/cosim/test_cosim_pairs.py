"""Every car is a pair, in the SUMO co-simulation (libsumo): two humans squeezing the robot need pairwise HJI
rows, and a SUMO background car (not a designated human) that cuts in is avoided by MPC + HJI, seen only
through the context subscription.  Value function: the solver-built coarse preset (``conftest.coarse``) at
eps = 0.71 m (its measured interpolation overstatement, ``test_control_hji_coarse``); the paper grid's
versions are the slow tests below."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from weaving_cosim.cosim import run_scenario
from weaving_cosim.runlog import human_ids
from weaving_cosim.scenario import load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[2] / "sumo_scenarios" / "scenarios"
COARSE_EPS = 0.71


def run(name: str, controller: str, vf_path, eps: float, k: int = 4, **top):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    d = sc.to_dict()
    d["robot"]["controller"] = controller
    d["robot"]["mpc"] = {"max_humans": k}
    d["value_function"].update(path=str(vf_path), eps=eps)
    d.update(top)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_scenario(scenario_from_dict(d, sc.source))


def pair_minima(res) -> dict:
    return {h: float(res.log[f"{h}_V"].min()) for h in ("left", "right")}


def check_squeeze(vf_path, eps: float) -> tuple:
    one, pairwise = run("weave_squeeze", "safe", vf_path, eps, k=1), run("weave_squeeze", "safe", vf_path, eps, k=4)
    # only the nearest pair: a collision, or V < 0 for a pair
    assert one.summary["collided"] or min(pair_minima(one).values()) < 0
    assert one.log["pair_active"].max() <= 1
    # pairwise rows: no collision, and both pairs held rows at once on some steps
    assert not pairwise.summary["collided"] and pairwise.summary["min_distance"] > 0
    assert (pairwise.log["pair_active"] >= 2).any()
    assert set(pairwise.log["pair_binding"]) - {""} == {"left", "right"}
    return one, pairwise


def test_two_humans_squeeze_the_robot(coarse):
    """On the coarse grid the squeeze is chaotic (the 7-D game ignores the steering slew limit, issues #13/#14):
    a 2e-5 rad steering difference at 3.9 s once turned no contact into a collision with 'left' while its rows
    bound at the slew limit (a strict xfail until the QP's steering preconditioning, ``control.qp``, after
    which the pairwise run keeps clear); the paper-grid version (slow) passes too."""
    path, _ = coarse
    one, _ = check_squeeze(path, COARSE_EPS)
    assert one.summary["collided"]


def check_cut_in(vf_path, eps: float):
    tracking, safe = run("weave_cut_in", "tracking", vf_path, eps), run("weave_cut_in", "safe", vf_path, eps)
    assert human_ids(safe.log) == []  # the cutter is not a designated human: traffic, seen through SUMO
    assert tracking.summary["collided"] and tracking.summary["collision_with"] == "cutter"
    assert tracking.summary["traffic_collisions"] == 1
    s, log = safe.summary, safe.log
    assert not s["collided"] and s["traffic_collisions"] == 0 and s["min_distance_traffic"] > 0
    acted = log["pair_active"] > 0
    assert acted.any() and (log.loc[acted, "pair_binding"] == "cutter").all()
    assert s["min_V"] == pytest.approx(float(log["pair_min_V"].min()))
    return tracking, safe


def test_background_car_cutting_in_is_avoided(coarse):
    path, _ = coarse
    _, safe = check_cut_in(path, COARSE_EPS)
    assert safe.log["ux"].min() < 6.0  # it braked behind the 5 m/s car


def test_traffic_is_perceived_with_the_humans_noise_model(coarse):
    """With perception noise the controller sees the cutter through a Kalman filter: its V (the controller's,
    the binding pair's) differs from V at the true state (pair_min_V), and the run stays safe."""
    path, _ = coarse
    res = run("weave_cut_in", "safe", path, COARSE_EPS, perception={"noise_std": 0.2, "process_noise": 2.0})
    log = res.log
    bound = log["pair_binding"] == "cutter"
    assert bound.any()
    diff = (log.loc[bound, "pair_binding_V"] - log.loc[bound, "pair_min_V"]).abs()
    assert diff.max() > 0.01
    assert not res.summary["collided"]


@pytest.mark.slow
def test_squeeze_with_the_paper_grid():
    """The same with the paper-grid V ('auto', built on first use) and the scenario's eps = 0.4 m: both
    pairs' V stays >= 0 with pairwise rows."""
    _, pairwise = check_squeeze("auto", 0.4)
    assert min(pair_minima(pairwise).values()) >= 0


@pytest.mark.slow
def test_cut_in_with_the_paper_grid():
    check_cut_in("auto", 0.4)


def test_crawling_traffic_car_is_clamped_like_a_human(coarse):
    """``test_cosim_off_grid``'s crawling car, as SUMO traffic: a scripted car at 0.5 m/s (below V's 1 m/s
    face) 18 m ahead in the robot's lane is "clamped" with a finite V (never a silent +inf inside the
    grid's position extent), counted in the summary, and its HJI rows brake the robot."""
    path, _ = coarse
    d = {"name": "crawl", "duration": 3.0, "sumo": {"network": "merge"},
         "robot": {"edge": "in_right", "lane": 0, "position": 250.0, "speed": 8.0, "goal_lane": 1,
                   "controller": "safe", "lane_change_start": 200.0},
         "value_function": {"path": str(path), "eps": COARSE_EPS},
         "traffic": [{"id": "slow", "edge": "in_right", "lane": 0, "position": 268.0, "speed": 0.5,
                      "max_speed": 0.5}]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_scenario(scenario_from_dict(d, "crawl.toml"))
    log, s = res.log, res.summary
    clamped = log["pair_clamped"] > 0
    assert clamped.any() and (log.loc[clamped, "pair_min_id"] == "slow").all()
    assert np.isfinite(log.loc[clamped, "pair_min_V"]).all()
    assert s["clamped_steps"] == int(clamped.sum()) and s["unverified_steps"] == 0
    assert (log.loc[clamped, "pair_active"] == 1).any() and log["ux"].iloc[-1] < 4.0  # braked
    assert not s["collided"]


@pytest.mark.slow
def test_demo_squeeze_the_human_outranks_a_follower():
    """The demo's aggressive seed 10 (its drawn human; `slew-medium-stop` at eps 0.8, built on first use; medium
    traffic): the robot slows for the human cutting in ahead while a SUMO car closes from behind in its lane.
    At equal weights (``traffic_hji_weight`` = 1) the follower's rows pull the robot on into the human; ranked
    (the default) the human's rows hold, no car is touched, and the follower stops behind the robot."""
    sc = load_scenario(SCENARIOS / "weave_demo.toml")
    d = sc.to_dict()
    d["seed"] = 10
    d["humans"][0].update(behaviour="aggressive", position=436.9219432898322, speed=9.43135068133797,
                          params={"gain_speed": 0.8420571395958942, "lateral_speed": 1.3079465867225366,
                                  "period": 1.7855635069675095})
    out = {}
    for weight in (1.0, 0.01):
        d["robot"]["mpc"] = {"traffic_hji_weight": weight}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out[weight] = run_scenario(scenario_from_dict(d, sc.source)).summary
    assert out[1.0]["safe_start"] and out[1.0]["collided"] and out[1.0]["collision_with"] == "human"
    ranked = out[0.01]
    assert not ranked["collided"] and ranked["traffic_collisions"] == 0 and ranked["min_distance_traffic"] > 1.0
