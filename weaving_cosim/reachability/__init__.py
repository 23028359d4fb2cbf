"""Hamilton-Jacobi-Isaacs reachability for the robot/human relative dynamics."""

from .relative_dynamics import (human_state, relative_dynamics, relative_dynamics_scalar, relative_state,
                                terminal_value)

__all__ = ["relative_dynamics", "relative_dynamics_scalar", "relative_state", "human_state", "terminal_value"]
