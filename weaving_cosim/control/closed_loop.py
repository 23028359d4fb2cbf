"""Closed-loop simulation of one controller on the X1 bicycle model with scripted unicycle humans.

Each period (``dt`` = the controller period): the controller sees the exact robot and human states,
its command passes the actuator limits (``LowSpeedBicycle.clip_control`` and the steering slew rate), and
the robot (global bicycle, Fiala tires, blended into the kinematic bicycle below a few m/s so that it can
stop: ``vehicles.low_speed``) and the humans (extended unicycles, inputs clipped to their limits) advance by
RK4 with the inputs held.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from tqdm import tqdm

from ..vehicles.integrate import rk4
from ..vehicles.low_speed import LowSpeedBicycle
from ..vehicles.params import X1, X1_HUMAN, HumanLimits, VehicleParams
from ..vehicles.unicycle import Unicycle


@dataclass(frozen=True)
class ClosedLoopResult:
    """Time series of a closed-loop run (``robot``/``humans`` at the start of each period)."""

    t: np.ndarray
    """(n,) [s]."""
    robot: np.ndarray
    """(n, 6) global (x, y, psi, Ux, Uy, r)."""
    humans: np.ndarray
    """(n, k, 4) global (x, y, psi, v)."""
    controls: np.ndarray
    """(n, 2) applied (delta, Fx)."""
    infos: list
    """Per period ``StepInfo``."""

    def series(self, name: str) -> np.ndarray:
        """A ``StepInfo`` field stacked over time (e.g. "values" -> (n, k), "tracking_errors" -> (n, 3))."""
        return np.asarray([getattr(i, name) for i in self.infos])


def simulate_closed_loop(controller, robot0, humans0: Sequence = (), duration: float = 5.0,
                         human_policy: Callable[[float, np.ndarray], np.ndarray] | None = None, t0: float = 0.0,
                         dt: float = 0.01, params: VehicleParams = X1, human_limits: HumanLimits = X1_HUMAN,
                         substeps: int = 2, steer_slew: bool = True, progress: bool = False) -> ClosedLoopResult:
    """Run ``controller.step(robot, humans, t)`` for ``duration`` s.

    ``human_policy(t, humans (k, 4)) -> (k, 2)`` inputs (omega [rad/s], a [m/s^2]); None = constant speed
    and heading.  With ``steer_slew`` the plant keeps the steering within ``params.delta_rate_max`` of the
    last applied value (the X1's actuator); without it steering follows the command at once (the paper's
    simulated comparison, where only the MPCs model the slew rate).
    """
    if not (np.isfinite(duration) and duration > 0 and np.isfinite(dt) and dt > 0):
        raise ValueError(f"duration and dt must be finite and > 0 s, got {duration!r}, {dt!r}")
    robot = np.asarray(robot0, dtype=float).reshape(6).copy()
    humans = np.asarray(humans0, dtype=float).reshape(-1, 4).copy()
    plant = LowSpeedBicycle(params, steer_terms=True)
    human_model = Unicycle(human_limits)
    n = int(round(duration / dt))
    ts, rs, hs, us, infos = [], [], [], [], []
    delta_applied = None
    for i in tqdm(range(n), disable=not progress, desc="closed loop"):
        t = t0 + i * dt
        u, info = controller.step(robot, humans, t)
        u = plant.clip_control(u, robot[3])
        if steer_slew and delta_applied is not None:
            u[0] = params.slew_steering(u[0], delta_applied, dt)
        delta_applied = u[0]
        ts.append(t)
        rs.append(robot.copy())
        hs.append(humans.copy())
        us.append(u.copy())
        infos.append(info)
        for _ in range(substeps):
            robot = plant.step(robot, u, dt / substeps)
        if humans.shape[0]:
            uh = np.zeros((humans.shape[0], 2)) if human_policy is None else np.asarray(
                human_policy(t, humans), dtype=float).reshape(-1, 2)
            uh = human_model.clip_control(uh, humans[:, 3])
            humans = rk4(human_model.derivative, humans, dt, uh, substeps=substeps)
    return ClosedLoopResult(np.asarray(ts), np.asarray(rs), np.asarray(hs).reshape(n, -1, 4), np.asarray(us),
                            infos)
