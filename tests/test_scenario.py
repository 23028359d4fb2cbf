"""Scenario schema: defaults, round trip, and errors that name the file, the dotted key and the expectation."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from weaving_cosim.scenario import load_scenario, scenario_from_dict

SCENARIOS = sorted(p for p in (Path(__file__).resolve().parents[1] / "sumo_scenarios" / "scenarios").glob("*.toml")
                   if not p.name.startswith("_"))  # "_*": temporary files of other tests

BASE = {"duration": 10.0,
        "sumo": {"network": "merge"},
        "robot": {"edge": "in_right", "lane": 0, "position": 250.0, "speed": 8.0, "goal_lane": 1},
        "humans": [{"id": "h", "edge": "in_left", "lane": 0, "position": 250.0, "speed": 8.0,
                    "behaviour": "careless", "params": {"drift_time": 2.0}}]}


def test_defaults_filled_and_round_trip():
    s = scenario_from_dict(copy.deepcopy(BASE), "base.toml")
    assert s.name == "base" and s.seed == 0 and s.sumo.step_length == 0.1 and s.robot.control_dt == 0.01
    assert s.substeps == 10 and s.robot.controller == "safe" and s.robot.planner == "fixed"
    h = s.humans[0]
    assert h.param("drift_time") == 2.0 and h.param("lateral_speed") == 1.0 and h.param("target_lane") == -1
    d = s.to_dict()
    assert scenario_from_dict(d, "base.toml") == s
    assert d["humans"][0]["params"] == {"drift_time": 2.0, "lateral_speed": 1.0, "target_lane": -1}
    assert isinstance(d["humans"][0]["route"], list)


def test_dotted_override_as_a_sweep_would():
    d = scenario_from_dict(copy.deepcopy(BASE), "base.toml").to_dict()
    d["robot"]["speed"] = 10.0
    d["humans"][0]["params"]["drift_time"] = 4.5
    s = scenario_from_dict(d, "sweep.toml")
    assert s.robot.speed == 10.0 and s.humans[0].param("drift_time") == 4.5


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_shipped_scenarios_validate(path):
    s = load_scenario(path)
    assert scenario_from_dict(s.to_dict(), str(path)) == s


def _set(d, dotted, value):
    keys = dotted.split(".")
    for k in keys[:-1]:
        d = d[int(k)] if k.isdigit() else d.setdefault(k, {})
    if value is _DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


_DELETE = object()


@pytest.mark.parametrize("key, value, expected", [
    ("robot.speed", 45.0, "key 'robot.speed' must be a number in [0, 40] m/s (the value-function speed bands cover "
                          "up to 40 m/s), got 45.0"),
    ("humans.0.speed", 45.0, "key 'humans.0.speed' must be a number in [0, 40] m/s (the value-function speed bands"),
    ("robot.reference_speed", 41.0, "key 'robot.reference_speed' must be a number in [0, 40] m/s"),
    ("robot.speed", "fast", "key 'robot.speed' must be a number in [0, 40] m/s"),
    ("robot.speed", 0.0, "key 'robot.reference_speed' must be > 0 when key 'robot.speed' = 0"),
    ("robot.lane", 1.5, "key 'robot.lane' must be an integer in [0, 16], got 1.5"),
    ("robot.lane", True, "key 'robot.lane' must be an integer"),
    ("robot.controller", "pid", "key 'robot.controller' must be one of 'tracking', 'safe', 'switching'"),
    ("duration", 0.0, "key 'duration' must be a number in (0, 3600] s, got 0.0"),
    ("sumo.demand", "rush", "key 'sumo.demand' must be one of 'none', 'low', 'medium', 'high'"),
    ("sumo.gui", "yes", "key 'sumo.gui' must be true or false"),
    ("humans.0.behaviour", "drunk", "key 'humans.0.behaviour' must be one of 'sumo', 'careless'"),
    ("humans.0.params.lateral_speed", -1.0, "key 'humans.0.params.lateral_speed' must be a number in (0.05, 5]"),
    ("humans.0.params.period", 3.0, "unknown key 'humans.0.params.period'"),
    ("robot.colour", "red", "unknown key 'robot.colour'"),
    ("humans.0.route", "in_left", "key 'humans.0.route' must be a list of strings"),
    ("robot.edge", _DELETE, "missing key 'robot.edge' (a string)"),
    ("humans.0.id", "robot", "is reserved by the run log"),
    ("robot.control_dt", 0.03, "key 'sumo.step_length' (0.1 s) must be an integer multiple of key 'robot.control_dt'"),
])
def test_errors_name_file_key_and_expectation(key, value, expected):
    d = copy.deepcopy(BASE)
    _set(d, key, value)
    with pytest.raises(ValueError) as info:
        scenario_from_dict(d, "exp/bad.toml")
    assert str(info.value).startswith("exp/bad.toml: ") and expected in str(info.value)


def test_highway_speed_is_inside_the_top_band():
    from weaving_cosim.reachability.bands import BAND_SETS

    d = copy.deepcopy(BASE)
    d["robot"]["speed"] = 30.0
    d["humans"][0]["speed"] = 30.0
    s = scenario_from_dict(d, "exp/highway.toml")
    for band_set in BAND_SETS.values():
        top = band_set.diagonal[-1]
        assert top.speeds[0] <= s.robot.speed <= top.speeds[1] and top.speeds[0] <= s.humans[0].speed <= top.speeds[1]


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_scenario(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = [\n")
    with pytest.raises(ValueError, match=f"{bad}: not valid TOML"):
        load_scenario(bad)
    bad.write_text('duration = 5.0\n[sumo]\nnetwork = "merge"\n[robot]\nedge = "in_right"\nlane = -1\n')
    with pytest.raises(ValueError, match=f"{bad}: key 'robot.lane' must be an integer in \\[0, 16\\], got -1"):
        load_scenario(bad)


def test_interpolation_key():
    """``value_function.interpolation``: multilinear by default, conservative or residual on request, else a
    clear error."""
    assert scenario_from_dict(copy.deepcopy(BASE)).value_function.interpolation == "multilinear"
    d = copy.deepcopy(BASE)
    for mode in ("conservative", "residual"):
        d["value_function"] = {"path": "x.npz", "interpolation": mode}
        assert scenario_from_dict(d).value_function.interpolation == mode
    d["value_function"]["interpolation"] = "cubic"
    with pytest.raises(ValueError, match=r"s.toml: key 'value_function.interpolation' must be one of "
                                         r"'multilinear', 'conservative', 'residual', got 'cubic'"):
        scenario_from_dict(d, "s.toml")
