"""Starting and closing SUMO, and the one place where plugin poses and SUMO poses are converted.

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
