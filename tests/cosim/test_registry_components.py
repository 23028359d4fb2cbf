"""Behaviour and controller registries: each declares its name and parameters once; the scenario validates
against them; adding a behaviour is one class.  The one cache-directory rule for every command."""

import copy
import dataclasses
from typing import ClassVar

import pytest

from weaving_cosim.cosim import components, humans
from weaving_cosim.scenario import BEHAVIOUR_PARAMS, scenario_from_dict
from weaving_cosim.spec import Num

BASE = {"name": "reg", "duration": 1.0, "sumo": {"network": "merge"},
        "robot": {"edge": "in_right", "lane": 0, "position": 250.0, "speed": 8.0, "goal_lane": 1},
        "humans": [{"id": "h", "edge": "in_left", "lane": 0, "position": 250.0, "speed": 8.0}]}


def test_scenario_choices_come_from_the_registries():
    assert set(BEHAVIOUR_PARAMS) == set(humans.BEHAVIOURS) == {"sumo", "careless", "aggressive", "adversarial"}
    assert set(components.CONTROLLERS) == {"tracking", "safe", "switching"}
    d = copy.deepcopy(BASE)
    d["robot"]["controller"] = "nope"
    with pytest.raises(ValueError, match=r"key 'robot\.controller' must be one of 'tracking', 'safe', 'switching'"):
        scenario_from_dict(d, "reg.toml")


def test_adding_a_behaviour_is_one_class(monkeypatch):
    monkeypatch.setitem(humans.BEHAVIOURS, "brake", None)  # removed again after the test

    @humans.behaviour
    @dataclasses.dataclass(frozen=True)
    class Brake:
        decel: float
        name: ClassVar[str] = "brake"
        params: ClassVar[dict] = {"decel": Num(2.0, 0.0, 9.0, "m/s^2")}

        @classmethod
        def build(cls, cfg, road, own_lane, worst_case, where):
            return cls(cfg.param("decel"))

        def control(self, t, human, robot, road, memory):
            return 0.0, -self.decel

    d = copy.deepcopy(BASE)
    d["humans"][0].update(behaviour="brake", params={"decel": 3.0})
    s = scenario_from_dict(d, "reg.toml")
    policy = humans.make_behaviour(s.humans[0], None, 0, None, "reg.toml: humans.0")
    assert policy.control(0.0, None, None, None, {}) == (0.0, -3.0)
    d["humans"][0]["params"] = {"decel": 20.0}
    with pytest.raises(ValueError, match=r"key 'humans\.0\.params\.decel' must be a number in \[0, 9\]"):
        scenario_from_dict(d, "reg.toml")


def test_controllers_that_need_a_value_function_say_so():
    d = copy.deepcopy(BASE)
    d["robot"]["controller"] = "safe"
    with pytest.raises(ValueError, match=r"reg\.toml: key 'value_function\.path' is empty but robot\.controller = 'safe'"):
        components.make_value_function(scenario_from_dict(d, "reg.toml"))
