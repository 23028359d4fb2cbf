"""The run log's schema (weaving_cosim.runlog): reserved human ids, the one summary of a real run, and
logs read back through the log module."""

import math

import numpy as np
import pandas as pd
import pytest

from weaving_cosim.road import WeavingRoad
from weaving_cosim.runlog import RESERVED_IDS, human_id_problem, human_ids, read_log, run_statistics
from weaving_cosim.runlog.schema import COLUMNS
from weaving_cosim.runlog.summary import outcome
from weaving_cosim.scenario import scenario_from_dict

BASE = {"name": "ids", "duration": 1.0,
        "sumo": {"network": "merge"},
        "robot": {"edge": "in_right", "lane": 0, "position": 250.0, "speed": 8.0, "goal_lane": 1},
        "humans": [{"id": "h", "edge": "in_left", "lane": 0, "position": 250.0, "speed": 8.0}]}


def with_id(hid):
    d = {**BASE, "humans": [{**BASE["humans"][0], "id": hid}]}
    return scenario_from_dict(d, "ids.toml")


@pytest.mark.parametrize("hid", ["ref", "ctrl", "min", "robot", "x", "sumo", "a_b", "", "h x"])
def test_ids_that_could_overwrite_a_log_column_are_refused(hid):
    with pytest.raises(ValueError, match=r"ids\.toml: key 'humans\.0\.id'"):
        with_id(hid)


def test_every_fixed_column_owner_is_reserved():
    # a human id h writes h_<field>: refusing '_' and the first word of every fixed column rules out overlap
    for col in COLUMNS:
        assert col.name.split("_")[0] in RESERVED_IDS
    for hid in ("human", "car-2", "h.1", "Adv"):
        assert human_id_problem(hid) is None
        fields = [f"{hid}_x", f"{hid}_V", f"{hid}_ctrl_values"]
        assert not set(fields) & {c.name for c in COLUMNS}


def test_human_ids_are_read_from_the_columns():
    log = pd.DataFrame({c: [0.0] for c in ("t", "x", "y", "ref_x", "ref_y", "h1_x", "h1_y", "h1_psi", "h1_v",
                                           "h2_x", "h2_y", "h2_psi", "h2_v", "h2_V", "min_dist")})
    assert human_ids(log) == ["h1", "h2"]


def test_outcome_conventions():
    log = pd.DataFrame({"t": [0.0, 0.1, 0.2], "ux": [3.0, 3.0, 3.0], "uy": [4.0, 4.0, 4.0],
                        "min_dist": [1.0, -0.1, -0.2], "nearest": ["a", "b", "c"],
                        "h_x": 0.0, "h_y": 0.0, "h_psi": 0.0, "h_v": 0.0, "h_V": [np.nan, np.nan, np.nan]})
    out = outcome(log)
    assert out["collided"] and out["collision_time"] == 0.1 and out["collision_with"] == "b"
    assert out["collision_speed"] == pytest.approx(5.0)  # hypot(Ux, Uy), not Ux
    assert out["min_V"] is None  # no value function: None, never NaN
    safe = outcome(log.assign(min_dist=1.0))
    assert not safe["collided"] and safe["collision_speed"] is None


def test_initial_value_and_safe_start_come_from_the_first_step_over_all_pairs():
    log = pd.DataFrame({"t": [0.0, 0.1], "ux": 8.0, "uy": 0.0, "min_dist": [3.0, 2.0], "nearest": "h",
                        "h_x": 0.0, "h_y": 0.0, "h_psi": 0.0, "h_v": 8.0, "h_V": [0.9, 0.2],
                        "pair_min_V": [0.5, 0.1]})
    out = outcome(log, eps=0.4)
    assert out["initial_V"] == pytest.approx(0.5)  # the lower of the human's 0.9 and the pairs' 0.5 at t = 0
    assert out["safe_start"] is True and out["min_V"] == pytest.approx(0.1)
    assert outcome(log, eps=0.6)["safe_start"] is False
    assert outcome(log)["safe_start"] is None  # no eps given: unknown, not False
    no_value = outcome(log.assign(h_V=np.nan, pair_min_V=np.nan), eps=0.4)
    assert no_value["initial_V"] is None and no_value["safe_start"] is None


def test_min_v_in_grid_leaves_out_the_steps_with_a_clamped_or_unverified_pair():
    log = pd.DataFrame({"t": [0.0, 0.1, 0.2, 0.3], "ux": 8.0, "uy": 0.0, "min_dist": 2.0, "nearest": "h",
                        "h_x": 0.0, "h_y": 0.0, "h_psi": 0.0, "h_v": 8.0, "h_V": [0.9, -4.5, 0.3, 0.6],
                        "h_grid": ["in grid", "clamped", "in grid", "in grid"],
                        "pair_min_V": [0.9, -4.5, 0.3, -0.2], "pair_clamped": 0, "pair_unverified": [0, 0, 0, 1]})
    out = outcome(log)
    assert out["min_V"] == pytest.approx(-4.5)  # the conservative off-grid reading counts in min V
    assert out["min_V_in_grid"] == pytest.approx(0.3)  # the human's clamped step and the unverified pair's are out
    assert outcome(log.assign(h_grid="clamped"))["min_V_in_grid"] is None


def test_min_v_humans_is_over_the_designated_humans_only():
    """A traffic car closing to SUMO's minGap behind a stopped robot lowers min V, not min_V_humans."""
    log = pd.DataFrame({"t": [0.0, 0.1, 0.2], "ux": 8.0, "uy": 0.0, "min_dist": 2.0, "nearest": "h",
                        "h_x": 0.0, "h_y": 0.0, "h_psi": 0.0, "h_v": 8.0, "h_V": [0.9, 0.4, 0.7],
                        "pair_min_V": [0.9, 0.4, -2.1]})
    out = outcome(log)
    assert out["min_V"] == pytest.approx(-2.1) and out["min_V_humans"] == pytest.approx(0.4)
    assert outcome(log.assign(h_V=np.nan))["min_V_humans"] is None


def test_run_statistics_uses_the_road_edges_and_the_given_width():
    t = np.arange(0, 1, 0.1)
    log = pd.DataFrame({"t": t, "x": 5.0, "y": -1.0, "psi": 0.0, "ux": 8.0, "uy": 0.0, "r": 0.0, "delta": 0.0,
                        "ref_x": 5.0, "ref_y": -1.0, "ref_heading": 0.0, "min_dist": 2.0})
    road = WeavingRoad((0.0, 3.7), 3.7, 0.0, 100.0)
    # right road edge y_min = -1.85 m: a 2 m wide box at y = -1 reaches -2.0; the X1 (1.87 m) reaches -1.935
    assert run_statistics(log, road, width=2.0)["lane_excursion"] == pytest.approx(0.15)
    assert run_statistics(log, road)["lane_excursion"] == pytest.approx(0.085)


def test_a_run_log_round_trips_through_the_log_module(tmp_path):
    from weaving_cosim.cosim import run_scenario

    scenario = scenario_from_dict({**BASE, "value_function": {"path": "analytic"}}, "ids.toml")
    res = run_scenario(scenario, out_dir=tmp_path)
    log = read_log(tmp_path)
    assert human_ids(log) == ["h"] and list(log.columns) == list(res.log.columns)
    s = res.summary
    stats = run_statistics(log, res.road)
    for key in ("collided", "collision_speed", "min_V", "min_distance", "mean_lateral_deviation",
                "lane_excursion", "intervention_fraction"):
        assert s[key] == stats[key] or (isinstance(s[key], float) and math.isclose(s[key], stats[key])), key
