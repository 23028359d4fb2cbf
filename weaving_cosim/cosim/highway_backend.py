"""The highway-env backend (scenario key ``backend = "highway-env"``): the same loop as SUMO's (``loop._Run``:
perceive, plan, control, check, log at the controller rate; the X1 bicycle, controllers, planner and
scripted behaviours unchanged), with highway-env's ``Road`` in place of SUMO for the world.

The road is built from the run's SUMO network (``NetworkMap``: every edge's lane polylines as chains of
highway-env ``StraightLane`` s), so the lane geometry is the SUMO network's.  The robot
and the plugin-driven humans are ``PinnedVehicle`` s whose poses the loop writes each world step; humans with
``behaviour = "sumo"`` become highway-env ``IDMVehicle`` s (IDM longitudinal, MOBIL lane changes).  The log
is the run log of ``weaving_cosim.runlog``; its ``sumo_collision`` column holds highway-env's crash flag of
the robot or a human in the step ending there, ``pose_error`` is 0 (the robot's box is written exactly).
Background traffic from the scenario's demand file (``sumo.demand``) are highway-env IDM/MOBIL cars
(``highway_traffic``), read back like SUMO's traffic (within ``sumo.context_range`` of the robot, ids
``hw<n>``), so the planner, the checks and the traffic file see them as they see SUMO's.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from ..highway_version import check_version
from ..vehicles.params import X1
from .highway_traffic import Background, read_flows, read_vtypes
from .loop import _Run

BACKEND = "highway-env"


class PinnedVehicle(Vehicle):
    """A highway-env vehicle whose pose the loop sets (X1 box); highway-env's crash flag is kept, its
    collision impulse is not applied."""

    LENGTH, WIDTH = X1.length, X1.width
    name = "pinned"

    def step(self, dt: float) -> None:
        self.impact = None
        self.on_state_update()

    def pin(self, x: float, y: float, psi: float, speed: float) -> None:
        self.position = np.array([x, y], dtype=float)
        self.heading, self.speed = float(psi), float(speed)
        self.on_state_update()


def build_road(netmap, seed: int) -> Road:
    """A highway-env road with the lanes of ``netmap``: each edge's lane polylines as chains of
    ``StraightLane`` s, from the edge's junction node through nodes ``<edge>#<k>`` shared by its lanes."""
    network = RoadNetwork()
    for edge, lanes in netmap.lanes.items():
        if edge.startswith(":"):
            continue
        e = netmap.net.getEdge(edge)
        n_vertices = {len(poly) for poly, _ in lanes}
        if len(n_vertices) != 1:
            raise ValueError(f"{netmap.path}: the lanes of edge {edge!r} have different vertex counts "
                             f"{sorted(n_vertices)}: the highway-env backend needs them equal")
        k_last = n_vertices.pop() - 1
        nodes = [e.getFromNode().getID()] + [f"{edge}#{k}" for k in range(1, k_last)] + [e.getToNode().getID()]
        for i, (poly, width) in enumerate(lanes):
            left = LineType.CONTINUOUS_LINE if i == len(lanes) - 1 else LineType.STRIPED
            right = LineType.CONTINUOUS_LINE if i == 0 else LineType.NONE
            for k in range(k_last):
                network.add_lane(nodes[k], nodes[k + 1], StraightLane(poly[k], poly[k + 1], width=width,
                                                                      line_types=(right, left), speed_limit=40.0))
    return Road(network=network, np_random=np.random.default_rng(seed))


class HighwayWorld:
    """The world read back after a highway-env step (``sumo_io.World.read``'s contract)."""

    def __init__(self, road: Road, robot: PinnedVehicle, agents: list, proxies: list, context_range: float,
                 noise_std: float, rng):
        self.road, self.robot, self.agents, self.proxies = road, robot, agents, proxies
        self.context_range, self.noise_std, self.rng = context_range, noise_std, rng
        self.involved = {id(robot)} | {id(p) for p in proxies}

    def read(self, robot, predict_dt: float):
        """({pose_error, sumo_collision}, traffic (n, 6) = x, y, psi, length, width, speed, ids)."""
        collided = self.robot.crashed or any(p.crashed for p in self.proxies)
        for v in [self.robot, *self.proxies]:
            if isinstance(v, PinnedVehicle):
                v.crashed = False
        rows, ids = [], []
        for v in self.road.vehicles:
            if id(v) in self.involved or math.hypot(*(v.position - robot[:2])) > self.context_range:
                continue
            rows.append((v.position[0], v.position[1], v.heading, v.LENGTH, v.WIDTH, v.speed))
            ids.append(v.name)
        for ag, proxy in zip(self.agents, self.proxies):
            if ag.policy is None:
                ag.state = np.array([proxy.position[0], proxy.position[1], proxy.heading, proxy.speed])
            if ag.kf is not None:
                if predict_dt > 0:
                    ag.kf.predict(predict_dt)
                ag.kf.update(ag.state[:2] + self.rng.normal(0.0, self.noise_std, 2))
        return {"pose_error": 0.0, "sumo_collision": bool(collided)}, np.array(rows).reshape(-1, 6), ids


class _HighwayRun(_Run):
    """``loop._Run`` with highway-env's road as the world."""

    def __init__(self, setup, world: HighwayWorld, background: Background | None):
        super().__init__(setup, SimpleNamespace(simulation=SimpleNamespace(getTime=lambda: 0.0)), world)
        self.background, self.max_sumo = background, len(world.road.vehicles)

    def sync(self) -> bool:
        import time

        tick = time.perf_counter()
        self.world.robot.pin(*self.robot[:3], math.hypot(self.robot[3], self.robot[4]))
        for ag, proxy in zip(self.agents, self.world.proxies):
            if ag.policy is not None:
                proxy.pin(*ag.state)
        self.world.road.act()
        self.world.road.step(self.setup.scenario.sumo.step_length)
        if self.background is not None:
            self.background.step(self.setup.scenario.sumo.step_length, world_step=False)
            self.max_sumo = max(self.max_sumo, len(self.world.road.vehicles))
        self.pending, self.traffic, self.traffic_ids = self.world.read(self.robot, self.dt_c)
        (ex, ey), (dx, dy) = self.route_end
        if (self.robot[0] - ex) * dx + (self.robot[1] - ey) * dy > 0.0:
            self.ended = "end_of_road"
        self.timer.add("sumo", tick)
        return self.ended == "duration"


def highway_run(setup) -> _HighwayRun:
    """The run's highway-env road, robot and humans placed at their start poses (``setup.prepare``)."""
    sc = setup.scenario
    check_version(f"{sc.source}: backend = {BACKEND!r}")
    road = build_road(setup.netmap, sc.seed)
    background = None
    if setup.options.route_file is not None:
        try:
            flows = read_flows(setup.options.route_file)
            background = Background(road, setup.netmap, flows, read_vtypes(), sc.seed)
        except ValueError as exc:
            raise ValueError(f"{sc.source}: key 'sumo.demand' = {sc.sumo.demand!r} with backend = {BACKEND!r}: "
                             f"{exc}") from None
        background.warm_up(sc.sumo.warmup, sc.sumo.step_length, [setup.robot_pose[:2]] +
                           [p[:2] for p in setup.human_poses])
    robot = PinnedVehicle(road, np.array(setup.robot_pose[:2]), setup.robot_pose[2], sc.robot.speed)
    road.vehicles.append(robot)
    proxies = []
    for ag in setup.agents:
        x, y, psi, v = ag.state
        if ag.policy is None:
            proxy = IDMVehicle(road, np.array([x, y]), psi, v, target_speed=ag.cfg.speed)
        else:
            proxy = PinnedVehicle(road, np.array([x, y]), psi, v)
        road.vehicles.append(proxy)
        proxies.append(proxy)
    world = HighwayWorld(road, robot, setup.agents, proxies, sc.sumo.context_range, sc.perception.noise_std,
                         np.random.default_rng(sc.seed))
    return _HighwayRun(setup, world, background)
