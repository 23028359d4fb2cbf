"""Starting and closing SUMO, placing vehicles in it and reading the world back (``World``): the one place
where plugin poses and SUMO poses are converted.

SUMO positions are the centre of the front bumper and angles are degrees clockwise from north; the plugin
uses the centre of the vehicle's bounding box and psi in radians counter-clockwise from east:

    x_front = x + (L / 2) cos psi,  y_front = y + (L / 2) sin psi,  angle = 90 - degrees(psi)  (mod 360)

libsumo (in process) is the default; ``gui=True`` starts sumo-gui through TraCI instead.  Both expose the
same API, so the coupling loop is written once against the module returned by ``start_sumo``.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

from .network import SCENARIO_ROOT, sumo_binary

VTYPES_FILE = SCENARIO_ROOT / "vtypes.add.xml"
DEMAND_ROOT = SCENARIO_ROOT / "demand"


GUI_RETRIES = 10
"""Seconds (one try per second) TraCI waits for sumo-gui to accept the connection."""


class SumoStartError(ValueError):
    """SUMO could not be started (bad inputs or a missing binary); raised before any step runs."""


def to_sumo_pose(x: float, y: float, psi: float, length: float) -> tuple[float, float, float]:
    """Box-centre pose (x, y [m], psi [rad CCW from east]) -> SUMO (x_front, y_front [m], angle [deg CW
    from north, in [0, 360)])."""
    half = 0.5 * length
    return x + half * math.cos(psi), y + half * math.sin(psi), (90.0 - math.degrees(psi)) % 360.0


def from_sumo_pose(x_front: float, y_front: float, angle: float, length: float) -> tuple[float, float, float]:
    """SUMO front-bumper pose (m, m, deg CW from north) -> box-centre (x, y, psi [rad in (-pi, pi]])."""
    psi = math.radians(90.0 - angle)
    psi = math.atan2(math.sin(psi), math.cos(psi))
    half = 0.5 * length
    return x_front - half * math.cos(psi), y_front - half * math.sin(psi), psi


def demand_file(network: str, demand: str) -> Path | None:
    """Route/flow file of demand level ``demand`` on ``network`` (None for 'none')."""
    if demand == "none":
        return None
    path = DEMAND_ROOT / f"{network}_{demand}.rou.xml"
    if not path.exists():
        raise ValueError(f"no demand level {demand!r} for network {network!r} (expected {path})")
    return path


@dataclass(frozen=True)
class SumoOptions:
    """Command-line settings of one SUMO run."""

    net_file: Path
    route_file: Path | None
    step_length: float
    lateral_resolution: float
    seed: int
    gui: bool = False

    def command(self) -> list[str]:
        cmd = [sumo_binary("sumo-gui" if self.gui else "sumo"), "--net-file", str(self.net_file),
               "--additional-files", str(VTYPES_FILE), "--step-length", f"{self.step_length:g}",
               "--lateral-resolution", f"{self.lateral_resolution:g}",
               "--collision.action", "warn", "--collision.mingap-factor", "0", "--collision.check-junctions", "true",
               "--seed", str(self.seed), "--no-step-log", "true", "--no-warnings", "true",
               "--duration-log.disable", "true", "--time-to-teleport", "-1"]
        if self.route_file is not None:
            cmd += ["--route-files", str(self.route_file)]
        if self.gui:
            cmd += ["--start", "true", "--quit-on-end", "true"]
        return cmd


def libsumo_module():
    """Import libsumo, swallowing its pyarrow-version notice on stdout."""
    with contextlib.redirect_stdout(io.StringIO()):
        import libsumo
    return libsumo


def start_sumo(options: SumoOptions):
    """Start SUMO and return the connection module (libsumo, or traci for the GUI)."""
    for path in (options.net_file, VTYPES_FILE, options.route_file):
        if path is not None and not Path(path).exists():
            raise SumoStartError(f"SUMO input file {path} does not exist")
    if options.gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise SumoStartError("sumo-gui needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is set "
                             "(run without --gui to use libsumo)")
    conn = None
    try:
        if options.gui:
            import traci as conn
            conn.start(options.command(), numRetries=GUI_RETRIES)
        else:
            conn = libsumo_module()
            conn.start(options.command())
    except Exception as exc:  # libsumo raises its own exception types; keep SUMO's message
        close_sumo(conn)
        raise SumoStartError(f"SUMO failed to start ({' '.join(options.command())}): {exc}") from exc
    return conn


def close_sumo(conn) -> None:
    """Close the SUMO connection if one is open (idempotent, never raises)."""
    if conn is None:
        return
    with contextlib.suppress(Exception):
        conn.close()


# ------------------------------------------------------------------------------ placing and reading
ROBOT_ID = "robot"
PLUGIN_SPEED_MODE = 32
"""setSpeedMode for plugin-driven vehicles (SUMO does not limit the speeds we set)."""
START_CLEARANCE = 12.0
"""Traffic within this distance [m] of a start pose is removed before the robot and humans enter."""


def place(conn, vid: str, pose, length: float, speed: float, plugin: bool, keep_modes: bool = False,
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


def clear_starts(conn, starts) -> None:
    """Remove the traffic within ``START_CLEARANCE`` of any start position (x, y)."""
    for vid in conn.vehicle.getIDList():
        x, y = conn.vehicle.getPosition(vid)
        if min(math.hypot(x - sx, y - sy) for sx, sy in starts) < START_CLEARANCE:
            conn.vehicle.remove(vid)


def add_vehicle(conn, vid: str, route: list[str], type_id: str, speed: float) -> None:
    conn.route.add(f"{vid}_route", route)
    conn.vehicle.add(vid, f"{vid}_route", typeID=type_id, depart="now", departSpeed=f"{speed:g}")


class World:
    """What the plugin reads back from SUMO after a step, through subscriptions: the robot's pose (to
    check the coupling), SUMO's collisions, the traffic in the context range and the SUMO-driven humans;
    noisy position measurements of every human go to its Kalman filter."""

    def __init__(self, conn, agents: list, robot_length: float, context_range: float, noise_std: float, rng):
        import traci.constants as tc

        self.conn, self.agents, self.noise_std, self.rng = conn, agents, noise_std, rng
        self.robot_length = robot_length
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

    def read(self, robot, predict_dt: float):
        """({pose_error, sumo_collision}, traffic (n, 6) = box centre x, y, psi, length, width, speed, ids),
        or None when the robot is no longer in SUMO.  ``predict_dt``: Kalman prediction before the update
        (0 at the start)."""
        import numpy as np

        conn = self.conn
        res = conn.vehicle.getSubscriptionResults(ROBOT_ID)
        if not res:
            return None
        cx, cy, _ = self._centre(res, self.robot_length)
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
