"""Scripted traffic (scenario ``[[traffic]]``): named SUMO cars of the traffic type ``car`` (``vtypes.add.xml``)
inserted at a given pose, with an optional top speed and one lane change at a given time.

They stay ordinary SUMO vehicles: SUMO's car following drives them; the plugin only asks for the lane change
(``vehicle.changeLane``).  A car with a scripted change has SUMO's own lane changing off and the change does
not respect the gaps of others (lane-change mode 0: bits 8-9 = 0, "do not respect other drivers when
following TraCI requests"), so it cuts in as a careless driver would.  The safety layer sees them only
through the context subscription, as any other traffic (``sumo_io.World.read``).
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET

from .sumo_io import VTYPES_FILE, add_vehicle, place

TRAFFIC_TYPE = "car"
LANE_CHANGE_MODE = 0
LANE_CHANGE_DURATION = 3.0
"""Seconds SUMO keeps the requested lane (the sublane model moves the car at the type's maxSpeedLat)."""


@functools.lru_cache(maxsize=1)
def traffic_size() -> tuple[float, float]:
    """(length, width) [m] of the ``car`` type in ``vtypes.add.xml``."""
    for vt in ET.parse(VTYPES_FILE).getroot().iter("vType"):
        if vt.get("id") == TRAFFIC_TYPE:
            return float(vt.get("length")), float(vt.get("width"))
    raise ValueError(f"{VTYPES_FILE}: no vType {TRAFFIC_TYPE!r}")


def insert_traffic(conn, setup) -> None:
    """Add and place the scripted cars (after the robot and the humans, before the first step)."""
    for cfg, pose, route in zip(setup.scenario.traffic, setup.traffic_poses, setup.traffic_routes):
        add_vehicle(conn, cfg.id, route, TRAFFIC_TYPE, cfg.speed)
        place(conn, cfg.id, pose, traffic_size()[0], cfg.speed, plugin=False, hint=(cfg.edge, cfg.lane))
        if cfg.max_speed > 0:
            conn.vehicle.setMaxSpeed(cfg.id, cfg.max_speed)
        if cfg.lane_change_to >= 0:
            conn.vehicle.setLaneChangeMode(cfg.id, LANE_CHANGE_MODE)


class LaneChanges:
    """The scripted lane changes not yet asked for; ``act(conn, t)`` asks SUMO for those due at ``t`` [s]."""

    def __init__(self, traffic):
        self.pending = sorted((c for c in traffic if c.lane_change_to >= 0), key=lambda c: c.lane_change_time)

    def act(self, conn, t: float) -> None:
        while self.pending and self.pending[0].lane_change_time <= t + 1e-9:
            cfg = self.pending.pop(0)
            if cfg.id in conn.vehicle.getIDList():
                conn.vehicle.changeLane(cfg.id, cfg.lane_change_to, LANE_CHANGE_DURATION)
