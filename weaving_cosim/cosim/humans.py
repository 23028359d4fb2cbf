"""Behaviours of the human car(s).  ``sumo``: SUMO's own car-following and lane changing (no override).
The others drive the human's dynamically extended unicycle (``vehicles.unicycle``) in the plugin, which
writes the pose back into SUMO, so the surrounding traffic reacts to it:

- ``careless``: keeps its lane and speed until ``drift_time``, then drifts at ``lateral_speed`` into
  ``target_lane`` (-1: the robot's lane at that moment) without regard for the robot (the paper's
  careless-driver experiment), then keeps that lane.
- ``aggressive``: every ``period`` s alternates its lateral target between the robot's lane centre (a
  cut-in at ``lateral_speed``) and its own lane, and closes the longitudinal gap to the robot
  (v_d = v_R + gain_speed (x_R - x_H)).
- ``adversarial``: within ``engage_distance`` of the robot it plays the HJI worst-case input
  u_H* = argmin_uH grad V . f(x_rel, u_R, u_H) (``reachability.game.worst_case_human_input``); outside
  the value function's grid it pursues the robot like ``aggressive``; farther away it keeps its lane.

Lateral tracking: heading target psi_d = clip(k_y (y_t - y), +-asin(v_lat / v)), omega = k_psi (psi_d - psi),
a = k_v (v_d - v); every input is projected into ``HumanLimits`` (``Unicycle.clip_control``), then capped by
the human's top speed (``TopSpeed``).

Top speed ``humans.N.max_speed`` [m/s] (``setup.human_max_speed``; default the top of the value function's
v_H axis: 12 m/s on the paper grid, a banded value function's top band's top, else ``bands.TOP_SPEED``):
a <= max(max_speed - v, 0) / dt, so no controller step of length dt ends above it (v' = v + a dt, the
acceleration held over the step); braking is never limited.  The vehicle games give the v_H faces of V's box
the speed-saturation (Neumann) boundary (``VehicleGame.boundary``): the human V was solved against cannot
leave its speed box, so with the cap the adversarial human plays the worst case of that same game instead
of driving out of the model (off the grid its pairs are clamped, then unverified: ``reachability.off_grid``).
``sumo`` humans and scripted/background traffic keep SUMO's speeds (lane limit x speedFactor:
``vtypes.add.xml``, the ``human`` type 1.0, ``car`` at most 1.1, so up to 12.1 m/s on the 11 m/s networks).

Registry: each behaviour is one class in ``BEHAVIOURS`` (``@behaviour``) declaring its ``name``, its
``humans.N.params`` specs (``params``, validated by ``scenario``) and ``build``; adding one is one class.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from ..road import WeavingRoad
from ..spec import Num, registrar

K_Y = 0.8
"""Lateral gain [rad/m] of the heading target."""
K_PSI = 3.0
"""Heading gain [1/s]."""
K_V = 0.8
"""Speed gain [1/s]."""


def track_lane(state, y_target: float, v_target: float, lateral_speed: float) -> tuple[float, float]:
    """(omega, a) steering the unicycle ``state`` (x, y, psi, v) to y = ``y_target`` [m] at lateral speed
    at most ``lateral_speed`` [m/s] and to speed ``v_target`` [m/s] (unclipped)."""
    _, y, psi, v = state
    limit = math.asin(min(lateral_speed / max(v, 1e-3), 1.0))
    psi_d = min(max(K_Y * (y_target - y), -limit), limit)
    return K_PSI * (psi_d - psi), K_V * (v_target - v)


BEHAVIOURS: dict[str, type] = {}
"""Behaviour name -> class (``name``, ``params``, ``build``)."""


behaviour = registrar(BEHAVIOURS)
"""Class decorator: register a behaviour class under its ``name``."""


@behaviour
class Sumo:
    name: ClassVar[str] = "sumo"
    params: ClassVar[dict] = {}

    @classmethod
    def build(cls, cfg, road: WeavingRoad, own_lane: int, worst_case, where: str):
        return None  # SUMO drives it


@behaviour
@dataclass(frozen=True)
class Careless:
    drift_time: float
    lateral_speed: float
    target_lane: int
    own_lane: int
    speed: float
    name: ClassVar[str] = "careless"
    params: ClassVar[dict] = {
        "drift_time": Num(3.0, 0.0, 3600.0, "s"),
        "lateral_speed": Num(1.0, 0.05, 5.0, "m/s", open_lo=True),
        "target_lane": Num(-1, -1, 16, integer=True),
    }

    @classmethod
    def build(cls, cfg, road: WeavingRoad, own_lane: int, worst_case, where: str):
        lane = int(cfg.param("target_lane"))
        if lane >= road.n_lanes:
            raise ValueError(f"{where}.params.target_lane must be -1 (the robot's lane) or a lane index on edge "
                             f"{road.edge!r} (0..{road.n_lanes - 1}), got {lane}")
        return cls(cfg.param("drift_time"), cfg.param("lateral_speed"), lane, own_lane, cfg.speed)

    def control(self, t, human, robot, road: WeavingRoad, memory: dict) -> tuple[float, float]:
        if t < self.drift_time:
            return track_lane(human, road.centre_y(self.own_lane), self.speed, self.lateral_speed)
        if "target" not in memory:
            lane = road.lane_at(robot[1]) if self.target_lane < 0 else self.target_lane
            memory["target"] = road.centre_y(lane)
        # constant lateral speed until the target line is reached (no proportional slow-down)
        _, y, psi, v = human
        gap = memory["target"] - y
        if abs(gap) > 0.05:
            psi_d = math.copysign(math.asin(min(self.lateral_speed / max(v, 1e-3), 1.0)), gap)
            return K_PSI * (psi_d - psi), K_V * (self.speed - v)
        return track_lane(human, memory["target"], self.speed, self.lateral_speed)


@behaviour
@dataclass(frozen=True)
class Aggressive:
    period: float
    lateral_speed: float
    gain_speed: float
    own_lane: int
    name: ClassVar[str] = "aggressive"
    params: ClassVar[dict] = {
        "period": Num(4.0, 0.5, 60.0, "s"),
        "lateral_speed": Num(1.5, 0.05, 5.0, "m/s"),
        "gain_speed": Num(0.5, 0.0, 10.0, "1/s"),
    }

    @classmethod
    def build(cls, cfg, road: WeavingRoad, own_lane: int, worst_case, where: str):
        return cls(cfg.param("period"), cfg.param("lateral_speed"), cfg.param("gain_speed"), own_lane)

    def control(self, t, human, robot, road: WeavingRoad, memory: dict) -> tuple[float, float]:
        cut_in = int(t // self.period) % 2 == 0
        y_t = robot[1] if cut_in else road.centre_y(self.own_lane)
        v_robot = math.hypot(robot[3], robot[4])
        return track_lane(human, y_t, max(v_robot + self.gain_speed * (robot[0] - human[0]), 0.0),
                          self.lateral_speed)


@behaviour
@dataclass(frozen=True)
class Adversarial:
    engage_distance: float
    own_lane: int
    speed: float
    worst_case: Callable
    """worst_case(robot (6,), human (4,), robot steering angle) -> (omega, a) or None where the value function
    has no gradient; the steering angle is ``memory["robot_steering"]`` (set by the loop each step)."""
    name: ClassVar[str] = "adversarial"
    params: ClassVar[dict] = {"engage_distance": Num(15.0, 0.0, 200.0, "m")}
    needs_value_function: ClassVar[bool] = True

    @classmethod
    def build(cls, cfg, road: WeavingRoad, own_lane: int, worst_case, where: str):
        if worst_case is None:
            raise ValueError(f"{where}: behaviour 'adversarial' needs a value function (set value_function.path)")
        return cls(cfg.param("engage_distance"), own_lane, cfg.speed, worst_case)

    def control(self, t, human, robot, road: WeavingRoad, memory: dict) -> tuple[float, float]:
        if math.hypot(robot[0] - human[0], robot[1] - human[1]) > self.engage_distance:
            return track_lane(human, road.centre_y(self.own_lane), self.speed, 1.0)
        u = self.worst_case(robot, human, memory.get("robot_steering", 0.0))
        if u is not None:
            return float(u[0]), float(u[1])
        v_robot = math.hypot(robot[3], robot[4])
        return track_lane(human, robot[1], v_robot + 0.5 * (robot[0] - human[0]), 2.0)


def make_behaviour(cfg, road: WeavingRoad, own_lane: int, worst_case: Callable | None, where: str):
    """Policy object with ``control(t, human, robot, road, memory) -> (omega, a)``; None for ``sumo``.
    ``where`` (file and ``humans.N``) prefixes errors."""
    if cfg.behaviour not in BEHAVIOURS:
        raise ValueError(f"{where}: unknown behaviour {cfg.behaviour!r} (one of {', '.join(BEHAVIOURS)})")
    return BEHAVIOURS[cfg.behaviour].build(cfg, road, own_lane, worst_case, where)


@dataclass(frozen=True)
class TopSpeed:
    """A behaviour's ``policy`` whose input keeps the human at or below ``max_speed`` [m/s] over steps of
    ``dt`` [s]: (omega, a) projected into ``HumanLimits`` (``clip_human``), then a <= max(max_speed - v, 0) / dt
    (module doc).  Lowering a >= 0 keeps the input in that set, so the loop's own projection leaves it as is."""

    policy: object
    max_speed: float
    dt: float

    def control(self, t, human, robot, road: WeavingRoad, memory: dict) -> np.ndarray:
        v = float(human[3])
        u = clip_human(self.policy.control(t, human, robot, road, memory), v)
        u[1] = min(u[1], max(self.max_speed - v, 0.0) / self.dt)
        return u


def clip_human(u, v: float) -> np.ndarray:
    """Project (omega, a) into the human's input set at speed v (``Unicycle.clip_control``)."""
    return _unicycle().clip_control(np.asarray(u, dtype=float), max(v, 1e-3))


@functools.lru_cache(maxsize=1)
def _unicycle():
    from ..vehicles.unicycle import Unicycle

    return Unicycle()
