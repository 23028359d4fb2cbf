"""Background traffic of the highway-env backend from the scenario's demand file: highway-env IDM/MOBIL
vehicles entering as the file's flows do in SUMO.

A flow ``period="exp(lambda)"`` on a route (``sumo_scenarios/demand/*.rou.xml``) is a Poisson stream of
lambda vehicles per second entering at the start of the route's first edge (``departPos="base"``), on one of
its lanes drawn uniformly (SUMO's ``departLane="best"``), at the desired speed (``departSpeed="desired"``:
the edge's speed limit times the vType's ``speedFactor`` draw, at most its ``maxSpeed``), when the lane's
start is clear by ``INSERT_GAP`` plus one second of travel (else it waits, as SUMO's insertion does).  Box
size and speeds are the vType's (``sumo_scenarios/vtypes.add.xml``).  All draws come from one generator
seeded with the scenario seed.  highway-env's MOBIL makes no strategic lane changes, so a car follows its
route's origin, not its destination: at a fork it continues on the road its lane leads to
(``RoadNetwork.next_lane``); a car is removed at the end of a lane that leads nowhere.

Warm-up (``sumo.warmup`` seconds on SUMO, simulated there): each flow's arrivals of the last ``warmup``
seconds are placed where free flow would have taken them (a car that entered ``age`` s ago at speed v lies
v * age along its lanes; dropped past the network's end; queued ``INSERT_GAP`` plus a car length behind a
car it would overlap, the farthest placed first), which gives the flows' free-flow density q / v; then
``SETTLE`` seconds of IDM/MOBIL interaction run (simulating the whole warm-up at 10 Hz costs ~70 ms a step
with 40 cars), and the traffic near the start poses of the robot and the humans is removed
(``sumo_io.START_CLEARANCE``), as on SUMO.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from .sumo_io import START_CLEARANCE, VTYPES_FILE

INSERT_GAP = 8.0
"""Free length [m] ahead of a lane's start, besides one second at the car's speed, needed to insert."""
SETTLE = 5.0
"""Seconds of IDM/MOBIL interaction after the free-flow placement of the warm-up."""
_EXP = re.compile(r"exp\(\s*([0-9.eE+-]+)\s*\)")
_NORMC = re.compile(r"normc\(\s*([^,]+),([^,]+),([^,]+),([^)]+)\)")


@dataclass(frozen=True)
class VType:
    """A SUMO vehicle type's box [m], top speed [m/s] and speed factor (mean, std, lo, hi)."""

    length: float
    width: float
    max_speed: float
    speed_factor: tuple[float, float, float, float]


@dataclass(frozen=True)
class Flow:
    """A Poisson flow: route (edge ids), rate [veh/s], vehicle type."""

    id: str
    route: tuple[str, ...]
    rate: float
    vtype: str


def read_vtypes(path: Path = VTYPES_FILE) -> dict[str, VType]:
    """The vTypes of ``path``: length, width, maxSpeed and speedFactor (a number or ``normc(m, s, lo, hi)``)."""
    out = {}
    for el in ET.parse(path).getroot().iter("vType"):
        sf = el.get("speedFactor", "1.0")
        m = _NORMC.fullmatch(sf.replace(" ", ""))
        factor = tuple(float(v) for v in m.groups()) if m else (float(sf), 0.0, float(sf), float(sf))
        out[el.get("id")] = VType(float(el.get("length", 5.0)), float(el.get("width", 1.8)),
                                  float(el.get("maxSpeed", 55.55)), factor)
    return out


def read_flows(path: Path) -> list[Flow]:
    """The flows of a demand file; ValueError naming the file and flow for what the backend cannot run."""
    root = ET.parse(path).getroot()
    routes = {r.get("id"): tuple(r.get("edges").split()) for r in root.iter("route")}
    flows = []
    for f in root.iter("flow"):
        fid, period = f.get("id"), f.get("period", "")
        m = _EXP.fullmatch(period.strip())
        if m is None:
            raise ValueError(f"{path}: flow {fid!r}: the highway-env backend runs Poisson flows "
                             f"(period=\"exp(rate)\"), got period={period!r}")
        if f.get("route") not in routes:
            raise ValueError(f"{path}: flow {fid!r} names route {f.get('route')!r}, not defined in the file")
        flows.append(Flow(fid, routes[f.get("route")], float(m.group(1)), f.get("type", "car")))
    return flows


class TrafficCar(IDMVehicle):
    """A highway-env IDM/MOBIL car with a SUMO vType's box and a stable id (``name``)."""

    def __init__(self, road, position, heading: float, speed: float, target_speed: float, vtype: VType,
                 name: str, lane_index):
        super().__init__(road, position, heading, speed, target_lane_index=lane_index, target_speed=target_speed)
        self.LENGTH, self.WIDTH, self.MAX_SPEED, self.name = vtype.length, vtype.width, vtype.max_speed, name
        self.lane_index = lane_index
        self.lane = road.network.get_lane(lane_index)


class Background:
    """The flows of one run on a highway-env road: ``step(dt)`` inserts the arrivals due and removes the
    cars at the end of their lanes (module docstring)."""

    def __init__(self, road, netmap, flows: list[Flow], vtypes: dict[str, VType], seed: int):
        self.road, self.netmap, self.flows, self.vtypes = road, netmap, flows, vtypes
        self.rng = np.random.default_rng([seed, 17])
        self.t, self.count = 0.0, 0
        self.next_arrival = [self.rng.exponential(1.0 / f.rate) if f.rate > 0 else math.inf for f in flows]
        for f in flows:
            if f.vtype not in vtypes:
                raise ValueError(f"flow {f.id!r} names vType {f.vtype!r}, not in {VTYPES_FILE}")
            if f.route[0] not in netmap.lanes:
                raise ValueError(f"flow {f.id!r} starts on edge {f.route[0]!r}, not in {netmap.path}")

    def _entry(self, edge: str, lane: int):
        e = self.netmap.net.getEdge(edge)
        k_last = len(self.netmap.lanes[edge][lane][0]) - 1
        to = f"{edge}#1" if k_last > 1 else e.getToNode().getID()
        return (e.getFromNode().getID(), to, lane), float(e.getSpeed())

    def _clear(self, lane_index, need: float) -> bool:
        for v in self.road.vehicles:
            if v.lane_index == lane_index and v.lane.local_coordinates(v.position)[0] < need:
                return False
        return True

    def _draw(self, flow: Flow):
        """(entry lane index, speed) of a new car of ``flow``."""
        vt = self.vtypes[flow.vtype]
        lane_index, limit = self._entry(flow.route[0], int(self.rng.integers(len(self.netmap.lanes[flow.route[0]]))))
        mean, std, lo, hi = vt.speed_factor
        return lane_index, min(limit * float(np.clip(self.rng.normal(mean, std), lo, hi)), vt.max_speed)

    def _add(self, flow: Flow, lane_index, s: float, speed: float) -> None:
        lane = self.road.network.get_lane(lane_index)
        car = TrafficCar(self.road, lane.position(s, 0.0), lane.heading_at(s), speed, speed, self.vtypes[flow.vtype],
                         f"hw{self.count}", lane_index)
        self.road.vehicles.append(car)
        self.count += 1

    def _insert(self, flow: Flow) -> bool:
        lane_index, speed = self._draw(flow)
        length = self.vtypes[flow.vtype].length
        if not self._clear(lane_index, INSERT_GAP + speed + length):
            return False
        self._add(flow, lane_index, 0.5 * length, speed)
        return True

    def _along(self, lane_index, s: float):
        """(lane index, s on it) ``s`` [m] along the lanes from the start of ``lane_index`` (None past the end)."""
        network = self.road.network
        while True:
            lane = network.get_lane(lane_index)
            if s <= lane.length:
                return lane_index, s
            nxt = network.next_lane(lane_index, position=lane.position(lane.length, 0.0))
            if nxt == lane_index:
                return None
            lane_index, s = nxt, s - lane.length

    def _prefill(self, duration: float) -> None:
        """Each flow's arrivals of the last ``duration`` s where free flow took them (module docstring)."""
        cands = []
        for f in self.flows:
            age = self.rng.exponential(1.0 / f.rate) if f.rate > 0 else math.inf
            while age < duration:
                lane_index, speed = self._draw(f)
                cands.append((0.5 * self.vtypes[f.vtype].length + speed * age, f, lane_index, speed))
                age += self.rng.exponential(1.0 / f.rate)
        placed: dict = {}
        for dist, f, lane_index, speed in sorted(cands, key=lambda c: -c[0]):  # the farthest first
            where = self._along(lane_index, dist)
            if where is None:
                continue
            gap, others = INSERT_GAP + self.vtypes[f.vtype].length, placed.setdefault(where[0], [])
            s = where[1]
            while any(abs(o - s) < gap for o in others):  # queued behind the car it would overlap
                s = min(o for o in others if abs(o - s) < gap) - gap
            if s >= 0.5 * self.vtypes[f.vtype].length:
                others.append(s)
                self._add(f, where[0], s, speed)

    def _remove_finished(self) -> None:
        graph = self.road.network.graph
        for v in [v for v in self.road.vehicles if isinstance(v, TrafficCar)]:
            _from, to, _ = v.lane_index
            if to not in graph and v.lane.local_coordinates(v.position)[0] > v.lane.length:
                self.road.vehicles.remove(v)

    def arrivals(self) -> None:
        """Insert the cars due by ``t`` (a blocked one waits for the next call)."""
        for i, f in enumerate(self.flows):
            while self.next_arrival[i] <= self.t and self._insert(f):
                self.next_arrival[i] += self.rng.exponential(1.0 / f.rate)

    def step(self, dt: float, world_step: bool = True) -> None:
        """Advance the clock by ``dt``; with ``world_step`` also act and step the road (the warm-up)."""
        self.t += dt
        self.arrivals()
        if world_step:
            self.road.act()
            self.road.step(dt)
        self._remove_finished()

    def warm_up(self, duration: float, dt: float, starts) -> None:
        """The warm-up of the module docstring: ``duration`` [s] of arrivals placed, ``SETTLE`` s stepped at
        ``dt``, then the cars within ``START_CLEARANCE`` of ``starts`` (x, y) removed."""
        self._prefill(duration)
        for _ in range(int(round(SETTLE / dt)) if duration > 0 else 0):
            self.step(dt)
        self.road.vehicles[:] = [v for v in self.road.vehicles if not any(
            math.hypot(v.position[0] - x, v.position[1] - y) < START_CLEARANCE for x, y in starts)]
