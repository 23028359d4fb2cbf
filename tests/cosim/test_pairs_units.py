"""Units of the pairs layer: the traffic's Kalman filters, the ``[[traffic]]`` scenario key, and the summary's
counts over all pairs (``pair_*`` columns)."""

import numpy as np
import pandas as pd
import pytest

from weaving_cosim.cosim.perception import TrafficFilters
from weaving_cosim.runlog.summary import outcome
from weaving_cosim.scenario import scenario_from_dict

BASE = {"name": "t", "duration": 1.0, "sumo": {"network": "weave"},
        "robot": {"edge": "weave", "lane": 1, "position": 20.0, "speed": 8.0, "goal_lane": 1},
        "humans": [{"id": "h", "edge": "weave", "lane": 2, "position": 20.0, "speed": 8.0}]}
CAR = {"id": "c", "edge": "weave", "lane": 0, "position": 40.0, "speed": 8.0}


def test_traffic_filters_track_cars_and_forget_those_out_of_range():
    kf = TrafficFilters(0.3, 2.0, np.random.default_rng(0))
    dt, v = 0.1, 8.0
    errors, speed_errors = [], []
    for k in range(100):
        x = 10.0 + v * dt * k
        cars = np.array([[x, 1.0, 0.0, 4.5, 1.8, v], [50.0, -3.0, 0.0, 4.5, 1.8, 0.0]])
        kf.update(cars, ["a", "b"] if k < 50 else ["a", "b2"], dt if k else 0.0)
        est = kf.estimates(["a"])[0]
        errors.append(abs(est[0] - x))
        speed_errors.append(abs(est[3] - v))
    assert set(kf.filters) == {"a", "b2"}
    # the filter beats a single measurement (mean |error| 0.24 m at std 0.3 m) once it has converged, and
    # tracks the speed (process noise 2 m/s^2: the velocity estimate wanders by about 0.5 m/s)
    assert np.mean(errors[50:]) < 0.2 and np.mean(speed_errors[50:]) < 0.6


def test_traffic_key_is_validated_and_round_trips():
    sc = scenario_from_dict({**BASE, "traffic": [{**CAR, "lane_change_to": 1, "lane_change_time": 2.0}]}, "s.toml")
    assert sc.traffic[0].lane_change_to == 1 and sc.traffic[0].max_speed == 0.0
    assert scenario_from_dict(sc.to_dict(), "s.toml") == sc
    with pytest.raises(ValueError, match=r"s\.toml: key 'traffic\.0\.id' = 'h' is already used"):
        scenario_from_dict({**BASE, "traffic": [{**CAR, "id": "h"}]}, "s.toml")
    with pytest.raises(ValueError, match=r"s\.toml.*traffic\.0\.lane_change_to"):
        scenario_from_dict({**BASE, "traffic": [{**CAR, "lane_change_to": -2}]}, "s.toml")
    with pytest.raises(ValueError, match=r"s\.toml: key 'traffic' must be an array of tables"):
        scenario_from_dict({**BASE, "traffic": {"id": "c"}}, "s.toml")


def test_scripted_start_on_a_human_is_refused():
    from weaving_cosim.cosim.setup import prepare

    d = {**BASE, "traffic": [{**CAR, "lane": 2, "position": 22.0}]}
    with pytest.raises(ValueError, match=r"start poses of humans\.0 \(h\) and traffic\.0 \(c\) overlap"):
        prepare(scenario_from_dict(d, "s.toml"), controller=None)


def test_outcome_counts_over_all_pairs():
    log = pd.DataFrame({"t": [0.0, 0.1, 0.2, 0.3], "ux": 8.0, "uy": 0.0, "min_dist": [1.0, -0.1, -0.2, 0.5],
                        "nearest": ["h", "car1", "car1", "h"],
                        "h_x": 0.0, "h_y": 0.0, "h_psi": 0.0, "h_v": 0.0, "h_V": [0.5, 0.4, 0.3, 0.6],
                        "h_grid": ["in grid"] * 4, "pair_min_V": [0.5, -0.3, -0.4, 0.6],
                        "pair_clamped": [0, 1, 0, 0], "pair_unverified": [0, 0, 2, 0],
                        "pair_traffic_dist": [3.0, -0.1, -0.2, np.inf], "pair_traffic_id": ["car1"] * 3 + [""]})
    out = outcome(log)
    assert out["min_V"] == pytest.approx(-0.4)  # a traffic pair's V, not only the humans'
    assert out["clamped_steps"] == 1 and out["unverified_steps"] == 1
    assert out["traffic_collisions"] == 1 and out["min_distance_traffic"] == pytest.approx(-0.2)
