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
a = k_v (v_d - v); every input is projected into ``HumanLimits`` (``Unicycle.clip_control``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..scenario import HumanConfig
from ..vehicles.unicycle import Unicycle
from .road import WeavingRoad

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


@dataclass(frozen=True)
class Careless:
    drift_time: float
    lateral_speed: float
    target_lane: int
    own_lane: int
    speed: float

    def control(self, t, human, robot, road: WeavingRoad, memory: dict) -> tuple[float, float]:
        if t < self.drift_time:
            return track_lane(human, road.centre_y(self.own_lane), self.speed, self.lateral_speed)
        if "target" not in memory:
            lane = road.lane_at(robot[1]) if self.target_lane < 0 else self.target_lane
            memory["target"] = road.centre_y(min(lane, road.n_lanes - 1))
        # constant lateral speed until the target line is reached (no proportional slow-down)
        _, y, psi, v = human
        gap = memory["target"] - y
        if abs(gap) > 0.05:
            psi_d = math.copysign(math.asin(min(self.lateral_speed / max(v, 1e-3), 1.0)), gap)
            return K_PSI * (psi_d - psi), K_V * (self.speed - v)
        return track_lane(human, memory["target"], self.speed, self.lateral_speed)


@dataclass(frozen=True)
class Aggressive:
    period: float
    lateral_speed: float
    gain_speed: float
    own_lane: int

    def control(self, t, human, robot, road: WeavingRoad, memory: dict) -> tuple[float, float]:
        cut_in = int(t // self.period) % 2 == 0
        y_t = robot[1] if cut_in else road.centre_y(self.own_lane)
        v_robot = math.hypot(robot[3], robot[4])
        return track_lane(human, y_t, max(v_robot + self.gain_speed * (robot[0] - human[0]), 0.0),
                          self.lateral_speed)


@dataclass(frozen=True)
class Adversarial:
    engage_distance: float
    own_lane: int
    speed: float
    worst_case: Callable
    """worst_case(robot (6,), human (4,)) -> (omega, a) or None where the value function has no gradient."""

    def control(self, t, human, robot, road: WeavingRoad, memory: dict) -> tuple[float, float]:
        if math.hypot(robot[0] - human[0], robot[1] - human[1]) > self.engage_distance:
            return track_lane(human, road.centre_y(self.own_lane), self.speed, 1.0)
        u = self.worst_case(robot, human)
        if u is not None:
            return float(u[0]), float(u[1])
        v_robot = math.hypot(robot[3], robot[4])
        return track_lane(human, robot[1], v_robot + 0.5 * (robot[0] - human[0]), 2.0)


def make_behaviour(cfg: HumanConfig, own_lane: int, worst_case: Callable | None):
    """Policy object with ``control(t, human, robot, road, memory) -> (omega, a)``; None for ``sumo``."""
    if cfg.behaviour == "sumo":
        return None
    if cfg.behaviour == "careless":
        return Careless(cfg.param("drift_time"), cfg.param("lateral_speed"), int(cfg.param("target_lane")),
                        own_lane, cfg.speed)
    if cfg.behaviour == "aggressive":
        return Aggressive(cfg.param("period"), cfg.param("lateral_speed"), cfg.param("gain_speed"), own_lane)
    if cfg.behaviour == "adversarial":
        if worst_case is None:
            raise ValueError(f"human {cfg.id!r}: behaviour 'adversarial' needs a value function "
                             "(set value_function.path)")
        return Adversarial(cfg.param("engage_distance"), own_lane, cfg.speed, worst_case)
    raise ValueError(f"human {cfg.id!r}: unknown behaviour {cfg.behaviour!r}")


UNICYCLE = Unicycle()


def clip_human(u, v: float) -> np.ndarray:
    """Project (omega, a) into the human's input set at speed v (``Unicycle.clip_control``)."""
    return UNICYCLE.clip_control(np.asarray(u, dtype=float), max(v, 1e-3))
