"""``SafetyShield(env, value_function)``: a gymnasium wrapper putting SafeMPC + HJI (``control.SafeMPC``,
the paper's safety controller) under any agent of a supported highway-env environment (``support``).

On ``reset`` the wrapper replaces the env's ego by a ``ego.ShieldedVehicle`` (same pose and speed, X1 box);
from then on the agent's action (meta-action or continuous) becomes the reference the MPC tracks
(``reference``) and the HJI rows keep V(x_rel) above ``eps`` against the ``max_pairs`` vehicles nearby of
smallest V (``ShieldSettings``).  ``info`` of each
step carries, besides the env's own keys:

- ``shield_V``: min V over the pairs and the control steps of this env step (+inf: none on the grid;
  NaN: no vehicle in range),
- ``shield_intervened``: the safety layer acted on a control step of this env step (the run log's rule,
  ``runlog.summary.intervention``),
- ``shield_applied_action``: (delta [rad], Fx [N]) applied at the last control step,
- ``shield_agent_action``: the agent's action,
- ``shield_clamped``, ``shield_unverified``: pair-steps of this env step the controller classified
  "clamped" / "unverified" (``reachability.off_grid``: inside the grid's position extent, beyond another
  face; counted, never hidden; SafeMPC's rules for them are those of ``control``).

``eps`` (``ShieldSettings.eps``) is raised by ``size_margin``: the value function's boxes are X1-sized
while highway-env's vehicles are 5 m x 2 m, and highway-env counts a crash when two boxes would touch
within one frame at constant velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pandas as pd
from highway_env.utils import class_from_path
from highway_env.vehicle.kinematics import Vehicle

from ..control import MPCSettings, SafeMPC
from ..runlog.summary import intervention
from ..vehicles.params import X1
from .ego import ShieldCore, ShieldedVehicle
from .support import check_env, lane_centres


@dataclass(frozen=True)
class ShieldSettings:
    """The shield's settings (lengths in m, times in s)."""

    eps: float = 0.05
    """Safety buffer of the HJI rows before ``size_margin`` is added."""
    period: float = 0.01
    """Target control period (each highway-env frame is split into equal control steps about this long)."""
    lane_change_length: float = 20.0
    """Length of a meta-action lane change."""
    max_pairs: int = 1
    """Pairs given HJI rows per control step: those with the smallest V (``MPCSettings.max_humans``).  With
    more, the QP's L1 slacks can trade the most critical pair for a less critical one when their rows
    conflict (README, "Safety shield for highway-env": a slow car ahead and a car behind in the next lane)."""

    def __post_init__(self) -> None:
        for name in ("eps", "period", "lane_change_length"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and (val > 0 or name == "eps" and val == 0)):
                raise ValueError(f"ShieldSettings.{name} must be a finite number > 0, got {val!r}")
        if not (isinstance(self.max_pairs, int) and not isinstance(self.max_pairs, bool) and self.max_pairs >= 1):
            raise ValueError(f"ShieldSettings.max_pairs must be an integer >= 1, got {self.max_pairs!r}")


def size_margin(vehicles, frame_dt: float, speeds: tuple[float, float]) -> float:
    """Extra clearance [m] so that V >= eps means no highway-env crash: the largest growth
    hypot((L - L_X1) / 2, (W - W_X1) / 2) of another vehicle's box over the X1 box (``vehicles``: the
    vehicles or vehicle classes that may share the road), plus the closing distance (hi - lo) frame_dt of
    highway-env's one-frame look-ahead collision test."""
    growth = [math.hypot(max(v.LENGTH - X1.length, 0.0) / 2, max(v.WIDTH - X1.width, 0.0) / 2) for v in vehicles]
    return max(growth, default=0.0) + (speeds[1] - speeds[0]) * frame_dt


class SafetyShield(gym.Wrapper):
    """SafeMPC + HJI under the agent of a highway-env environment (module docstring)."""

    def __init__(self, env: gym.Env, value_function, settings: ShieldSettings = ShieldSettings()):
        if not isinstance(settings, ShieldSettings):
            raise ValueError(f"settings must be a ShieldSettings, got {type(settings).__name__}")
        self.speeds = check_env(env, value_function)
        super().__init__(env)
        self.value_function, self.settings = value_function, settings
        self.core: ShieldCore | None = None

    def _install(self) -> None:
        base = self.env.unwrapped
        self.speeds = check_env(self.env, self.value_function)
        frame_dt = 1.0 / base.config["simulation_frequency"]
        n_sub = max(1, int(round(frame_dt / self.settings.period)))
        others = [v for v in base.road.vehicles if v is not base.vehicle]
        others += [Vehicle, class_from_path(base.config["other_vehicles_type"])]  # vehicles added later
        eps = self.settings.eps + size_margin(others, frame_dt, self.speeds)
        mpc = SafeMPC(self.value_function, settings=MPCSettings(period=frame_dt / n_sub, eps=eps,
                                                                ux_min=self.speeds[0], ux_max=self.speeds[1],
                                                                max_humans=self.settings.max_pairs))
        kind = type(base.action_type).__name__
        targets = base.action_type.target_speeds if kind == "DiscreteMetaAction" else []
        self.core = ShieldCore(mpc, frame_dt / n_sub, kind, lane_centres(base.road), targets, self.speeds,
                               self.settings.lane_change_length)
        old = base.vehicle
        ego = ShieldedVehicle(base.road, old.position, old.heading, old.speed, self.core)
        base.road.vehicles[base.road.vehicles.index(old)] = ego
        base.controlled_vehicles = [ego]
        base.define_spaces()  # the observation and the action type follow the new ego
        self.eps = eps

    def _info(self, agent_action) -> dict:
        rows, values, off_grid, controls = self.core.take_records()
        finite = [v for v in values if not math.isnan(v)]
        return {"shield_V": min(finite) if finite else math.nan,
                "shield_intervened": bool(rows and intervention(pd.DataFrame(rows)).any()),
                "shield_applied_action": controls[-1] if controls else np.full(2, math.nan),
                "shield_agent_action": agent_action, "shield_clamped": int(off_grid[0]),
                "shield_unverified": int(off_grid[1])}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._install()
        self.core.take_records()
        return self.env.unwrapped.observation_type.observe(), {**info, **self._info(None)}

    def step(self, action):
        if self.core is None:
            raise RuntimeError("SafetyShield.step before reset")
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, **self._info(action)}
