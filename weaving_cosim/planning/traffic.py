"""The planner's view of the traffic: which observed cars the intent model samples, which get the cheap
constant-velocity prediction, which are out of range.

With N cars around the robot, sampling every car would cost N runs of the scoring tree (samples x
candidates x steps each).  Instead (issue 15, item 3):

- out of range (``|ds| > interaction_range`` or ``|dy| > lateral_range`` lane widths): ignored;
- sampled (intent mixture, ``human_model``), at most ``max_sampled``: the designated humans in range
  first, then the conflicting cars, each group nearest first by ``hypot(ds, 2 dy)`` (a lane change counts
  as twice its length along the road).  A car conflicts when its centre is within ``0.75`` lane widths of
  one of the robot's candidate lanes and, both driving on at constant speed, its centre comes within
  ``conflict_distance`` of the robot's along the road inside the horizon;
- every other car in range: constant velocity in the road frame, its lateral position held inside the
  outermost lane centres (``constant_velocity``), scored against all candidates in one compiled pass
  (``reward.candidate_reward``).

The number of sampled cars is capped, and the cheap pass skips the cars that no candidate comes near,
so a replan costs the same in dense traffic as with a few cars around.
"""

from __future__ import annotations

import math
from typing import Hashable, NamedTuple

import numpy as np

from ..road import WeavingRoad


class CarSelection(NamedTuple):
    sampled: list[tuple[Hashable, np.ndarray]]
    """(key, road state (s, y, v, vy)) of the cars the intent model samples, the interacting one first."""
    predicted: list[tuple[Hashable, np.ndarray]]
    """(key, road state) of the cars in range given the constant-velocity prediction, nearest first."""
    ignored: list[Hashable]
    """Keys of the cars out of range."""


def conflicts(r0, car, targets: tuple[float, float], lane_width: float, horizon: float,
              conflict_distance: float) -> bool:
    """Whether ``car`` (s, y, v, vy) is in or next to one of the robot's candidate lanes (centre within
    0.75 lane widths of a lane centre in ``targets``) and comes within ``conflict_distance`` [m] of the
    robot (s, y, v, ...) along the road within ``horizon`` [s], both at constant speed."""
    if min(abs(car[1] - y) for y in targets) >= 0.75 * lane_width:
        return False
    ds, dv = car[0] - r0[0], car[2] - r0[2]
    t_min = min(max(-ds * dv / (dv * dv), 0.0), horizon) if dv != 0.0 else 0.0
    return abs(ds + dv * t_min) <= conflict_distance


def select_cars(r0, states: np.ndarray, keys: list, designated, road: WeavingRoad, targets: tuple[float, float],
                settings) -> CarSelection:
    """Split the cars ``states`` (N, 4) road frame (s, y, v, vy) with ``keys`` as the module docstring says.
    ``designated`` is a collection of keys, or None: every car counts as a designated human.
    ``settings`` is a ``PlannerSettings`` (ranges, ``max_sampled``, ``conflict_distance``)."""
    st = settings
    horizon = st.actions.n_steps * st.actions.dt
    ranked, ignored = [], []
    for i, (key, hs) in enumerate(zip(keys, states)):
        ds, dy = hs[0] - r0[0], hs[1] - r0[1]
        if abs(ds) > st.interaction_range or abs(dy) > st.lateral_range * road.lane_width:
            ignored.append(key)
        else:
            ranked.append((math.hypot(ds, 2.0 * dy), i))
    ranked.sort()
    order = [i for _, i in ranked]
    humans = [i for i in order if designated is None or keys[i] in designated]
    conflicting = [i for i in order if designated is not None and keys[i] not in designated
                   and conflicts(r0, states[i], targets, road.lane_width, horizon, st.conflict_distance)]
    sampled = (humans + conflicting)[:st.max_sampled]
    predicted = [i for i in order if i not in sampled]
    return CarSelection([(keys[i], states[i]) for i in sampled], [(keys[i], states[i]) for i in predicted], ignored)


def constant_velocity(cars: np.ndarray, n_steps: int, dt: float, y_bounds: tuple[float, float]) -> np.ndarray:
    """(M, n_steps + 1, 2) tracks (s, y) of cars (M, 4) road frame (s, y, v, vy) at constant velocity:
    s_k = s + v k dt, y_k = clip(y + vy k dt, *y_bounds) (a car does not drive off the road)."""
    cars = np.asarray(cars, dtype=float).reshape(-1, 4)
    if not np.isfinite(cars).all():
        raise ValueError(f"car states must be finite (s, y, v, vy) rows, got {cars!r}")
    t = dt * np.arange(n_steps + 1)
    s = cars[:, :1] + cars[:, 2:3] * t
    y = np.clip(cars[:, 1:2] + cars[:, 3:4] * t, y_bounds[0], y_bounds[1])
    return np.stack([s, y], axis=2)
