"""Hamilton-Jacobi-Isaacs reachability for the robot/human relative dynamics.

Relative dynamics and terminal value, the grid, level-set solver and schemes, the vehicle game (``game``,
``vehicle_game``), the cached build (``build``, ``cache_file``) and the value function (``value_function``:
``ValueFunction``, ``ValueQuery`` and the ``ValueFunctionLike`` protocol the controllers type against);
``analytic`` holds the ``AnalyticValueFunction`` stand-in and ``systems`` the solver's test systems;
``bands`` (speed-band presets), ``banded`` (``BandedValueFunction``, band switching with hysteresis) and
``band_build`` (band builds as parallel tasks, ``load_band_set``) carry the games to highway speeds.
"""

from .band_build import build_band_set, load_band_set
from .banded import BandedValueFunction
from .bands import BAND_SETS
from .build import (PRESETS, build_value_function, cache_path, load_value_function, open_value_function, slew_grid,
                    vehicle_grid)
from .game import GameSolution, hamiltonian, optimal_robot_input, solve_game, worst_case_human_input
from .grid import Grid
from .relative_dynamics import (human_state, relative_dynamics, relative_dynamics_scalar, relative_state,
                                terminal_value)
from .slew_game import SlewGame, slew_optimal_robot_input, slew_worst_case_human_input, solve_slew_game
from .solver import Dynamics, SolveResult, SolverSettings, solve
from .symmetry import asymmetry
from .value_function import ValueFunction, ValueFunctionLike, ValueQuery
from .vehicle_game import VehicleGame

__all__ = ["relative_dynamics", "relative_dynamics_scalar", "relative_state", "human_state", "terminal_value",
           "Grid", "ValueFunction", "ValueFunctionLike", "ValueQuery", "GameSolution", "solve_game", "worst_case_human_input",
           "optimal_robot_input", "hamiltonian", "SolverSettings", "SolveResult", "Dynamics", "solve",
           "VehicleGame", "PRESETS", "vehicle_grid", "build_value_function", "load_value_function", "cache_path",
           "asymmetry", "SlewGame", "solve_slew_game", "slew_optimal_robot_input", "slew_worst_case_human_input",
           "slew_grid", "open_value_function", "BAND_SETS", "BandedValueFunction", "build_band_set", "load_band_set"]
