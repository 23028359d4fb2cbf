"""The paper's switching baseline: tracking MPC, replaced by the optimal avoidance input near the unsafe set."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..reachability.off_grid import UNVERIFIED
from ..vehicles.params import X1, VehicleParams
from .inputs import as_robot, avoidance_input, critical_mask, unverified_avoidance
from .mpc import TrackingMPC
from .safety import RowModel
from .settings import MPCSettings
from .trajectory import NominalTrajectory
from .viability import next_speed_cap, ux_face


class SwitchingController:
    """The paper's "switching" baseline: tracking MPC, replaced by the optimal avoidance input
    argmax_uR min_uH grad V . f when min V <= eps over the humans with a usable V (with ``MPCSettings.hji_lead``
    > 0: V + hji_lead min(0, H), as ``SafeMPC``'s trigger, ``safety.RowModel.lead_values``; ``off_grid.usable``; on
    an 8-D V the slew game's bang-bang steering rate and Fx, ``inputs.avoidance_input``), and by ``inputs.unverified_avoidance`` ("unverified-avoid") when a human is ``UNVERIFIED``.  The avoidance input is clipped to the
    steering and force limits, below the force that would take the robot past V's Ux face while a human is near
    (``viability.next_speed_cap``) and, with ``slew_limit``, to the steering slew rate (False: applied as is,
    as in the paper)."""

    def __init__(self, value_function, reference: NominalTrajectory | None = None, *, params: VehicleParams = X1,
                 settings: MPCSettings = MPCSettings(), slew_limit: bool = True):
        self.mpc = TrackingMPC(reference, params=params, settings=settings, value_function=value_function)
        self.value_function = value_function
        self.settings = settings
        self.slew_limit = bool(slew_limit)
        self._ux_face = ux_face(value_function)
        self._row_model = RowModel.of(value_function, params, settings) if settings.hji_lead > 0 else None

    def set_reference(self, traj: NominalTrajectory, retime: bool = False) -> None:
        self.mpc.set_reference(traj, retime)

    def reset(self, control=None) -> None:
        self.mpc.reset(control)

    def step(self, robot_state, humans=(), t: float = 0.0, n_designated: int | None = None):
        """As ``TrackingMPC.step``; ``info.mode == "avoid"`` when the avoidance input was applied (against the
        pair of least V, designated human or traffic alike: the paper's rule; with ``hji_lead``, of least
        V + hji_lead min(0, H))."""
        u_before = self.mpc.applied_control
        u, info = self.mpc.step(robot_state, humans, t, n_designated)
        x_rel, query = self.mpc.last_evaluation
        values = info.values
        if self._row_model is not None and query is not None:
            u_r = u if u_before is None else u_before  # H read at the control applied before this step
            n_designated = len(values) if n_designated is None else int(n_designated)
            values, rate = self._row_model.lead_values(values, info.grid_status,
                                                       np.ascontiguousarray(x_rel, dtype=float),
                                                       np.ascontiguousarray(query.gradient, dtype=float), u_r,
                                                       n_designated)
            info = replace(info, hji_rate=rate)
            query = replace(query, value=values)  # the avoidance acts on the pair of least V + lead min(0, H)
        unverified = bool((info.grid_status == UNVERIFIED).any())
        if not (unverified or critical_mask(values, info.grid_status, self.settings.eps).any()):
            return u, info
        robot = as_robot(robot_state)
        period = self.settings.period
        if unverified:
            avoid, mode = unverified_avoidance(self.value_function, x_rel, query, period), "unverified-avoid"
            self.mpc.count_unverified()
        else:
            avoid, mode = avoidance_input(self.value_function, x_rel, query, period=period), "avoid"
        if u_before is not None and self.slew_limit:
            self.mpc.set_applied_control(u_before)  # slew rate from the control applied last period
        cap = next_speed_cap(self._ux_face, self.settings, robot[3], info.grid_status)
        u = self.mpc.actuate(avoid, robot[3], slew=self.slew_limit, ux_cap=cap)
        self.mpc.set_applied_control(u)
        return u, replace(info, mode=mode, unverified_count=self.mpc.unverified_count)
