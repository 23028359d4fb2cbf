"""``StepInfo``: what one controller step did (the controllers' ``step`` returns it beside the control)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..reachability.off_grid import IN_GRID


@dataclass(frozen=True)
class StepInfo:
    """What one controller step did (times in s)."""

    mode: str
    """"mpc" (QP solution), "hold" (fault: previous control kept), "fallback-brake", "fallback-avoid",
    "avoid" (switching controller's optimal avoidance input), "unverified-avoid" (a human off the grid
    beyond the trust margin: ``inputs.unverified_avoidance``)."""
    status: str
    """OSQP status ("not solved" if the QP was skipped)."""
    iterations: int
    values: np.ndarray
    """V(x_rel) per human (NaN without a value function; off the grid: ``reachability.off_grid``)."""
    grid_status: np.ndarray
    """Per human: ``reachability.off_grid`` status code (in grid, far, clamped, unverified; -1 without a
    value function)."""
    constrained: np.ndarray
    """Per human: HJI rows were added this step."""
    n_constraint_rows: int
    hji_slack: np.ndarray
    """Per human: largest sigma_HJI of its rows (0 if unconstrained)."""
    hji_shortfall: np.ndarray
    """Per human: how far -b exceeded the best M u_j the actuators can reach (the row was capped there)."""
    hji_rate: np.ndarray
    """Per human: the best dV/dt [m/s] the robot can reach within one period against the worst-case human
    (``safety.best_rate_kernel``), read by the look-ahead trigger (``MPCSettings.hji_lead``); NaN where not
    read (hji_lead 0, V not usable)."""
    env_slack: float
    """Largest envelope slack over the horizon."""
    failures: int
    """Consecutive faults up to and including this step."""
    failure_count: int
    fallback_count: int
    """Steps so far that applied a fallback."""
    unverified_count: int
    """Steps so far that applied the unverified-human fallback ("unverified-avoid")."""
    reference_extended: bool
    """The horizon ran past the end (or start) of the nominal trajectory (held last sample)."""
    reference_time: float
    """Time [s] on the nominal trajectory this step tracked: t, or with a re-timed reference
    (``TrackingMPC.set_reference(retime=True)``) the time of the robot's projection onto it."""
    tracking_errors: tuple
    """(ds [m], e [m], dpsi [rad]) at this step."""
    linearise_time: float
    safety_time: float
    update_time: float
    solve_time: float
    total_time: float

    @property
    def in_grid(self) -> np.ndarray:
        """Per human: inside the value function's grid (False without a value function)."""
        return self.grid_status == IN_GRID

    @property
    def out_of_grid(self) -> np.ndarray:
        """Per human: outside the value function's grid."""
        return ~self.in_grid
