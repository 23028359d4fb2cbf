"""The weaving section, the one road description shared by the co-simulation, the planner and the analysis.

A straight section along +x (east): lane centre lines y [m] per lane index (0 = rightmost, SUMO's order),
one lane width [m], and the section's start/end x [m] (global frame, so the planner's road coordinates are
s = x, lateral y).  ``cosim.road.load_network_map`` reads it from a built SUMO network.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WeavingRoad:
    """Straight weaving section along +x (see the module docstring); validated on construction."""

    lane_y: tuple[float, ...]
    lane_width: float
    weave_start_x: float
    weave_end_x: float
    edge: str = "weave"
    """The SUMO edge of the section."""
    speed_limit: float | None = None
    """Speed limit [m/s] of the section's lanes (the SUMO edge's), None if unknown."""

    def __post_init__(self) -> None:
        lanes = tuple(float(y) for y in self.lane_y)
        object.__setattr__(self, "lane_y", lanes)
        if len(lanes) < 2:
            raise ValueError(f"WeavingRoad.lane_y needs at least 2 lane centres, got {lanes!r}")
        values = lanes + (self.lane_width, self.weave_start_x, self.weave_end_x)
        if not all(math.isfinite(float(v)) for v in values):
            raise ValueError(f"WeavingRoad fields must be finite, got {self!r}")
        if not self.lane_width > 0:
            raise ValueError(f"WeavingRoad.lane_width must be > 0 m, got {self.lane_width!r}")
        if not self.weave_end_x > self.weave_start_x:
            raise ValueError(f"WeavingRoad.weave_end_x ({self.weave_end_x}) must exceed weave_start_x "
                             f"({self.weave_start_x})")
        if self.speed_limit is not None and not (math.isfinite(self.speed_limit) and self.speed_limit > 0):
            raise ValueError(f"WeavingRoad.speed_limit must be a finite speed > 0 m/s or None, "
                             f"got {self.speed_limit!r}")
        if len(set(lanes)) != len(lanes):
            raise ValueError(f"WeavingRoad.lane_y must hold distinct lane centres, got {lanes!r}")

    @property
    def n_lanes(self) -> int:
        return len(self.lane_y)

    @property
    def y_min(self) -> float:
        """Right road edge of the section [m]."""
        return self.lane_y[0] - 0.5 * self.lane_width

    @property
    def y_max(self) -> float:
        """Left road edge of the section [m]."""
        return self.lane_y[-1] + 0.5 * self.lane_width

    @property
    def length(self) -> float:
        return self.weave_end_x - self.weave_start_x

    def lane_at(self, y: float) -> int:
        """Index of the lane whose centre is nearest to ``y`` [m]."""
        return int(np.argmin(np.abs(np.asarray(self.lane_y) - y)))

    def centre_y(self, lane: int) -> float:
        if not 0 <= lane < self.n_lanes:
            raise ValueError(f"lane index {lane!r} not on edge {self.edge!r} (0..{self.n_lanes - 1})")
        return self.lane_y[lane]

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


def as_road(road, name: str = "road") -> WeavingRoad:
    """``road`` itself if it is a ``WeavingRoad``; else a ValueError naming ``name``."""
    if not isinstance(road, WeavingRoad):
        raise ValueError(f"{name} must be a weaving_cosim.road.WeavingRoad, got {type(road).__name__}")
    return road
