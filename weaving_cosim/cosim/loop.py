"""The coupling loop: SUMO runs the world at ``sumo.step_length`` (0.1 s); inside each SUMO step the plugin
advances the robot (X1 bicycle, RK4) and the plugin-driven humans (unicycle) at the controller rate
(``robot.control_dt``, 100 Hz), then writes their poses back with ``moveToXY(keepRoute=2)`` + ``setSpeed``
and steps SUMO.  Surrounding traffic is read by a context subscription around the robot and extrapolated at
constant speed and heading between SUMO steps for the per-controller-step collision check.

Every vehicle in the context range is a pair for the safety layer (``reachability.pairs``): the controller
gets the designated humans first, then the traffic, as rows (x, y, psi, v, length, width) of what the robot
perceives (``perception``: Kalman estimates of noisy positions, the same model for humans and traffic, or the
truth without noise); its HJI slots go to the lowest-V pairs (``MPCSettings.max_humans``), a following
traffic car's rows weighing less while a designated human has rows (``MPCSettings.traffic_hji_weight``: SUMO
keeps its gap to the robot, the designated humans need not).

One controller step is: read the world (perceive), plan (every SUMO step, when due), control, check, log,
advance; after the last of a SUMO step the poses go to SUMO and SUMO steps (``_Run``).  The log's columns
and the summary keys are those of ``weaving_cosim.runlog``.  The run ends at the duration, when the robot
passes the end of its route's last edge (``ended = "end_of_road"``), leaves SUMO, or (``end_on_collision``)
at the first contact (``ended = "collision"``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..control.inputs import critical_mask, value_dim
from ..control.safety import look_ahead
from ..control.trajectory import I_HEADING, I_V, I_X, I_Y
from ..reachability.off_grid import LABELS
from ..reachability.pairs import evaluate_pairs
from ..road import WeavingRoad
from ..runlog import rows as logrows
from ..runlog.io import write_run
from ..runlog.summary import summarize
from ..runlog.traffic import traffic_frame, traffic_records
from ..scenario import Scenario
from ..vehicles.params import X1
from ..vehicles.compiled import unicycle_rk4_step
from ..vehicles.actuators import clip_plant_input
from ..vehicles.low_speed import LowSpeedSettings, low_speed_rk4_step
from .collision import off_road, signed_distances
from .humans import clip_human
from .perception import TrafficFilters
from .scripted import LaneChanges, insert_traffic
from .setup import RunSetup, prepare
from .sumo_io import ROBOT_ID, World, add_vehicle, clear_starts, close_sumo, place, start_sumo

LOW_SPEED = LowSpeedSettings().packed()
"""The robot's plant: the bicycle blended into the kinematic one at low speed, down to a stop (``vehicles.low_speed``)."""


@dataclass
class RunResult:
    """Outcome of one run: per-controller-step ``log`` and flat ``summary`` (``weaving_cosim.runlog``)."""

    log: pd.DataFrame
    summary: dict
    scenario: Scenario
    road: WeavingRoad
    """The weaving section of the run's network (lane geometry for analysis and figures)."""
    traffic: pd.DataFrame | None = None
    """The background traffic's boxes per SUMO step near the robot (``runlog.traffic``)."""


def write_outputs(result: RunResult, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``log.parquet``, ``traffic.parquet`` and ``summary.json`` into ``out_dir`` (``runlog.io.write_run``)."""
    return write_run(out_dir, result.log, result.summary, result.traffic)


class _Timer:
    def __init__(self):
        self.totals: dict[str, float] = {}

    def add(self, key: str, t0: float) -> float:
        now = time.perf_counter()
        self.totals[key] = self.totals.get(key, 0.0) + now - t0
        return now


def insert(conn, setup: RunSetup) -> World:
    """Warm SUMO up, clear the start poses, add and place the robot and the humans, take the first step and
    subscribe to what the loop reads back."""
    sc, rc = setup.scenario.sumo, setup.scenario.robot
    if sc.warmup > 0:
        conn.simulation.step(conn.simulation.getTime() + sc.warmup)
    clear_starts(conn, [setup.robot_pose[:2]] + [p[:2] for p in setup.human_poses + setup.traffic_poses])
    add_vehicle(conn, ROBOT_ID, setup.robot_route, "robot", rc.speed)
    place(conn, ROBOT_ID, setup.robot_pose, X1.length, rc.speed, plugin=True, hint=(rc.edge, rc.lane))
    for ag, route in zip(setup.agents, setup.human_routes):
        add_vehicle(conn, ag.cfg.id, route, "human", ag.cfg.speed)
        place(conn, ag.cfg.id, ag.state[:3], ag.length, ag.cfg.speed, plugin=ag.policy is not None,
              hint=(ag.cfg.edge, ag.cfg.lane))
    insert_traffic(conn, setup)
    conn.simulationStep()
    present = set(conn.vehicle.getIDList())
    named = [ROBOT_ID] + [a.cfg.id for a in setup.agents] + [c.id for c in setup.scenario.traffic]
    missing = [v for v in named if v not in present]
    if missing:
        raise ValueError(f"{setup.scenario.source}: SUMO could not insert {missing} at the start poses")
    rng = np.random.default_rng(setup.scenario.seed)
    return World(conn, setup.agents, X1.length, sc.context_range, setup.scenario.perception.noise_std, rng)


class _Run:
    """The state of a running co-simulation and its named steps."""

    def __init__(self, setup: RunSetup, conn, world: World):
        self.setup, self.conn, self.world = setup, conn, world
        self.agents, self.road = setup.agents, setup.road
        self.controller, self.planner, self.reference = setup.controller, setup.planner, setup.reference
        self.robot = np.array([*setup.robot_pose, setup.scenario.robot.speed, 0.0, 0.0])
        self.p_packed, self.dt_c = X1.packed(), setup.scenario.robot.control_dt
        self.agent_ids = [a.cfg.id for a in self.agents]
        self.t_origin = conn.simulation.getTime()
        pc = setup.scenario.perception
        traffic_rng = np.random.default_rng([setup.scenario.seed, 1])  # not the humans' stream
        self.traffic_kf = TrafficFilters(pc.noise_std, pc.process_noise, traffic_rng) if pc.noise_std > 0 else None
        self.agent_sizes = np.array([[a.length, a.width] for a in self.agents]).reshape(-1, 2)
        settings = getattr(self.controller, "settings", None)
        self.eps = getattr(settings, "eps", setup.scenario.value_function.eps)
        self.lead = getattr(settings, "hji_lead", 0.0)
        self.receive(world.read(self.robot, 0.0), 0.0)
        self.lane_changes = LaneChanges(setup.scenario.traffic)
        self.route_end = setup.netmap.route_end(setup.robot_route)
        self.rows: list[dict] = []
        self.traffic_rows: list[tuple] = []
        self.timer, self.max_sumo, self.ended = _Timer(), 0, "duration"
        self._t_buf, self._ref_buf = np.empty(1), np.empty((1, 8))

    def receive(self, reading, predict_dt: float) -> bool:
        """Take a world reading (``World.read``; the traffic's measurements go to its filters); False if None
        (the robot has left)."""
        if reading is None:
            return False
        self.pending, self.traffic, self.traffic_ids = reading
        if self.traffic_kf is not None:
            self.traffic_kf.update(self.traffic, self.traffic_ids, predict_dt)
        return True

    # ------------------------------------------------------------------ the steps of one controller step
    def perceive(self, k: int, tau: float):
        """True human states at ``tau`` into the SUMO step (SUMO-driven ones extrapolated) and what the robot
        sees (Kalman estimate, predicted between measurements); the same for the traffic, into
        ``pairs_true`` / ``pairs_seen`` (n, 6) = x, y, psi, v, length, width, the humans first."""
        humans_true, seen = [], []
        for ag in self.agents:
            s = ag.state
            if ag.policy is None and tau > 0:
                s = s + tau * np.array([s[3] * math.cos(s[2]), s[3] * math.sin(s[2]), 0.0, 0.0])
            humans_true.append(s)
        for ag, s in zip(self.agents, humans_true):
            if ag.kf is None:
                seen.append(tuple(float(v) for v in s))
            else:
                if k > 0:
                    ag.kf.predict(self.dt_c)
                seen.append(ag.kf.estimate())
        traffic = self.traffic[:, [0, 1, 2, 5, 3, 4]].copy()
        traffic[:, 0] += tau * traffic[:, 3] * np.cos(traffic[:, 2])
        traffic[:, 1] += tau * traffic[:, 3] * np.sin(traffic[:, 2])
        traffic_seen = traffic
        if self.traffic_kf is not None:
            if k > 0:
                self.traffic_kf.predict(self.dt_c)
            traffic_seen = np.hstack([self.traffic_kf.estimates(self.traffic_ids), traffic[:, 4:]])
        sizes = self.agent_sizes
        self.pairs_true = np.vstack([np.hstack([np.reshape(humans_true, (-1, 4)), sizes]), traffic])
        self.pairs_seen = np.vstack([np.hstack([np.reshape(seen, (-1, 4)), sizes]), traffic_seen])
        return humans_true, seen

    def plan(self, t: float, seen) -> None:
        """The planner observes the humans and the traffic in range (x, y, psi, v) and replans when due, once
        the robot is on the road along +x (``RunSetup.plan_from_x``)."""
        observed = seen + [tuple(float(v) for v in c[:4]) for c in self.pairs_seen[len(seen):]]
        observed_ids = list(self.agent_ids) + list(self.traffic_ids)
        if self.planner.due(t) and self.robot[0] >= self.setup.plan_from_x:
            self.reference = self.planner.plan(t, self.robot.copy(), observed, self.road, observed_ids)
            self.controller.set_reference(self.reference)
        else:
            self.planner.observe(t, self.robot.copy(), observed, self.road, observed_ids)

    def check(self) -> np.ndarray:
        """Signed box distances to the humans, then to the traffic (``pairs_true``: extrapolated to tau)."""
        return signed_distances(self.robot[:3], X1.length, X1.width, self.pairs_true[:, [0, 1, 2, 4, 5]])

    def true_values(self, info, delta: float):
        """(V, status) (n,) of every pair at its true relative state (an 8-D V at the robot's steering angle
        ``delta`` [rad]): the controller's own where it saw the truth (no perception noise), else one
        ``evaluate_pairs`` call; (None, None) without a value function."""
        vf, n = self.setup.value_function, len(self.pairs_true)
        if vf is None or n == 0:
            return None, None
        values, status = getattr(info, "values", None), getattr(info, "grid_status", None)
        if self.traffic_kf is None and values is not None and status is not None and np.shape(values) == (n,):
            return np.asarray(values, dtype=float), np.asarray(status)
        q = evaluate_pairs(vf, self.robot, self.pairs_true[:, :4], self.pairs_true[:, 4:],
                           delta if value_dim(vf) == 8 else None)[1]
        return np.asarray(q.value, dtype=float), np.asarray(q.status)

    def binding(self, info) -> tuple[int, int, int]:
        """(index of the binding pair or -1, pairs with HJI rows, critical pairs) from the controller's
        ``info``: the binding pair has the least usable V at or below eps as the controller saw it (with the
        look-ahead trigger, ``MPCSettings.hji_lead``: V + hji_lead min(0, H), H = ``info.hji_rate``)."""
        values, status = getattr(info, "values", None), getattr(info, "grid_status", None)
        constrained = getattr(info, "constrained", None)
        n_active = int(np.sum(constrained)) if constrained is not None else 0
        if values is None or status is None or np.shape(values) != (len(self.pairs_seen),):
            return -1, n_active, 0
        rate = getattr(info, "hji_rate", None)
        if self.lead > 0 and rate is not None:
            values = look_ahead(values, rate, self.lead)
        crit = critical_mask(values, status, self.eps)
        if not crit.any():
            return -1, n_active, 0
        idx = np.flatnonzero(crit)
        return int(idx[np.argmin(np.asarray(values)[idx])]), n_active, int(crit.sum())

    def log(self, k: int, t: float, u, info, control_time: float, dists, humans_true, seen) -> None:
        """Append the log row of this step (``runlog.rows``)."""
        self._t_buf[0] = getattr(info, "reference_time", t)  # a re-timed plan's clock (``set_reference``)
        self.reference.sample_into(self._t_buf, self._ref_buf)
        ref = self._ref_buf[0, [I_X, I_Y, I_HEADING, I_V]]
        row = logrows.robot_columns(t, self.t_origin + t, self.robot, u[0], u[1], ref)
        values, status = self.true_values(info, u[0])
        for j, (ag, s, sn) in enumerate(zip(self.agents, humans_true, seen)):
            v, label = (math.nan, "") if values is None else (float(values[j]), LABELS[int(status[j])])
            row.update(logrows.human_columns(ag.cfg.id, s, sn, dists[j], v, label))
        row.update(logrows.info_columns(info, self.agent_ids, len(self.pairs_seen)))
        ids = self.agent_ids + self.traffic_ids
        row.update(logrows.check_columns(control_time, dists, ids,
                                         off_road(self.setup.netmap.area, self.robot[:3], X1.length, X1.width),
                                         len(ids), self.pending if k == 0 else None))
        b, n_active, n_critical = self.binding(info)
        row.update(logrows.pair_columns(ids, values, status, b, getattr(info, "values", None), n_active, n_critical,
                                        dists[len(self.agents):], self.traffic_ids))
        self.rows.append(row)

    def advance(self, t: float, delta: float, fx: float) -> None:
        """One controller step of the robot, then of the plugin-driven humans (who see the new robot)."""
        self.robot = low_speed_rk4_step(self.robot, delta, fx, self.dt_c, self.p_packed, True, LOW_SPEED)
        for ag in self.agents:
            if ag.policy is not None:
                ag.memory["robot_steering"] = delta  # the 8-D value function's steering state
                uh = clip_human(ag.policy.control(t, ag.state, self.robot, self.road, ag.memory), ag.state[3])
                ag.state = unicycle_rk4_step(ag.state, float(uh[0]), float(uh[1]), self.dt_c)
                ag.state[3] = max(ag.state[3], 0.0)

    def controller_step(self, k: int, t: float, tau: float) -> bool:
        """One control step (perceive, plan, control, check, log, integrate); False when the run must end."""
        tick = time.perf_counter()
        humans_true, seen = self.perceive(k, tau)
        tick = self.timer.add("perception", tick)
        if k == 0:
            self.traffic_rows += traffic_records(t, float(self.robot[0]), self.traffic, self.traffic_ids)
        if self.planner is not None and k == 0:
            self.plan(t, seen)
        tick = self.timer.add("plan", tick)
        u, info = self.controller.step(self.robot.copy(), self.pairs_seen, t, n_designated=len(self.agent_ids))
        control_time = time.perf_counter() - tick
        tick = self.timer.add("control", tick)
        u = clip_plant_input(X1, float(u[0]), float(u[1]), float(self.robot[3]))
        dists = self.check()
        self.log(k, t, u, info, control_time, dists, humans_true, seen)
        tick = self.timer.add("checks", tick)
        if self.setup.scenario.end_on_collision and bool((dists < 0.0).any()):
            self.ended = "collision"
            return False
        self.advance(t, u[0], u[1])
        self.timer.add("dynamics", tick)
        return True

    def sync(self) -> bool:
        """Poses to SUMO, one SUMO step, read the world back; False when the run must end."""
        tick = time.perf_counter()
        place(self.conn, ROBOT_ID, self.robot[:3], X1.length, self.robot[3], plugin=True, keep_modes=True)
        for ag in self.agents:
            if ag.policy is not None:
                place(self.conn, ag.cfg.id, ag.state[:3], ag.length, ag.state[3], plugin=True, keep_modes=True)
        self.lane_changes.act(self.conn, self.conn.simulation.getTime() - self.t_origin)
        self.conn.simulationStep()
        if not self.receive(self.world.read(self.robot, self.dt_c), self.dt_c):
            self.ended = "robot left the network"
        else:
            self.max_sumo = max(self.max_sumo, self.conn.vehicle.getIDCount())
            (ex, ey), (dx, dy) = self.route_end
            if (self.robot[0] - ex) * dx + (self.robot[1] - ey) * dy > 0.0:
                self.ended = "end_of_road"
        self.timer.add("sumo", tick)
        return self.ended == "duration"

    def run(self, progress: bool) -> float:
        """Step to the end; returns the loop's wall time [s]."""
        sc = self.setup.scenario
        n_steps, n_sub = int(round(sc.duration / sc.sumo.step_length)), sc.substeps
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n_steps, desc=sc.name, unit="step", leave=False)
        t_loop = time.perf_counter()
        for step in range(n_steps):
            t_step = step * sc.sumo.step_length
            if not all(self.controller_step(k, t_step + k * self.dt_c, k * self.dt_c) for k in range(n_sub)) \
                    or not self.sync():
                break
            if bar is not None:
                bar.update()
        wall = time.perf_counter() - t_loop
        if bar is not None:
            bar.close()
        return wall


def run_scenario(scenario: Scenario, out_dir=None, progress: bool = False, *, controller=None,
                 planner=None, value_function=None, gui: bool | None = None) -> RunResult:
    """Run one co-simulation: ``setup.prepare`` checks everything it can before SUMO starts; SUMO is closed
    in ``finally``.  ``scenario.backend = "highway-env"`` runs the same loop on highway-env
    (``highway_backend``).

    ``controller``/``planner``/``value_function`` override the objects the scenario names (tests, sweeps);
    ``gui`` overrides ``sumo.gui``.  A controller has ``control.TrackingMPC``'s ``set_reference(traj,
    retime)`` and ``step(robot, humans, t, n_designated)``.  A planner (``planning.InteractionPlanner`` API:
    ``observe``, ``due``, ``plan(t, robot, humans, road, human_ids) -> NominalTrajectory``) observes at every
    SUMO step and replaces the controller's reference whenever it is due; without one the fixed lane change
    is used.
    """
    setup = prepare(scenario, controller, planner, value_function, gui)
    conn = None
    wall0 = time.perf_counter()
    if scenario.backend == "highway-env":
        from .highway_backend import highway_run

        run = highway_run(setup)
        loop_wall = run.run(progress)
    else:
        try:
            conn = start_sumo(setup.options)
            run = _Run(setup, conn, insert(conn, setup))
            loop_wall = run.run(progress)
        finally:
            close_sumo(conn)
    rc = scenario.robot
    summary = summarize(pd.DataFrame(run.rows), setup.road, scenario=scenario.name, controller=rc.controller,
                        ended=run.ended, human_ids=run.agent_ids, goal_lane=rc.goal_lane, control_dt=rc.control_dt,
                        width=X1.width, wall=(loop_wall, time.perf_counter() - wall0), timings=run.timer.totals,
                        max_vehicles_sumo=run.max_sumo, eps=scenario.value_function.eps)
    result = RunResult(pd.DataFrame(run.rows), summary, scenario, setup.road, traffic_frame(run.traffic_rows))
    if out_dir is not None:
        write_outputs(result, out_dir)
    return result
