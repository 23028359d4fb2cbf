"""The coupling loop: SUMO runs the world at ``sumo.step_length`` (0.1 s); inside each SUMO step the plugin
advances the robot (X1 bicycle, RK4) and the plugin-driven humans (unicycle) at the controller rate
(``robot.control_dt``, 100 Hz), then writes their poses back with ``moveToXY(keepRoute=2)`` + ``setSpeed``
and steps SUMO.  Surrounding traffic is read by a context subscription around the robot and extrapolated at
constant speed and heading between SUMO steps for the per-controller-step collision check.

Per-step log (``RunResult.log``, one row per controller step; SI units, angles in rad CCW from east,
positions are box centres):

- ``t`` [s] since the robot entered, ``sumo_time`` [s] SUMO's clock;
- robot state ``x, y, psi, ux, uy, r`` and applied controls ``delta`` [rad], ``fx`` [N] (after actuator limits);
- reference at ``t``: ``ref_x, ref_y, ref_heading, ref_v``;
- per human ``<id>``: true state ``<id>_x, <id>_y, <id>_psi, <id>_v``, perceived position
  ``<id>_seen_x, <id>_seen_y``, ``<id>_V`` (value function at the true relative state, taken from the controller's
  ``StepInfo.values`` when perception is perfect, as it evaluated the same state; NaN without a value
  function, +inf outside its grid), ``<id>_dist`` (signed box distance [m]);
- the controller's ``info`` (``control.StepInfo``: mode, OSQP status and iterations, solve/linearise
  times, slack, fault counters) as ``ctrl_<field>``; its per-human arrays as ``<id>_ctrl_<field>``
  (``<id>_ctrl_constrained``: the HJI constraint was active for that human; ``<id>_ctrl_values``: V the
  controller saw, through perception); tuples as ``ctrl_<field>_<k>`` (``ctrl_tracking_errors_0..2`` =
  ds, e, dpsi); ``control_time`` [s] wall time of ``step``;
- ``min_dist`` [m] signed box distance to the nearest vehicle (humans and traffic), ``nearest``: its id,
  ``collided``: min_dist < 0 (our check), ``off_road``: a corner of the robot's box off the lanes;
- ``sumo_collision`` (SUMO reported a collision involving the robot or a human in the step that ended at
  this row's time) and ``pose_error`` [m] (robot box centre in SUMO minus the plugin's; NaN on rows between
  SUMO steps), ``n_vehicles`` (vehicles in the context range).

``RunResult.summary`` keys: scenario, controller, ended ("duration" or "robot left the network"),
collided (our check), collision_time [s], collision_speed (robot speed [m/s] at the first collision),
collision_with (vehicle id), sumo_collision (SUMO's own report), min_V (over humans and steps; None
without a value function), min_distance [m], weave_completed / weave_time (the robot's centre came within
0.5 m of the goal lane's centre line inside the weaving section; the first such t), off_road /
off_road_time, max_pose_error [m], sim_time [s], steps, max_vehicles (in the context range),
max_vehicles_sumo (in the whole simulation), wall_time [s] (the stepping loop), wall_time_total [s] (with
SUMO start-up and warm-up), real_time_factor (sim_time / wall_time), and the wall-time breakdown [s]:
time_sumo (stepping SUMO, writing poses, reading subscriptions), time_plan, time_control, time_dynamics
(robot and human sub-steps), time_checks (collision, road, V, log row), time_perception (human states,
Kalman filter).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from ..atomic import atomic_write_json, atomic_write_parquet
from ..control.trajectory import I_HEADING, I_V, I_X, I_Y
from ..reachability.relative_dynamics import relative_state
from ..scenario import Scenario
from ..vehicles.bicycle import clip_input_kernel
from ..vehicles.params import X1
from .collision import off_road, signed_distances
from .dynamics import bicycle_rk4_step, unicycle_rk4_step
from .humans import clip_human, make_behaviour
from .network import available_networks, build_network
from .perception import PositionKalmanFilter
from .road import NetworkMap, WeavingRoad, load_network_map
from .sumo_io import (SumoOptions, close_sumo, demand_file, from_sumo_pose, start_sumo, to_sumo_pose)

ROBOT_ID = "robot"
PLUGIN_SPEED_MODE = 32
"""setSpeedMode for plugin-driven vehicles (SUMO does not limit the speeds we set)."""
MIN_SPEED = 0.1
"""The bicycle model needs Ux > 0: a robot braked to a stop is held at this speed [m/s]."""
START_CLEARANCE = 12.0
"""Traffic within this distance [m] of a start pose is removed before the robot and humans enter."""


@dataclass
class RunResult:
    """Outcome of one run: per-controller-step ``log`` and flat ``summary`` (see the module docstring)."""

    log: pd.DataFrame
    summary: dict
    scenario: Scenario
    road: WeavingRoad
    """The weaving section of the run's network (lane geometry for analysis and figures)."""


@dataclass
class _Agent:
    """A human car in the run: config, behaviour policy (None: SUMO drives it), state, filter."""

    cfg: object
    policy: object
    state: np.ndarray
    memory: dict
    kf: PositionKalmanFilter | None = None
    length: float = X1.length
    width: float = X1.width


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


@functools.lru_cache(maxsize=None)
def _field_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def info_columns(info, human_ids: list[str]) -> dict:
    """Log columns from a controller's ``info`` (a dataclass such as ``control.StepInfo``, or a dict):
    scalars -> ``ctrl_<name>``; per-human arrays -> ``<id>_ctrl_<name>``; short tuples -> ``ctrl_<name>_<k>``."""
    if info is None:
        return {}
    items = info.items() if isinstance(info, dict) else ((name, getattr(info, name)) for name in _field_names(type(info)))
    out = {}
    for key, val in items:
        if isinstance(val, (bool, int, float, str, np.generic)):
            out[f"ctrl_{key}"] = val.item() if isinstance(val, np.generic) else val
        elif isinstance(val, np.ndarray) and val.ndim == 1 and val.size == len(human_ids):
            for hid, v in zip(human_ids, val.tolist()):
                out[f"{hid}_ctrl_{key}"] = v
        elif isinstance(val, tuple) and len(val) <= 8 and all(isinstance(v, (int, float)) for v in val):
            for k, v in enumerate(val):
                out[f"ctrl_{key}_{k}"] = float(v)
    return out


def write_outputs(result: RunResult, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``log.parquet`` and ``summary.json`` into ``out_dir`` (``weaving_cosim.atomic``)."""
    out = Path(out_dir)
    return (atomic_write_parquet(out / "log.parquet", result.log),
            atomic_write_json(out / "summary.json", result.summary, indent=2))


def _place(conn, vid: str, pose, length: float, speed: float, plugin: bool, keep_modes: bool = False,
           hint: tuple[str, int] = ("", -1)) -> None:
    """Write a box-centre pose into SUMO (the only place poses go to SUMO).  Plugin-driven vehicles use
    moveToXY(keepRoute=2) + setSpeed with speed mode 32 and lane-change mode 0; a SUMO-driven vehicle is
    only placed (keepRoute=1, on its route)."""
    xf, yf, angle = to_sumo_pose(float(pose[0]), float(pose[1]), float(pose[2]), length)
    conn.vehicle.moveToXY(vid, hint[0], hint[1], xf, yf, angle, 2 if plugin else 1)
    if plugin:
        if not keep_modes:
            conn.vehicle.setSpeedMode(vid, PLUGIN_SPEED_MODE)
            conn.vehicle.setLaneChangeMode(vid, 0)
        conn.vehicle.setSpeed(vid, float(speed))


class _World:
    """What the plugin reads back from SUMO after a step, through subscriptions: the robot's pose (to
    check the coupling), SUMO's collisions, the traffic in the context range and the SUMO-driven humans;
    noisy position measurements of every human go to its Kalman filter."""

    def __init__(self, conn, agents: list[_Agent], context_range: float, noise_std: float, rng):
        import traci.constants as tc

        self.conn, self.agents, self.noise_std, self.rng = conn, agents, noise_std, rng
        self.k_pos, self.k_angle, self.k_speed = tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED
        variables = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED]
        conn.vehicle.subscribe(ROBOT_ID, variables)
        conn.vehicle.subscribeContext(ROBOT_ID, tc.CMD_GET_VEHICLE_VARIABLE, context_range, variables)
        for ag in agents:
            if ag.policy is None:
                conn.vehicle.subscribe(ag.cfg.id, variables)
        self.involved = {ROBOT_ID} | {a.cfg.id for a in agents}
        self.sizes: dict[str, tuple[float, float]] = {}

    def _centre(self, res, length: float):
        return from_sumo_pose(*res[self.k_pos], res[self.k_angle], length)

    def read(self, robot: np.ndarray, predict_dt: float):
        """({pose_error, sumo_collision}, traffic (n, 6) = box centre x, y, psi, length, width, speed, ids),
        or None when the robot is no longer in SUMO.  ``predict_dt``: Kalman prediction before the update
        (0 at the start)."""
        conn = self.conn
        res = conn.vehicle.getSubscriptionResults(ROBOT_ID)
        if not res:
            return None
        cx, cy, _ = self._centre(res, X1.length)
        collided = any({c.collider, c.victim} & self.involved for c in conn.simulation.getCollisions())
        status = {"pose_error": math.hypot(cx - robot[0], cy - robot[1]), "sumo_collision": collided}
        rows, ids = [], []
        for vid, res in (conn.vehicle.getContextSubscriptionResults(ROBOT_ID) or {}).items():
            if vid in self.involved:
                continue
            if vid not in self.sizes:
                self.sizes[vid] = (conn.vehicle.getLength(vid), conn.vehicle.getWidth(vid))
            length, width = self.sizes[vid]
            rows.append((*self._centre(res, length), length, width, res[self.k_speed]))
            ids.append(vid)
        for ag in self.agents:
            if ag.policy is None:
                res = conn.vehicle.getSubscriptionResults(ag.cfg.id)
                if res:  # else it has arrived: keep its last state
                    ag.state = np.array([*self._centre(res, ag.length), res[self.k_speed]])
            if ag.kf is not None:
                if predict_dt > 0:
                    ag.kf.predict(predict_dt)
                ag.kf.update(ag.state[:2] + self.rng.normal(0.0, self.noise_std, 2))
        return status, np.array(rows).reshape(-1, 6), ids


class _Timer:
    def __init__(self):
        self.totals: dict[str, float] = {}

    def add(self, key: str, t0: float) -> float:
        now = time.perf_counter()
        self.totals[key] = self.totals.get(key, 0.0) + now - t0
        return now


def run_scenario(scenario: Scenario, out_dir=None, progress: bool = False, *, controller=None,
                 planner=None, value_function=None, gui: bool | None = None) -> RunResult:
    """Run one co-simulation.  Everything that can be checked (network, lanes, start poses, routes,
    demand, value function, controller) is checked before SUMO starts; SUMO is closed in ``finally``.

    ``controller``/``planner``/``value_function`` override the objects the scenario names (tests, sweeps);
    ``gui`` overrides ``sumo.gui``.  A planner (``planning.InteractionPlanner`` API: ``observe``, ``due``,
    ``plan(t, robot, humans, road, human_ids) -> NominalTrajectory``) observes at every SUMO step and
    replaces the controller's reference whenever it is due; without one the fixed lane change is used.
    """
    from .components import make_controller, make_planner, make_value_function, worst_case_policy

    if not isinstance(scenario, Scenario):
        raise ValueError(f"run_scenario: scenario must be a Scenario, got {type(scenario).__name__}")
    src, rc, sc = scenario.source, scenario.robot, scenario.sumo
    if sc.network not in available_networks():
        raise ValueError(f"{src}: key 'sumo.network' must be one of {', '.join(map(repr, available_networks()))}, "
                         f"got {sc.network!r}")
    net_file = build_network(sc.network)
    netmap = load_network_map(net_file)
    road = netmap.road
    try:
        route_file = demand_file(sc.network, sc.demand)
    except ValueError as exc:
        raise ValueError(f"{src}: key 'sumo.demand': {exc}") from None
    robot_pose = netmap.lane_pose(rc.edge, rc.lane, rc.position, f"{src}: robot (robot.edge/lane/position)")
    if not 0 <= rc.goal_lane < road.n_lanes:
        raise ValueError(f"{src}: key 'robot.goal_lane' must be a lane index on edge {road.edge!r} "
                         f"(0..{road.n_lanes - 1}), got {rc.goal_lane}")
    robot_route = netmap.default_route(rc.edge, rc.lane)
    human_poses, human_routes = [], []
    for i, h in enumerate(scenario.humans):
        where = f"{src}: humans.{i} ({h.id})"
        human_poses.append(netmap.lane_pose(h.edge, h.lane, h.position, where))
        route = list(h.route) or netmap.default_route(h.edge, h.lane)
        if route[0] != h.edge:
            raise ValueError(f"{where}: key 'humans.{i}.route' must start at its edge {h.edge!r}, got {route}")
        netmap.check_route(route, where)
        human_routes.append(route)
    if value_function is None:
        value_function = make_value_function(scenario)
    if controller is None:
        controller = make_controller(scenario, value_function)
    if planner is None and rc.planner == "interaction":
        planner = make_planner(scenario, road)
    worst_case = worst_case_policy(value_function) if value_function is not None else None
    rng = np.random.default_rng(scenario.seed)

    robot = np.array([robot_pose[0], robot_pose[1], robot_pose[2], rc.speed, 0.0, 0.0])
    agents = []
    for h, pose in zip(scenario.humans, human_poses):
        own_lane = road.lane_at(pose[1])
        state = np.array([pose[0], pose[1], pose[2], h.speed])
        kf = (PositionKalmanFilter(state, scenario.perception.noise_std, scenario.perception.process_noise)
              if scenario.perception.noise_std > 0 else None)
        agents.append(_Agent(h, make_behaviour(h, own_lane, worst_case), state, {}, kf))
    reference = fixed_reference(scenario, netmap, robot_pose)
    controller.set_reference(reference)

    options = SumoOptions(net_file, route_file, sc.step_length, sc.lateral_resolution, scenario.seed,
                          sc.gui if gui is None else gui)
    p_packed = X1.packed()
    dt_c, n_sub = rc.control_dt, scenario.substeps
    n_steps = int(round(scenario.duration / sc.step_length))
    rows: list[dict] = []
    timer = _Timer()
    ended = "duration"
    conn = None
    wall0 = time.perf_counter()
    try:
        conn = start_sumo(options)
        if sc.warmup > 0:
            conn.simulation.step(conn.simulation.getTime() + sc.warmup)
        starts = [robot_pose[:2]] + [p[:2] for p in human_poses]
        for vid in conn.vehicle.getIDList():
            x, y = conn.vehicle.getPosition(vid)
            if min(math.hypot(x - sx, y - sy) for sx, sy in starts) < START_CLEARANCE:
                conn.vehicle.remove(vid)
        conn.route.add("robot_route", robot_route)
        conn.vehicle.add(ROBOT_ID, "robot_route", typeID="robot", depart="now", departSpeed=f"{rc.speed:g}")
        _place(conn, ROBOT_ID, robot[:3], X1.length, rc.speed, plugin=True, hint=(rc.edge, rc.lane))
        for i, ag in enumerate(agents):
            conn.route.add(f"{ag.cfg.id}_route", human_routes[i])
            conn.vehicle.add(ag.cfg.id, f"{ag.cfg.id}_route", typeID="human", depart="now",
                             departSpeed=f"{ag.cfg.speed:g}")
            _place(conn, ag.cfg.id, ag.state[:3], ag.length, ag.cfg.speed, plugin=ag.policy is not None,
                   hint=(ag.cfg.edge, ag.cfg.lane))
        conn.simulationStep()
        present = set(conn.vehicle.getIDList())
        missing = [v for v in [ROBOT_ID] + [a.cfg.id for a in agents] if v not in present]
        if missing:
            raise ValueError(f"{src}: SUMO could not insert {missing} at the start poses")
        t_origin = conn.simulation.getTime()
        agent_ids = [a.cfg.id for a in agents]
        world = _World(conn, agents, sc.context_range, scenario.perception.noise_std, rng)
        pending, traffic, traffic_ids = world.read(robot, 0.0)

        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n_steps, desc=scenario.name, unit="step", leave=False)
        max_sumo = 0
        t_buf, ref_buf = np.empty(1), np.empty((1, 8))
        t_loop = time.perf_counter()
        for step in range(n_steps):
            t_step = step * sc.step_length
            for k in range(n_sub):
                tick = time.perf_counter()
                t = t_step + k * dt_c
                tau = k * dt_c
                humans_true = []
                for ag in agents:
                    s = ag.state
                    if ag.policy is None and tau > 0:  # SUMO-driven: extrapolate within the step
                        s = s + tau * np.array([s[3] * math.cos(s[2]), s[3] * math.sin(s[2]), 0.0, 0.0])
                    humans_true.append(s)
                seen = []
                for ag, s in zip(agents, humans_true):
                    if ag.kf is None:
                        seen.append(tuple(float(v) for v in s))
                    else:
                        if k > 0:
                            ag.kf.predict(dt_c)
                        seen.append(ag.kf.estimate())
                tick = timer.add("perception", tick)
                if planner is not None and k == 0:  # observe every SUMO step, replan when due (0.3 s)
                    # The planner sees the humans and the background traffic (x, y, psi, v) in range.
                    observed = seen + [(float(c[0]), float(c[1]), float(c[2]), float(c[5])) for c in traffic]
                    observed_ids = list(agent_ids) + list(traffic_ids)
                    if planner.due(t):
                        reference = planner.plan(t, robot.copy(), observed, road, observed_ids)
                        controller.set_reference(reference)
                    else:
                        planner.observe(t, robot.copy(), observed, road, observed_ids)
                tick = timer.add("plan", tick)
                u, info = controller.step(robot.copy(), seen, t)
                control_time = time.perf_counter() - tick
                tick = timer.add("control", tick)
                delta, fx = clip_input_kernel(float(u[0]), float(u[1]), robot[3], p_packed,
                                              X1.delta_max)
                # checks at time t
                others = [np.array([s[0], s[1], s[2], ag.length, ag.width]) for ag, s in zip(agents, humans_true)]
                if len(traffic):
                    trav = traffic[:, :5].copy()
                    trav[:, 0] += tau * traffic[:, 5] * np.cos(traffic[:, 2])
                    trav[:, 1] += tau * traffic[:, 5] * np.sin(traffic[:, 2])
                    others.append(trav)
                dists = signed_distances(robot[:3], X1.length, X1.width,
                                         np.vstack(others) if others else np.empty((0, 5)))
                ids = agent_ids + traffic_ids
                controller_values = getattr(info, "values", None)
                if controller_values is not None and np.shape(controller_values) != (len(agents),):
                    controller_values = None
                row = {"t": t, "sumo_time": t_origin + t, "x": robot[0], "y": robot[1], "psi": robot[2],
                       "ux": robot[3], "uy": robot[4], "r": robot[5], "delta": delta, "fx": fx}
                t_buf[0] = t
                reference.sample_into(t_buf, ref_buf)
                row.update(ref_x=ref_buf[0, I_X], ref_y=ref_buf[0, I_Y], ref_heading=ref_buf[0, I_HEADING],
                           ref_v=ref_buf[0, I_V])
                for j, (ag, s, sn) in enumerate(zip(agents, humans_true, seen)):
                    hid = ag.cfg.id
                    row.update({f"{hid}_x": s[0], f"{hid}_y": s[1], f"{hid}_psi": s[2], f"{hid}_v": s[3],
                                f"{hid}_seen_x": sn[0], f"{hid}_seen_y": sn[1], f"{hid}_dist": dists[j]})
                    if value_function is None:
                        row[f"{hid}_V"] = math.nan
                    elif ag.kf is None and controller_values is not None:  # the controller saw the true state
                        row[f"{hid}_V"] = float(controller_values[j])
                    else:
                        row[f"{hid}_V"] = float(value_function.evaluate(relative_state(robot, s)).value)
                j_min = int(np.argmin(dists)) if len(dists) else -1
                row.update(info_columns(info, agent_ids))
                row.update(control_time=control_time, min_dist=dists[j_min] if j_min >= 0 else math.inf,
                           nearest=ids[j_min] if j_min >= 0 else "", collided=bool(len(dists) and dists[j_min] < 0),
                           off_road=off_road(netmap.area, robot[:3], X1.length, X1.width),
                           n_vehicles=len(traffic_ids) + len(agents))
                if k == 0:
                    row.update(pending)
                else:
                    row.update(pose_error=math.nan, sumo_collision=False)
                tick = timer.add("checks", tick)
                rows.append(row)
                # advance the robot and the plugin-driven humans by one controller step
                robot = bicycle_rk4_step(robot, delta, fx, dt_c, p_packed, True)
                robot[3] = max(robot[3], MIN_SPEED)
                for ag in agents:
                    if ag.policy is not None:
                        uh = clip_human(ag.policy.control(t, ag.state, robot, road, ag.memory), ag.state[3])
                        ag.state = unicycle_rk4_step(ag.state, float(uh[0]), float(uh[1]), dt_c)
                        ag.state[3] = max(ag.state[3], 0.0)
                tick = timer.add("dynamics", tick)
            tick = time.perf_counter()
            _place(conn, ROBOT_ID, robot[:3], X1.length, robot[3], plugin=True, keep_modes=True)
            for ag in agents:
                if ag.policy is not None:
                    _place(conn, ag.cfg.id, ag.state[:3], ag.length, ag.state[3], plugin=True, keep_modes=True)
            conn.simulationStep()
            reading = world.read(robot, dt_c)
            if reading is None:
                ended = "robot left the network"
                timer.add("sumo", tick)
                break
            pending, traffic, traffic_ids = reading
            max_sumo = max(max_sumo, conn.vehicle.getIDCount())
            timer.add("sumo", tick)
            if bar is not None:
                bar.update()
        loop_wall = time.perf_counter() - t_loop
        if bar is not None:
            bar.close()
    finally:
        close_sumo(conn)
    log = pd.DataFrame(rows)
    summary = summarize(scenario, log, road, loop_wall, time.perf_counter() - wall0, timer.totals, ended)
    summary["max_vehicles_sumo"] = max_sumo
    result = RunResult(log, summary, scenario, road)
    if out_dir is not None:
        write_outputs(result, out_dir)
    return result


def summarize(scenario: Scenario, log: pd.DataFrame, road, loop_wall: float, total_wall: float,
              timings: dict, ended: str) -> dict:
    """Flat summary of a run's log (keys in the module docstring)."""
    rc = scenario.robot
    out = {"scenario": scenario.name, "controller": rc.controller, "ended": ended}
    hit = log[log["collided"]] if len(log) else log
    out["collided"] = bool(len(hit))
    out["collision_time"] = float(hit["t"].iloc[0]) if len(hit) else None
    out["collision_speed"] = float(math.hypot(hit["ux"].iloc[0], hit["uy"].iloc[0])) if len(hit) else None
    out["collision_with"] = str(hit["nearest"].iloc[0]) if len(hit) else None
    out["sumo_collision"] = bool(log["sumo_collision"].any()) if len(log) else False
    v_cols = [f"{h.id}_V" for h in scenario.humans]
    v_all = log[v_cols].to_numpy(dtype=float) if v_cols and len(log) else np.empty(0)
    out["min_V"] = float(np.nanmin(v_all)) if np.isfinite(v_all).any() else None
    out["min_distance"] = float(log["min_dist"].min()) if len(log) else None
    goal_y = road.centre_y(rc.goal_lane)
    inside = (log["x"] >= road.weave_start_x) & (log["x"] <= road.weave_end_x) if len(log) else None
    done = log[(np.abs(log["y"] - goal_y) <= 0.5) & inside] if len(log) else log
    out["weave_completed"] = bool(len(done))
    out["weave_time"] = float(done["t"].iloc[0]) if len(done) else None
    off = log[log["off_road"]] if len(log) else log
    out["off_road"] = bool(len(off))
    out["off_road_time"] = float(off["t"].iloc[0]) if len(off) else None
    out["max_pose_error"] = float(log["pose_error"].max()) if len(log) else None
    sim_time = float(len(log) * rc.control_dt)
    out["sim_time"] = sim_time
    out["steps"] = int(len(log))
    out["max_vehicles"] = int(log["n_vehicles"].max()) if len(log) else 0
    out["wall_time"] = loop_wall
    out["wall_time_total"] = total_wall
    out["real_time_factor"] = sim_time / loop_wall if loop_wall > 0 else None
    for key in ("sumo", "plan", "control", "dynamics", "checks", "perception"):
        out[f"time_{key}"] = float(timings.get(key, 0.0))
    return out
