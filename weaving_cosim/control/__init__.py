"""Trajectory tracking control: nominal trajectory, MPC (OSQP) with the HJI safety constraint, baselines."""

from .closed_loop import ClosedLoopResult, simulate_closed_loop
from .mpc import SafeMPC, StepInfo, SwitchingController, TrackingMPC, avoidance_input, evaluate_humans
from .settings import MPCSettings, node_times
from .trajectory import NominalTrajectory, Projection, TrajectorySample

__all__ = ["NominalTrajectory", "TrajectorySample", "Projection", "MPCSettings", "node_times", "TrackingMPC",
           "SafeMPC", "SwitchingController", "StepInfo", "evaluate_humans", "avoidance_input",
           "simulate_closed_loop", "ClosedLoopResult"]
