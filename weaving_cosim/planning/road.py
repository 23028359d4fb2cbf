"""The planner's view of the weaving section: straight lanes along +x (road coordinates s = x, lateral y)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_LANE_FIELDS = ("lane_y", "lane_center_y", "lane_centre_y", "lane_centers_y", "lane_centres_y")


@dataclass(frozen=True)
class PlannerRoad:
    """Straight weaving section along +x.

    ``lane_y`` are the lane centre lines [m] (y north), ``lane_width`` [m], and the section where the
    lane swap must happen spans ``weave_start_x`` <= x <= ``weave_end_x`` [m].
    """

    lane_y: tuple[float, ...]
    lane_width: float
    weave_start_x: float
    weave_end_x: float

    def __post_init__(self) -> None:
        lanes = tuple(float(y) for y in self.lane_y)
        object.__setattr__(self, "lane_y", lanes)
        if len(lanes) < 2:
            raise ValueError(f"PlannerRoad.lane_y needs at least 2 lane centres, got {lanes!r}")
        values = lanes + (self.lane_width, self.weave_start_x, self.weave_end_x)
        if not all(math.isfinite(float(v)) for v in values):
            raise ValueError(f"PlannerRoad fields must be finite, got {self!r}")
        if not self.lane_width > 0:
            raise ValueError(f"PlannerRoad.lane_width must be > 0 m, got {self.lane_width!r}")
        if not self.weave_end_x > self.weave_start_x:
            raise ValueError(f"PlannerRoad.weave_end_x ({self.weave_end_x}) must exceed weave_start_x "
                             f"({self.weave_start_x})")
        if len(set(lanes)) != len(lanes):
            raise ValueError(f"PlannerRoad.lane_y must hold distinct lane centres, got {lanes!r}")

    @classmethod
    def from_road(cls, road) -> "PlannerRoad":
        """Read any object with lane centre y values (``lane_y`` or ``lane_center(s)_y``), ``lane_width``,
        ``weave_start_x`` and ``weave_end_x`` (e.g. ``weaving_cosim.cosim.road.WeavingRoad``)."""
        if isinstance(road, cls):
            return road
        lanes = next((getattr(road, f) for f in _LANE_FIELDS if hasattr(road, f)), None)
        missing = [f for f in ("lane_width", "weave_start_x", "weave_end_x") if not hasattr(road, f)]
        if lanes is None or missing:
            need = (["lane_y (or lane_center_y)"] if lanes is None else []) + missing
            raise ValueError(f"road {type(road).__name__} lacks field(s) {', '.join(need)} needed by the planner")
        if isinstance(lanes, dict):
            lanes = [lanes[k] for k in sorted(lanes)]
        return cls(tuple(np.asarray(lanes, dtype=float).reshape(-1)), float(road.lane_width),
                   float(road.weave_start_x), float(road.weave_end_x))

    def nearest_lane(self, y: float) -> int:
        """Index of the lane whose centre is closest to ``y``."""
        return int(np.argmin(np.abs(np.asarray(self.lane_y) - y)))

    def neighbour_toward(self, lane: int, toward: int) -> int:
        """The lane next to ``lane`` in the direction of lane ``toward`` (by centre y); ``lane`` if equal."""
        if lane == toward:
            return lane
        ys = np.asarray(self.lane_y)
        side = np.sign(ys[toward] - ys[lane])
        cands = [i for i in range(len(ys)) if np.sign(ys[i] - ys[lane]) == side]
        return min(cands, key=lambda i: abs(ys[i] - ys[lane]))

    def merge_target(self, human_lane: int, robot_lane: int, robot_goal: int | None) -> int:
        """The lane a human in ``human_lane`` is assumed to want: the neighbour toward the robot's lane
        (the two cars swap), or toward the robot's goal when sharing its lane (itself if that is its lane)."""
        if human_lane != robot_lane:
            return self.neighbour_toward(human_lane, robot_lane)
        return self.neighbour_toward(human_lane, human_lane if robot_goal is None else robot_goal)

    def check_lane(self, lane: int, name: str) -> int:
        if not isinstance(lane, (int, np.integer)) or not 0 <= lane < len(self.lane_y):
            raise ValueError(f"{name} must be a lane index in [0, {len(self.lane_y) - 1}], got {lane!r}")
        return int(lane)
