"""Preparing a run before SUMO starts: everything that can be checked (network, demand, lanes, start poses and
their overlap, routes, behaviour parameters against the road, value function, controller, the humans' top
speeds) is checked here, with errors naming the scenario file and key, and the run's objects are built
(``RunSetup``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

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

    @property
    def road(self):
        return self.netmap.road


def fixed_reference(scenario: Scenario, netmap: NetworkMap, start_pose, t0: float = 0.0):
    """Lane-change reference from the robot's start to its goal lane (``NominalTrajectory.lane_change``)."""
    from ..control.trajectory import NominalTrajectory

    rc, road = scenario.robot, netmap.road
    x0, y0, heading = start_pose
    speed = rc.reference_speed or rc.speed
    start = max(road.weave_start_x + rc.lane_change_start - x0, 0.0)
    total = max(start + rc.lane_change_length + 40.0, speed * scenario.duration + 100.0)
    return NominalTrajectory.lane_change(speed=speed, width=road.centre_y(rc.goal_lane) - y0,
                                         length=rc.lane_change_length, start=start, total=total,
                                         x0=x0, y0=y0, heading0=heading, t0=t0)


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


START_HEADING_TOLERANCE = 0.01
"""[rad] The robot starts where its lane runs along +x within this: its fixed plan (``fixed_reference``: a lane
change along the start heading) and the interaction planner (road coordinates s = x) both read the road as
straight along +x from there."""


def _poses_and_routes(scenario: Scenario, netmap: NetworkMap):
    src, rc, road = scenario.source, scenario.robot, netmap.road
    robot_pose = netmap.lane_pose(rc.edge, rc.lane, rc.position, f"{src}: robot (robot.edge/lane/position)")
    if abs(robot_pose[2]) > START_HEADING_TOLERANCE:
        raise ValueError(f"{src}: key 'robot.position' = {rc.position:g} m puts the robot where lane "
                         f"{rc.edge}_{rc.lane} heads {robot_pose[2]:+.3f} rad from +x; the plan and the planner need the robot to start "
                         f"on a part of its lane that runs along +x (|heading| <= {START_HEADING_TOLERANCE} rad), "
                         f"e.g. a ramp's straight end")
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
    reference = fixed_reference(scenario, netmap, robot_pose)
    controller.set_reference(reference, retime=planner is None and scenario.robot.retime_plan)
    sc = scenario.sumo
    options = SumoOptions(net_file, route_file, sc.step_length, sc.lateral_resolution, scenario.seed,
                          sc.gui if gui is None else gui)
    return RunSetup(scenario, netmap, options, robot_pose, robot_route, human_poses, human_routes, agents,
                    controller, planner, value_function, reference, traffic_poses, traffic_routes)
