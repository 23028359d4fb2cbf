"""The human's top speed (``humans.N.max_speed``, ``cosim.humans.TopSpeed``, ``cosim.setup.human_max_speed``):
never exceeded, reached as v(t) = min(v0 + a t, max_speed) under a constant acceleration, its default read
from the value function's v_H axis, and bad values rejected with the file and key named."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from weaving_cosim.cosim import run_scenario
from weaving_cosim.cosim.humans import TopSpeed
from weaving_cosim.cosim.setup import human_max_speed, value_speed_top
from weaving_cosim.reachability.analytic import AnalyticValueFunction
from weaving_cosim.reachability.banded import BandedValueFunction
from weaving_cosim.reachability.bands import TOP_SPEED
from weaving_cosim.reachability.grid import Grid
from weaving_cosim.reachability.value_function import ValueFunction
from weaving_cosim.scenario import load_scenario, scenario_from_dict
from weaving_cosim.vehicles.compiled import unicycle_rk4_step
from weaving_cosim.vehicles.params import X1_HUMAN

DT = 0.01


class Constant:
    """A policy asking for the same (omega, a) at every step."""

    def __init__(self, a: float, omega: float = 0.0):
        self.u = (omega, a)

    def control(self, t, human, robot, road, memory):
        return self.u


def drive(policy, v0: float, steps: int) -> np.ndarray:
    """Speeds v_0..v_steps of the unicycle driven by ``policy`` (the loop's RK4 step, dt = 0.01 s)."""
    state, speeds = np.array([0.0, 0.0, 0.0, v0]), [v0]
    for k in range(steps):
        u = policy.control(k * DT, state, None, None, {})
        state = unicycle_rk4_step(state, float(u[0]), float(u[1]), DT)
        speeds.append(state[3])
    return np.array(speeds)


@pytest.mark.parametrize("v0, a", [(8.0, 2.0), (11.99, 1.5), (12.0, 2.5), (5.0, 0.7)])
def test_speed_follows_min_of_constant_acceleration_and_top_speed(v0, a):
    """v(t) = min(v0 + a t, 12) at every step, to rounding: the cap neither overshoots nor brakes early."""
    t = DT * np.arange(501)
    v = drive(TopSpeed(Constant(a), 12.0, DT), v0, 500)
    np.testing.assert_allclose(v, np.minimum(v0 + a * t, 12.0), rtol=0, atol=1e-9)
    assert v.max() <= 12.0 + 1e-12


def test_projection_first_then_cap_and_braking_is_free():
    """Asked for 100 m/s^2 the human gets the drive limit (HumanLimits, unchanged) up to the top speed; braking
    below it is not limited by the cap."""
    lim = X1_HUMAN
    assert lim.power_per_mass / 12.0 > lim.a_drive_max  # the drive force, not the power, binds up to 12 m/s
    t = DT * np.arange(301)
    v = drive(TopSpeed(Constant(100.0), 12.0, DT), 6.0, 300)
    np.testing.assert_allclose(v, np.minimum(6.0 + lim.a_drive_max * t, 12.0), rtol=0, atol=1e-9)
    v = drive(TopSpeed(Constant(-5.0), 12.0, DT), 12.0, 100)
    np.testing.assert_allclose(v, 12.0 - 5.0 * DT * np.arange(101), rtol=0, atol=1e-9)


def base(human: dict | None = None, vf_path: str = "") -> dict:
    return {"name": "top_speed", "duration": 3.0, "sumo": {"network": "merge"},
            "robot": {"edge": "in_right", "lane": 0, "position": 268.0, "speed": 8.0, "goal_lane": 1,
                      "controller": "tracking", "lane_change_start": 200.0},
            "value_function": {"path": vf_path, "eps": 0.4},
            "humans": [{"id": "human", "edge": "in_right", "lane": 0, "position": 250.0, "speed": 8.0,
                        "behaviour": "aggressive", "params": {"period": 60.0, "gain_speed": 10.0},
                        **(human or {})}]}


def small_vf(vh_hi: float, vh_lo: float = 1.0) -> ValueFunction:
    lo = (-15.0, -5.0, -1.5, vh_lo, -2.0, vh_lo, -1.0)
    hi = (15.0, 5.0, 1.5, vh_hi, 2.0, vh_hi, 1.0)
    grid = Grid(lo, hi, (2,) * 7)
    return ValueFunction(grid, np.ones(grid.shape))


def test_default_top_speed_follows_the_value_function(coarse):
    _, paper_box = coarse
    s = scenario_from_dict(base(), "s.toml")
    assert human_max_speed(s, 0, paper_box) == value_speed_top(paper_box) == paper_box.grid.hi[5] == 12.0
    assert human_max_speed(s, 0, small_vf(9.5)) == 9.5  # read from the grid, whatever its box
    banded = BandedValueFunction((small_vf(12.0), small_vf(22.0, 10.0)), name="two")
    assert human_max_speed(s, 0, banded) == human_max_speed(s, 0, banded.tracked()) == 22.0  # the top band's top
    assert human_max_speed(s, 0, None) == human_max_speed(s, 0, AnalyticValueFunction()) == TOP_SPEED
    explicit = scenario_from_dict(base({"max_speed": 10.0}), "s.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # inside V's axis: no warning
        assert human_max_speed(explicit, 0, paper_box) == 10.0


def test_explicit_top_speed_above_the_axis_is_accepted_with_one_warning(coarse):
    _, paper_box = coarse
    s = scenario_from_dict(base({"max_speed": 15.0}), "s.toml")
    with pytest.warns(UserWarning) as record:
        assert human_max_speed(s, 0, paper_box) == 15.0
    assert len(record) == 1
    message = str(record[0].message)
    assert "s.toml: humans.0 (human)" in message and "'humans.0.max_speed' = 15 m/s" in message and "12" in message


def test_start_speed_above_the_default_top_speed_is_an_error(coarse):
    _, paper_box = coarse
    s = scenario_from_dict(base({"speed": 13.0}), "fast.toml")
    with pytest.raises(ValueError, match=r"fast.toml: humans.0 \(human\): key 'humans.0.speed' = 13 m/s lies above "
                                         r"the human's top speed 12 m/s \(key 'humans.0.max_speed' unset"):
        human_max_speed(s, 0, paper_box)
    assert human_max_speed(s, 0, None) == TOP_SPEED  # no grid: the schema's top speed


@pytest.mark.parametrize("value, message", [
    (-1.0, r"key 'humans.0.max_speed' must be a number in \[0, 40\] m/s"),
    (math.nan, r"key 'humans.0.max_speed' must be a number in \[0, 40\] m/s"),
    (41.0, r"key 'humans.0.max_speed' must be a number in \[0, 40\] m/s"),
    ("fast", r"key 'humans.0.max_speed' must be a number"),
    (7.5, r"key 'humans.0.speed' = 8 m/s lies above key 'humans.0.max_speed' = 7.5 m/s"),
])
def test_bad_max_speed_names_the_file_and_key(tmp_path, value, message):
    path = tmp_path / "bad.toml"
    text = {str: f'"{value}"', float: "nan" if isinstance(value, float) and math.isnan(value) else repr(value)}
    path.write_text(TOML.replace("MAX", text[type(value)]))
    with pytest.raises(ValueError, match=message) as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_max_speed_is_refused_for_a_sumo_driven_human():
    d = base({"behaviour": "sumo", "params": {}, "max_speed": 10.0})
    with pytest.raises(ValueError, match=r"s.toml: key 'humans.0.max_speed' applies to the plugin-driven "
                                         r"behaviours; a 'sumo' human keeps SUMO's speeds"):
        scenario_from_dict(d, "s.toml")
    del d["humans"][0]["max_speed"]
    assert scenario_from_dict(d, "s.toml").humans[0].max_speed == 0.0  # the default: SUMO's speeds


def test_round_trip_keeps_max_speed():
    s = scenario_from_dict(base({"max_speed": 10.0}), "s.toml")
    assert s.humans[0].max_speed == 10.0 and scenario_from_dict(s.to_dict(), "s.toml") == s


@pytest.mark.parametrize("behaviour, params", [
    ("aggressive", {"period": 60.0, "gain_speed": 10.0}),  # v_d = v_R + 10 (x_R - x_H): far above 12 m/s
    ("adversarial", {"engage_distance": 30.0}),             # pursues, then plays u_H* inside the grid
])
def test_pursuing_human_stops_at_the_value_functions_top_speed(coarse, behaviour, params):
    """The human 18 m behind the robot (8 m/s, same lane) asks for full drive: in the SUMO run its speed rises
    as min(8 + a_drive t, 12) (the aggressive one, lane kept: its input is the drive limit) and never passes
    V's 12 m/s axis top; without the cap it would reach 8 + 2.85 * 3 = 16.6 m/s."""
    path, _ = coarse
    d = base({"behaviour": behaviour, "params": params}, str(path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = run_scenario(scenario_from_dict(d, "top.toml")).log
    v, t = log["human_v"].to_numpy(), log["t"].to_numpy()
    assert v.max() <= 12.0 + 1e-9
    assert v.max() >= 12.0 - 1e-9  # reached
    assert log["human_grid"].isin(["in grid", "far"]).all()  # never off V's speed axis
    if behaviour == "aggressive":
        np.testing.assert_allclose(v, np.minimum(8.0 + X1_HUMAN.a_drive_max * t, 12.0), rtol=0, atol=1e-6)


TOML = ('duration = 1.0\nsumo = { network = "merge" }\n'
        'robot = { edge = "in_right", lane = 0, position = 250.0, speed = 8.0, goal_lane = 1 }\n'
        'humans = [{ id = "human", edge = "in_left", lane = 0, position = 250.0, speed = 8.0, behaviour = "careless", '
        'max_speed = MAX }]\n')
