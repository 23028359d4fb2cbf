"""The paper's switching baseline: tracking MPC, replaced by the optimal avoidance input near the unsafe set."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..vehicles.params import X1, VehicleParams
from .inputs import as_humans, as_robot, avoidance_input, evaluate_humans
from .mpc import TrackingMPC
from .settings import MPCSettings
from .trajectory import NominalTrajectory


class SwitchingController:
    """The paper's "switching" baseline: tracking MPC, replaced by the optimal avoidance input
    argmax_uR min_uH grad V . f when min V <= eps (in grid).  The avoidance input is clipped to the
    steering and force limits and, with ``slew_limit``, to the steering slew rate (False: applied as is,
    as in the paper)."""

    def __init__(self, value_function, reference: NominalTrajectory | None = None, *, params: VehicleParams = X1,
                 settings: MPCSettings = MPCSettings(), slew_limit: bool = True):
        self.mpc = TrackingMPC(reference, params=params, settings=settings, value_function=value_function)
        self.value_function = value_function
        self.settings = settings
        self.slew_limit = bool(slew_limit)

    def set_reference(self, traj: NominalTrajectory) -> None:
        self.mpc.set_reference(traj)

    def reset(self, control=None) -> None:
        self.mpc.reset(control)

    def step(self, robot_state, humans=(), t: float = 0.0):
        """As ``TrackingMPC.step``; ``info.mode == "avoid"`` when the avoidance input was applied."""
        u_before = self.mpc.applied_control
        u, info = self.mpc.step(robot_state, humans, t)
        finite = info.in_grid & np.isfinite(info.values)
        if not (finite.any() and info.values[finite].min() <= self.settings.eps):
            return u, info
        robot = as_robot(robot_state)
        x_rel, query = evaluate_humans(self.value_function, robot, as_humans(humans))
        avoid = avoidance_input(self.value_function, x_rel, query)
        if u_before is not None and self.slew_limit:
            self.mpc.set_applied_control(u_before)  # slew rate from the control applied last period
        u = self.mpc.actuate(avoid, robot[3], slew=self.slew_limit)
        self.mpc.set_applied_control(u)
        return u, replace(info, mode="avoid")
