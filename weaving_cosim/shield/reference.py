"""The agent's action as the reference the shield's MPC tracks (``control.NominalTrajectory``), built from
the ego's state (x, y, psi, Ux, Uy, r) at the time t of the decision.

Meta-action (highway-env ``DiscreteMetaAction``, lanes straight along +x): a path to the target lane's
centre y_T, y(xi) = y_0 + (y_T - y_0)(10 tau^3 - 15 tau^4 + 6 tau^5), tau = min(xi / length, 1), at a
speed ramping from Ux to the target speed at +-``accel``: v(xi)^2 = Ux^2 +- 2 accel xi, clipped at it.

Continuous action (``ContinuousAction``: acceleration a [m/s^2], steering delta [rad]): the path the agent's
command gives highway-env's kinematic bicycle (``Vehicle.step``), held for the reference's duration:
beta = atan(tan(delta) / 2), (x, y)' = v (cos(psi + beta), sin(psi + beta)), psi' = v sin(beta) / (l / 2),
v' = a, with v kept inside ``speeds``.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.trajectory import NominalTrajectory

DURATION = 6.0
"""Length of a reference in time [s] (longer than the MPC horizon plus one policy period)."""
SAMPLE_DT = 0.05
"""Sample period of the paths [s]."""


def lane_path(state, t: float, target_y: float, target_v: float, length: float, accel: float = 2.0,
              duration: float = DURATION) -> NominalTrajectory:
    """The meta-action reference (module docstring) from ``state`` at ``t`` [s]."""
    x0, y0, v0 = float(state[0]), float(state[1]), max(float(state[3]), 1.0)
    n = int(math.ceil(duration / SAMPLE_DT)) + 1
    v, xi = np.empty(n), np.zeros(n)
    v[0] = v0
    for k in range(1, n):  # forward in time, so the path covers ``duration`` at the ramped speed
        xi[k] = xi[k - 1] + v[k - 1] * SAMPLE_DT
        step = math.sqrt(max(v0 * v0 + 2.0 * accel * math.copysign(1.0, target_v - v0) * xi[k], 1.0))
        v[k] = min(step, target_v) if target_v >= v0 else max(step, target_v)
    tau = np.clip(xi / length, 0.0, 1.0)
    y = y0 + (target_y - y0) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    return NominalTrajectory.from_path(x0 + xi, y, v, t0=t)


def bicycle_path(state, t: float, accel: float, steering: float, length: float, speeds: tuple[float, float],
                 duration: float = DURATION) -> NominalTrajectory:
    """The continuous-action reference (module docstring); ``length``: highway-env's vehicle length [m]."""
    x, y, psi = float(state[0]), float(state[1]), float(state[2])
    v = float(np.clip(state[3], *speeds))
    beta = math.atan(0.5 * math.tan(steering))
    n = int(math.ceil(duration / SAMPLE_DT)) + 1
    out = np.empty((n, 3))
    for k in range(n):
        out[k] = x, y, v
        x += v * math.cos(psi + beta) * SAMPLE_DT
        y += v * math.sin(psi + beta) * SAMPLE_DT
        psi += v * math.sin(beta) / (0.5 * length) * SAMPLE_DT
        v = float(np.clip(v + accel * SAMPLE_DT, *speeds))
    return NominalTrajectory.from_path(out[:, 0], out[:, 1], out[:, 2], t0=t)
