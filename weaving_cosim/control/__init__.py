"""Trajectory tracking control: nominal trajectory, MPC (OSQP) with the HJI safety constraint, baselines."""

from .closed_loop import ClosedLoopResult, simulate_closed_loop
from .inputs import avoidance_input, evaluate_humans
from .mpc import SafeMPC, TrackingMPC
from .settings import MPCSettings, node_times
from .step_info import StepInfo
from .switching import SwitchingController
from .trajectory import NominalTrajectory, Projection, TrajectorySample

__all__ = ["NominalTrajectory", "TrajectorySample", "Projection", "MPCSettings", "node_times", "TrackingMPC",
           "SafeMPC", "SwitchingController", "StepInfo", "evaluate_humans", "avoidance_input",
           "simulate_closed_loop", "ClosedLoopResult"]
