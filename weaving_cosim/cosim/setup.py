"""Preparing a run before SUMO starts: everything that can be checked (network, demand, lanes, start poses and
their overlap, routes, behaviour parameters against the road, value function, controller, the humans' top
speeds) is checked here, with errors naming the scenario file and key, and the run's objects are built
(``RunSetup``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..geometry import wrap_angle
from ..scenario import Scenario
from ..vehicles.params import X1
from .network import available_networks, build_network
from .perception import PositionKalmanFilter
from .road import NetworkMap, load_network_map
from .sumo_io import SumoOptions, demand_file


@dataclass
class Agent:
    """A human car in the run: config, behaviour policy capped at its top speed (``humans.TopSpeed``; None:
    SUMO drives it), state, filter."""

    cfg: object
    policy: object
    state: np.ndarray
    memory: dict
    kf: PositionKalmanFilter | None = None
    length: float = X1.length
    width: float = X1.width


@dataclass
class RunSetup:
    """The checked inputs and built objects of one run."""

    scenario: Scenario
    netmap: NetworkMap
    options: SumoOptions
    robot_pose: tuple[float, float, float]
    robot_route: list[str]
    human_poses: list[tuple[float, float, float]]
    human_routes: list[list[str]]
    agents: list[Agent]
    controller: object
    planner: object
    value_function: object
    reference: object
    traffic_poses: list[tuple[float, float, float]]
    traffic_routes: list[list[str]]
    plan_from_x: float = -math.inf
    """[m] The interaction planner plans once the robot's x reaches this (``fixed_reference``)."""

    @property
    def road(self):
        return self.netmap.road


def fixed_reference(scenario: Scenario, netmap: NetworkMap, start_pose, t0: float = 0.0):
    """The fixed plan: a lane change (``NominalTrajectory.lane_change``) from the robot's start to its goal lane,
    after an entry along the robot's lane (``entry_path``) where the start is not on a part of the road along
    +x; and the x [m] from which the road runs along +x (the interaction planner plans from there)."""
    from ..control.trajectory import NominalTrajectory

    rc, road = scenario.robot, netmap.road
    speed = rc.reference_speed or rc.speed
    entry = None
    if abs(start_pose[2]) > STRAIGHT_HEADING_TOLERANCE:
        vertices, radii = entry_path(netmap, rc.edge, rc.lane, rc.position, X1.width,
                                     f"{scenario.source}: key 'robot.position' = {rc.position:g} m")
        entry = NominalTrajectory.rounded_polyline(vertices, radii, speed, t0=t0)
        x0, y0 = float(entry.x[-1]), float(entry.y[-1])
        heading, run = float(entry.heading[-1]), float(entry.s[-1])
    else:
        (x0, y0, heading), run = start_pose, 0.0
    start = max(road.weave_start_x + rc.lane_change_start - x0, 0.0)
    total = max(start + rc.lane_change_length + 40.0, speed * scenario.duration + 100.0 - run)
    change = NominalTrajectory.lane_change(speed=speed, width=road.centre_y(rc.goal_lane) - y0,
                                           length=rc.lane_change_length, start=start, total=total,
                                           x0=x0, y0=y0, heading0=heading, t0=t0 + run / speed)
    return (change if entry is None else entry.then(change)), (-math.inf if entry is None else x0)


STRAIGHT_HEADING_TOLERANCE = 0.01
"""[rad] A lane runs along +x where its heading is within this.  The lane change of the fixed plan and the
interaction planner's road coordinates (s = x) need the road along +x; a robot that starts elsewhere first
follows its lane there (``entry_path``)."""
ENTRY_LANE_MARGIN = 0.2
"""[m] Clearance to the lane border that the entry's arcs keep (``entry_path``)."""


def entry_path(netmap: NetworkMap, edge: str, lane: int, pos: float, width: float, where: str):
    """(vertices (k + 1, 2), radii (k - 1,)) of the robot's entry along its lane (``NetworkMap.lane_ahead``)
    from ``pos`` [m] to where the lane runs along +x, for ``NominalTrajectory.rounded_polyline``.  Each corner
    of the lane's polyline is an arc of the largest radius whose mid-point stays within half the lane width
    less half the car's ``width`` [m] and ``ENTRY_LANE_MARGIN`` of the corner, R (1 / cos(theta / 2) - 1) <=
    that offset (theta the turn), its tangents capped by the segments (half of a segment between two
    corners); the last vertex is the last arc's end on the part along +x."""
    pts = netmap.lane_ahead(edge, lane, pos)
    seg = np.diff(pts, axis=0)
    head = np.arctan2(seg[:, 1], seg[:, 0])
    along = np.flatnonzero(np.abs(head) <= STRAIGHT_HEADING_TOLERANCE)
    if along.size == 0:
        raise ValueError(f"{where}: lane {edge}_{lane} never runs along +x (|heading| <= "
                         f"{STRAIGHT_HEADING_TOLERANCE} rad) ahead of the robot: the fixed plan and the planner need "
                         f"a road along +x")
    j = int(along[0])
    lane_width = netmap.lanes[edge][lane][1]
    offset = max(0.5 * (lane_width - width) - ENTRY_LANE_MARGIN, 0.05)
    seg_len = np.hypot(seg[: j + 1, 0], seg[: j + 1, 1])
    turn = wrap_angle(np.diff(head[: j + 1]))
    half = np.abs(turn) / 2
    radius = offset / np.maximum(1.0 / np.cos(half) - 1.0, 1e-12)
    room_in = seg_len[:j] * np.where(np.arange(j) == 0, 1.0, 0.5)
    room_out = seg_len[1 : j + 1] * np.where(np.arange(j) == j - 1, 1.0, 0.5)
    tangent = np.minimum(radius * np.tan(half), np.minimum(room_in, room_out))
    radius = np.where(half > 1e-12, tangent / np.maximum(np.tan(half), 1e-12), 1.0)  # no turn: no arc
    end = pts[j] + tangent[-1] * seg[j] / seg_len[j]
    return np.vstack([pts[: j + 1], end]), radius


def _network(scenario: Scenario):
    src, sc = scenario.source, scenario.sumo
    if sc.network not in available_networks():
        raise ValueError(f"{src}: key 'sumo.network' must be one of {', '.join(map(repr, available_networks()))}, "
                         f"got {sc.network!r}")
    net_file = build_network(sc.network)
    try:
        route_file = demand_file(sc.network, sc.demand)
    except ValueError as exc:
        raise ValueError(f"{src}: key 'sumo.demand': {exc}") from None
    return net_file, load_network_map(net_file), route_file


def _poses_and_routes(scenario: Scenario, netmap: NetworkMap):
    src, rc, road = scenario.source, scenario.robot, netmap.road
    robot_pose = netmap.lane_pose(rc.edge, rc.lane, rc.position, f"{src}: robot (robot.edge/lane/position)")
    if not 0 <= rc.goal_lane < road.n_lanes:
        raise ValueError(f"{src}: key 'robot.goal_lane' must be a lane index on edge {road.edge!r} "
                         f"(0..{road.n_lanes - 1}), got {rc.goal_lane}")
    return robot_pose, netmap.default_route(rc.edge, rc.lane), *_starts(scenario.humans, "humans", src, netmap)


def _starts(items, key: str, src: str, netmap: NetworkMap):
    """(poses, routes) of the humans or scripted traffic ``items`` (scenario key ``key``), checked."""
    poses, routes = [], []
    for i, h in enumerate(items):
        where = f"{src}: {key}.{i} ({h.id})"
        poses.append(netmap.lane_pose(h.edge, h.lane, h.position, where))
        if getattr(h, "behaviour", "sumo") != "sumo" and abs(poses[-1][2]) > STRAIGHT_HEADING_TOLERANCE:
            raise ValueError(f"{where}: key '{key}.{i}.position' = {h.position:g} m puts the {h.behaviour} human "
                             f"where lane {h.edge}_{h.lane} heads {poses[-1][2]:+.3f} rad from +x; a plugin-driven "
                             f"human steers to lane centres in road coordinates and must start where its lane runs "
                             f"along +x (|heading| <= {STRAIGHT_HEADING_TOLERANCE} rad; behaviour 'sumo' may start "
                             f"anywhere)")
        route = list(h.route) or netmap.default_route(h.edge, h.lane)
        if route[0] != h.edge:
            raise ValueError(f"{where}: key '{key}.{i}.route' must start at its edge {h.edge!r}, got {route}")
        netmap.check_route(route, where)
        routes.append(route)
    return poses, routes


def check_start_overlap(scenario: Scenario, robot_pose, human_poses, traffic_poses=()) -> None:
    """ValueError naming both vehicles when two start boxes (X1 size, scripted traffic the ``car`` type's
    ``traffic_size``) overlap."""
    from .collision import signed_distances
    from .scripted import traffic_size

    names = (["robot"] + [f"humans.{i} ({h.id})" for i, h in enumerate(scenario.humans)]
             + [f"traffic.{i} ({c.id})" for i, c in enumerate(scenario.traffic)])
    poses = [robot_pose] + list(human_poses) + list(traffic_poses)
    sizes = [(X1.length, X1.width)] * (1 + len(human_poses)) + [traffic_size()] * len(traffic_poses)
    for i in range(len(poses)):
        for j in range(i + 1, len(poses)):
            other = np.array([[*poses[j], *sizes[j]]])
            d = float(signed_distances(poses[i], *sizes[i], other)[0])
            if d < 0:
                raise ValueError(f"{scenario.source}: the start poses of {names[i]} and {names[j]} overlap "
                                 f"(boxes {-d:.2f} m into each other): move one of them")


def value_speed_top(value_function) -> float | None:
    """Top [m/s] of the value function's v_H axis: its grid's, a banded one's top band's; None without a grid
    (none, or the analytic stand-in, whose formula is defined at any speed)."""
    from ..reachability.banded import BandedValueFunction, TrackedBands
    from ..reachability.bands import VH_AXIS
    from ..reachability.value_function import ValueFunction

    if isinstance(value_function, TrackedBands):
        value_function = value_function.banded
    if isinstance(value_function, BandedValueFunction):
        return value_function.speed_range[1]
    if isinstance(value_function, ValueFunction) and value_function.grid.ndim > VH_AXIS:
        return float(value_function.grid.hi[VH_AXIS])
    return None


def human_max_speed(scenario: Scenario, i: int, value_function) -> float:
    """The top speed [m/s] of ``humans.i`` (``humans.TopSpeed``): key ``humans.i.max_speed``, or (0) the top
    of the value function's v_H axis (``value_speed_top``), or ``bands.TOP_SPEED`` without one.  ValueError
    naming the key when the start speed lies above it; one warning when an explicit one lies above V's axis."""
    from ..reachability.bands import TOP_SPEED

    h = scenario.humans[i]
    where, top = f"{scenario.source}: humans.{i} ({h.id})", value_speed_top(value_function)
    if h.max_speed > 0:
        if top is not None and h.max_speed > top:
            warnings.warn(f"{where}: key 'humans.{i}.max_speed' = {h.max_speed:g} m/s lies above the value "
                          f"function's v_H axis (up to {top:g} m/s): above {top:g} m/s this human's pairs are "
                          "clamped, then unverified (reachability.off_grid)", stacklevel=2)
        return h.max_speed
    if top is None:
        max_speed, why = TOP_SPEED, "the top speed band's top (no grid value function)"
    else:
        max_speed, why = top, "the top of the value function's v_H axis"
    if h.speed > max_speed:
        raise ValueError(f"{where}: key 'humans.{i}.speed' = {h.speed:g} m/s lies above the human's top speed "
                         f"{max_speed:g} m/s (key 'humans.{i}.max_speed' unset: {why}); lower the speed, or set "
                         f"'humans.{i}.max_speed' (above the v_H axis its pairs are clamped, then unverified)")
    return max_speed


def _agents(scenario: Scenario, road, human_poses, worst_case, value_function) -> list[Agent]:
    from .humans import TopSpeed, make_behaviour

    agents = []
    for i, (h, pose) in enumerate(zip(scenario.humans, human_poses)):
        state = np.array([pose[0], pose[1], pose[2], h.speed])
        kf = (PositionKalmanFilter(state, scenario.perception.noise_std, scenario.perception.process_noise)
              if scenario.perception.noise_std > 0 else None)
        policy = make_behaviour(h, road, road.lane_at(pose[1]), worst_case, f"{scenario.source}: humans.{i}")
        if policy is not None:
            policy = TopSpeed(policy, human_max_speed(scenario, i, value_function), scenario.robot.control_dt)
        agents.append(Agent(h, policy, state, {}, kf))
    return agents


def prepare(scenario: Scenario, controller=None, planner=None, value_function=None, gui: bool | None = None) -> RunSetup:
    """Check the scenario against the network and build the run's objects (overrides: see ``run_scenario``)."""
    from .components import make_controller, make_planner, make_value_function, worst_case_policy

    if not isinstance(scenario, Scenario):
        raise ValueError(f"run_scenario: scenario must be a Scenario, got {type(scenario).__name__}")
    net_file, netmap, route_file = _network(scenario)
    robot_pose, robot_route, human_poses, human_routes = _poses_and_routes(scenario, netmap)
    traffic_poses, traffic_routes = _starts(scenario.traffic, "traffic", scenario.source, netmap)
    check_start_overlap(scenario, robot_pose, human_poses, traffic_poses)
    if value_function is None:
        value_function = make_value_function(scenario)
    if controller is None:
        controller = make_controller(scenario, value_function)
    if planner is None and scenario.robot.planner == "interaction":
        planner = make_planner(scenario, netmap.road)
    worst_case = worst_case_policy(value_function) if value_function is not None else None
    agents = _agents(scenario, netmap.road, human_poses, worst_case, value_function)
    reference, plan_from_x = fixed_reference(scenario, netmap, robot_pose)
    controller.set_reference(reference, retime=planner is None and scenario.robot.retime_plan)
    sc = scenario.sumo
    options = SumoOptions(net_file, route_file, sc.step_length, sc.lateral_resolution, scenario.seed,
                          sc.gui if gui is None else gui)
    return RunSetup(scenario, netmap, options, robot_pose, robot_route, human_poses, human_routes, agents,
                    controller, planner, value_function, reference, traffic_poses, traffic_routes, plan_from_x)
