"""Hamilton-Jacobi-Isaacs reachability for the robot/human relative dynamics."""

from .game import GameSolution, hamiltonian, optimal_robot_input, solve_game, worst_case_human_input
from .grid import Grid
from .relative_dynamics import (human_state, relative_dynamics, relative_dynamics_scalar, relative_state,
                                terminal_value)
from .value_function import ValueFunction, ValueQuery

__all__ = ["relative_dynamics", "relative_dynamics_scalar", "relative_state", "human_state", "terminal_value",
           "Grid", "ValueFunction", "ValueQuery", "GameSolution", "solve_game", "worst_case_human_input",
           "optimal_robot_input", "hamiltonian"]
