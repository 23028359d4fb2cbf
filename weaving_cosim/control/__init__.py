"""Trajectory tracking control: nominal trajectory, MPC (OSQP) with the HJI safety constraint, baselines."""

from .trajectory import NominalTrajectory, Projection, TrajectorySample

__all__ = ["NominalTrajectory", "TrajectorySample", "Projection"]
