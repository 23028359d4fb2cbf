"""Kinematic closed loop of the planner: the robot follows each plan exactly (an ideal tracker) while a
caller-supplied human policy drives the human.  A harness for tests and demonstrations of planning
behaviour; the dynamic co-simulation (SUMO, MPC) lives in ``weaving_cosim.cosim``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .planner import InteractionPlanner
from ..road import WeavingRoad

HumanPolicy = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""(t, human (x, y, psi, v), robot (x, y, psi, Ux, Uy, r)) -> human state one step later."""


@dataclass(frozen=True)
class ClosedLoopLog:
    """Time series of a closed-loop run: t (N,), robot (N, 6) global, humans (N, H, 4) global, and the
    ``PlanInfo`` of every replan."""

    t: np.ndarray
    robot: np.ndarray
    humans: np.ndarray
    infos: tuple


def run_closed_loop(planner: InteractionPlanner, road: WeavingRoad, robot0, humans0, policies: list[HumanPolicy],
                    duration: float, dt: float = 0.1) -> ClosedLoopLog:
    """Step ``duration`` [s] at ``dt``: observe every step, replan when due, move the robot to the plan's
    sample at t + dt (pose, speed, yaw rate V kappa), and each human by its policy."""
    robot = np.asarray(robot0, dtype=float)
    humans = np.asarray(humans0, dtype=float).reshape(-1, 4)
    if len(policies) != len(humans):
        raise ValueError(f"need one policy per human: {len(policies)} policies for {len(humans)} humans")
    ts, rs, hs, infos = [], [], [], []
    n = int(round(duration / dt))
    for k in range(n + 1):
        t = k * dt
        ts.append(t)
        rs.append(robot.copy())
        hs.append(humans.copy())
        if k == n:
            break
        if planner.due(t):
            planner.plan(t, robot, humans, road)
            infos.append(planner.last_info)
        else:
            planner.observe(t, robot, humans, road)
        ref = planner.trajectory.sample(t + dt)
        new_humans = np.array([pol(t, h, robot) for pol, h in zip(policies, humans)]).reshape(-1, 4)
        robot = np.array([ref.x, ref.y, ref.heading, ref.v, 0.0, ref.v * ref.curvature])
        humans = new_humans
    return ClosedLoopLog(t=np.array(ts), robot=np.array(rs), humans=np.array(hs), infos=tuple(infos))
