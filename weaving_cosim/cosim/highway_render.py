"""Frames of a run drawn by highway-env's off-screen renderer (``weaving-cosim animate --renderer
highway-env``), from the run's files, for either backend.

Decision: highway-env's renderer does not need a live env.  ``RoadGraphics`` draws any ``Road`` with its
vehicles on a ``WorldSurface`` (a pygame surface, ``SDL_VIDEODRIVER=dummy``: no display), so the frames are
made after the run, like the matplotlib ones: the road is rebuilt from the run's SUMO network
(``highway_backend.build_road``, the road the highway-env backend drives on) and, per frame, the robot
(green; red while the safety layer intervened, ``runlog.summary.intervention``), the humans (blue) and the
traffic of the traffic file's snapshot (grey, ``runlog.traffic``) are placed at their logged poses.
Recording frames during the run is therefore not needed, the run loop stays free of rendering, and the
frames are those of ``animation.frame_rows`` (the same count as the matplotlib renderer's).  highway-env
draws with y downwards; the frames are flipped so that north (+y) is up, as in the matplotlib frames.
highway-env's renderer shows the road and the vehicles only: no plan, no V gauge (the matplotlib renderer
has them).
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from ..animation import TRAFFIC_MAX_AGE, frame_rows
from ..runlog.schema import human_column, human_ids, require
from ..runlog.summary import intervention
from ..runlog.traffic import snapshot
from ..vehicles.params import X1

ROBOT_COLOR, ACTIVE_COLOR, HUMAN_COLOR, TRAFFIC_COLOR = (50, 200, 0), (255, 60, 60), (60, 120, 255), (170, 170, 170)
SIZE = (960, 240)
"""Frame size [px]."""
SCALING = 11.0
"""Pixels per metre: the 960 px frame spans +-43.6 m around the robot, inside ``runlog.traffic.RECORD_RANGE``."""


def _vehicle(road, x: float, y: float, psi: float, length: float, width: float, color):
    from highway_env.vehicle.kinematics import Vehicle

    v = Vehicle(road, np.array([x, y], dtype=float), float(psi), 0.0)
    v.LENGTH, v.WIDTH, v.color = float(length), float(width), color
    return v


def render_highway_frames(log: pd.DataFrame, netmap, every: float = 0.1,
                          traffic: pd.DataFrame | None = None) -> list[np.ndarray]:
    """RGB frames (H, W, 3) of ``log`` at ``frame_rows(log, every)`` drawn by highway-env on the road of
    ``netmap`` (``cosim.NetworkMap``), centred on the robot."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import pygame
    from highway_env.road.graphics import RoadGraphics, WorldSurface

    from ..highway_version import check_version
    from .highway_backend import build_road

    check_version("animate --renderer highway-env")
    require(log, ("t", "x", "y", "psi"), "the highway-env renderer")
    if len(log) == 0:
        raise ValueError("the log has no rows: nothing to animate")
    log = log.reset_index(drop=True)
    road, ids, active = build_road(netmap, 0), human_ids(log), intervention(log).to_numpy()
    surface = WorldSurface(SIZE, 0, pygame.Surface(SIZE))
    surface.scaling = SCALING
    frames = []
    for i in frame_rows(log, every):
        row = log.iloc[int(i)]
        road.vehicles = [_vehicle(road, row["x"], row["y"], row["psi"], X1.length, X1.width,
                                  ACTIVE_COLOR if active[i] else ROBOT_COLOR)]
        road.vehicles += [_vehicle(road, row[human_column(h, "x")], row[human_column(h, "y")],
                                   row[human_column(h, "psi")], X1.length, X1.width, HUMAN_COLOR) for h in ids]
        if traffic is not None:
            cars = snapshot(traffic, float(row["t"]), TRAFFIC_MAX_AGE)
            road.vehicles += [_vehicle(road, *c, TRAFFIC_COLOR)
                              for c in cars[["x", "y", "psi", "length", "width"]].to_numpy(float)]
        surface.move_display_window_to(np.array([row["x"], row["y"]], dtype=float))
        RoadGraphics.display(road, surface)
        RoadGraphics.display_traffic(road, surface, offscreen=True)
        frames.append(np.flipud(pygame.surfarray.array3d(surface).transpose(1, 0, 2)).copy())
    return frames
