"""The shielded ego: a highway-env vehicle whose motion is the X1 bicycle (``vehicles.compiled``, RK4)
driven by SafeMPC (MPC + HJI, ``control.SafeMPC``) at ``period``, tracking the reference made from the
agent's last action (``reference``).

The other vehicles are seen at their true (x, y, heading, speed), extrapolated at constant velocity inside
one highway-env frame (as the SUMO loop extrapolates its traffic).  Per control step the core records the
controller's ``info`` as run-log columns (``runlog.info_columns``) and counts the pair-steps the controller
classified "clamped" or "unverified" (``reachability.off_grid``: inside the grid's position extent, beyond
another face; V there is the conservative extrapolation or, unverified, not trusted), so that a collision
in such a state is never passed off as one the shield judged on the grid.
"""

from __future__ import annotations

import math

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from ..reachability.off_grid import CLAMPED, UNVERIFIED
from ..runlog import info_columns
from ..vehicles.actuators import clip_plant_input
from ..vehicles.compiled import bicycle_rk4_step
from ..vehicles.params import X1
from .reference import bicycle_path, lane_path

MIN_SPEED = 0.1
"""The bicycle model needs Ux > 0 [m/s] (as ``cosim.loop``)."""
SEEN_RANGE = 25.0
"""Vehicles within this distance [m] of the ego are passed to the controller (the grid box is +-15 m)."""


class ShieldCore:
    """Controller, reference state (target lane and speed of the meta-actions) and per-step records."""

    def __init__(self, controller, period: float, kind: str, lane_y: np.ndarray, target_speeds,
                 speeds: tuple[float, float], lane_change_length: float):
        self.controller, self.period, self.kind = controller, period, kind
        self.lane_y, self.target_speeds, self.speeds = np.asarray(lane_y), np.asarray(target_speeds), speeds
        self.lane_change_length = lane_change_length
        self.state = np.zeros(6)
        self.t, self.rows, self.values, self.off_grid = 0.0, [], [], np.zeros(2, dtype=int)
        self.controls: list[np.ndarray] = []
        self.p_packed = X1.packed()
        self.target_lane, self.target_index = 0, 0

    def start(self, x: float, y: float, heading: float, speed: float) -> None:
        self.state = np.array([x, y, heading, max(speed, MIN_SPEED), 0.0, 0.0])
        self.t = 0.0
        self.target_lane = int(np.argmin(np.abs(self.lane_y - y)))
        if self.kind == "DiscreteMetaAction":
            self.target_index = int(np.argmin(np.abs(self.target_speeds - speed)))
        self.controller.reset()
        self.command(None)

    def command(self, action) -> None:
        """The agent's action (highway-env's meta-action label, or its {acceleration, steering} dict) ->
        the controller's reference; None: keep the lane and the speed."""
        if isinstance(action, dict):
            ref = bicycle_path(self.state, self.t, float(action["acceleration"]), float(action["steering"]),
                               Vehicle.LENGTH, self.speeds)
        else:
            n_lanes, n_speeds = len(self.lane_y), len(self.target_speeds)
            if action == "LANE_LEFT":
                self.target_lane = max(self.target_lane - 1, 0)
            elif action == "LANE_RIGHT":
                self.target_lane = min(self.target_lane + 1, n_lanes - 1)
            elif action == "FASTER":
                self.target_index = min(self.target_index + 1, n_speeds - 1)
            elif action == "SLOWER":
                self.target_index = max(self.target_index - 1, 0)
            target_v = (float(self.target_speeds[self.target_index]) if n_speeds
                        else float(np.clip(self.state[3], *self.speeds)))
            ref = lane_path(self.state, self.t, float(self.lane_y[self.target_lane]), target_v,
                            self.lane_change_length)
        self.controller.set_reference(ref)

    def advance(self, others: np.ndarray, dt: float) -> None:
        """Control steps over one highway-env frame of ``dt`` [s]; ``others`` (n, 4): x, y, heading, speed."""
        n = max(1, int(round(dt / self.period)))
        h = dt / n
        near = others[np.hypot(others[:, 0] - self.state[0], others[:, 1] - self.state[1]) < SEEN_RANGE] \
            if len(others) else others
        for k in range(n):
            seen = near.copy()
            if len(seen):
                seen[:, 0] += k * h * seen[:, 3] * np.cos(seen[:, 2])
                seen[:, 1] += k * h * seen[:, 3] * np.sin(seen[:, 2])
            u, info = self.controller.step(self.state.copy(), [tuple(s) for s in seen], self.t)
            u = clip_plant_input(X1, float(u[0]), float(u[1]), float(self.state[3]))
            self.rows.append(info_columns(info, []))
            values = np.asarray(info.values, dtype=float)
            if values.size:
                self.values.append(float(np.min(values)))
                self.off_grid += [int(np.sum(info.grid_status == CLAMPED)), int(np.sum(info.grid_status == UNVERIFIED))]
            self.controls.append(np.asarray(u, dtype=float))
            self.state = bicycle_rk4_step(self.state, u[0], u[1], h, self.p_packed, True)
            self.state[3] = max(self.state[3], MIN_SPEED)
            self.t += h

    def take_records(self) -> tuple[list[dict], list[float], np.ndarray, list[np.ndarray]]:
        """The records since the last call: info rows, min V per step, (clamped, unverified) pair-steps,
        applied controls (and clear them)."""
        out = self.rows, self.values, self.off_grid, self.controls
        self.rows, self.values, self.off_grid, self.controls = [], [], np.zeros(2, dtype=int), []
        return out


class ShieldedVehicle(Vehicle):
    """The ego in the highway-env road: X1-sized box, state and motion from ``ShieldCore``."""

    LENGTH, WIDTH = X1.length, X1.width

    def __init__(self, road, position, heading: float, speed: float, core: ShieldCore):
        super().__init__(road, np.array(position, dtype=float), heading, speed)
        self.core = core
        core.start(float(position[0]), float(position[1]), float(heading), float(speed))

    def act(self, action=None) -> None:
        """highway-env's action type forwards the agent's action here (road.act() calls it without one)."""
        if action is not None:
            self.core.command(action)

    def step(self, dt: float) -> None:
        others = np.array([[v.position[0], v.position[1], v.heading, v.speed] for v in self.road.vehicles
                           if v is not self], dtype=float).reshape(-1, 4)
        self.core.advance(others, dt)
        s = self.core.state
        self.position = s[:2].copy()
        self.heading, self.speed = float(s[2]), float(math.hypot(s[3], s[4]))
        if self.impact is not None:  # highway-env's collision response (as ``Vehicle.step``)
            self.position += self.impact
            self.core.state[:2] = self.position
            self.crashed, self.impact = True, None
        self.on_state_update()

    @property
    def velocity(self) -> np.ndarray:
        """R(psi) (Ux, Uy): the bicycle's velocity, side slip included."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        ux, uy = self.core.state[3], self.core.state[4]
        return np.array([c * ux - s * uy, s * ux + c * uy])
