"""The slew-aware vehicle game: 8 states, the robot's steering angle delta among them (issue 13).

x = (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r, delta), u_R = (delta_dot, Fx), u_H = (omega, a):
the 7-D relative dynamics (``relative_dynamics``, the paper's eq. (4)) at the state's steering angle, and
d(delta)/dt = delta_dot with |delta_dot| <= delta_rate_max (``VehicleParams``) and delta kept in
[-delta_max, delta_max]: at the face delta = +delta_max only delta_dot <= 0 is admissible, at -delta_max
only delta_dot >= 0 (the paper's first limitation, section "Discussion": the 7-D game lets the robot
steer instantly).  Same terminal value and human as ``vehicle_game``.  H separates:

    H = (kinematics + human minimum, as in 7-D) + max_Fx q . a(Ux, Uy, r, delta, Fx) + max_delta_dot p7 delta_dot,

q = (p3, p4, p6).  The Fx maximum is a 1-D problem at the node's delta: a cube-map table per
(Ux, Uy, r, delta) cell with one steering branch (``vehicle_game.build_tables`` at delta fixed, certified
over Fx by ``game.fx_branch_and_bound``, also with the steer terms), looked up like the 7-D table
(``vehicle_game.robot_support``).  delta_dot enters linearly: delta_dot* = +-delta_rate_max on the sign
of p7 (0 where that would leave the box), so the term is rate max(p7, 0) below the upper face plus
rate max(-p7, 0) above the lower face.  Partial bound of the delta row: delta_rate_max.  Linear
extrapolation at the delta faces keeps the upwind side there (the admissible flow points inwards).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from ..vehicles.low_speed import LowSpeedSettings, packed_blend
from ..vehicles.params import X1, X1_HUMAN, HumanLimits, VehicleParams
from .game import GAP_TOL, GameSolution, fx_branch_and_bound, game_batches, game_solution, human_input_kernel
from .grid import Grid
from .relative_dynamics import STATE, relative_dynamics_scalar
from .solver import Dynamics, sweep_kernel
from .vehicle_game import (DIRECTION_RES, RobotTable, VehicleGame, build_tables, cell_index, check_table_inputs,
                           fill_partials, kinematic_human_term, robot_support, support_bounds, table_gap)

SLEW_STATE = STATE + ("delta",)
DELTA_AXIS = 7
FACE_TOL = 1e-9
"""A state within this [rad] of +-delta_max is at the steering face (no outward slew)."""


def slew_robot_table(ux_axis, uy_axis, r_axis, delta_axis, params: VehicleParams = X1, steer_terms: bool = False,
                     res: int = DIRECTION_RES, low_speed: LowSpeedSettings | None = None) -> RobotTable:
    """Cube-map tables of max_Fx q . a at fixed delta per (Ux, Uy, r, delta) cell, cell index
    ((iUx n_Uy + iUy) n_r + ir) n_delta + idelta (the 7-D cell times n_delta plus the delta index); a with
    ``low_speed`` is the blended model's (``vehicles.low_speed``; then Ux may start at 0)."""
    ux_axis, uy_axis, r_axis, delta_axis = check_table_inputs(ux_axis, uy_axis, r_axis, delta_axis, res=res,
                                                              standstill=low_speed is not None)
    if np.abs(delta_axis).max() > params.delta_max * (1 + 1e-9):
        raise ValueError(f"steering nodes must lie within +-delta_max = {params.delta_max:.4f} rad, got "
                         f"[{delta_axis.min()}, {delta_axis.max()}]")
    points, upper = build_tables(ux_axis, uy_axis, r_axis, delta_axis, params.packed(), float(params.delta_max),
                                 bool(steer_terms), False, int(res), GAP_TOL, packed_blend(low_speed))
    n7, nd = points.shape[:2]
    bounds = np.repeat(support_bounds(upper), nd, axis=0)  # over every steering node: the 7-D game's bounds
    points = np.ascontiguousarray(points.reshape((n7 * nd,) + points.shape[2:]))
    upper = np.ascontiguousarray(upper.reshape((n7 * nd, 1) + upper.shape[2:]))
    return RobotTable(points, upper, bounds, table_gap(points, upper, int(res)), True)


@njit(cache=True, inline="always")
def _slew_cell(x, info):
    """Table cell and steering index of the node with coordinates x (``SlewGame.dynamics``' info)."""
    idelta = int(math.floor((x[DELTA_AXIS] - info[11]) * info[12] + 0.5))
    return cell_index(x, info) * int(info[13]) + idelta, idelta


@njit(cache=True, inline="always")
def steering_term(p7, idelta, n_delta, rate):
    """max p7 delta_dot over the admissible rates: [-rate, rate] inside, no outward rate at a face."""
    up = rate if idelta < n_delta - 1 else 0.0
    down = rate if idelta > 0 else 0.0
    return max(p7 * up, -p7 * down)


@njit(cache=True, fastmath=True)
def slew_hamiltonian(x, p, aux, out):
    """H at the 8-D grid nodes (module doc)."""
    lim, info, points, trig, rate = aux[0], aux[1], aux[2], aux[4], aux[5]
    res = points.shape[2] - 1
    n_delta = int(info[13])
    for k in range(x.shape[0]):
        c, idelta = _slew_cell(x[k], info)
        h = kinematic_human_term(x, p, k, lim, info, trig)
        h += robot_support(p[k, 3], p[k, 4], p[k, 6], points, c, res)
        out[k] = h + steering_term(p[k, 7], idelta, n_delta, rate)


@njit(cache=True, fastmath=True)
def slew_partials(x, aux, out):
    lim, info, bounds, trig, rate = aux[0], aux[1], aux[3], aux[4], aux[5]
    for k in range(x.shape[0]):
        c, _ = _slew_cell(x[k], info)
        fill_partials(x, k, c, lim, info, bounds, trig, out)
        out[k, DELTA_AXIS] = rate


@njit(cache=True, parallel=True, fastmath=True)
def slew_sweep(v, base, out, c_base, c_new, dt, data, aux):
    sweep_kernel(v, base, out, c_base, c_new, dt, data, slew_hamiltonian, slew_partials, aux)


@dataclass(frozen=True)
class SlewGame(VehicleGame):
    """The 8-D game: the paper's game with the steering angle as a state and its slew rate as the
    robot's input (``params.delta_rate_max``); the fields of ``VehicleGame`` and ``low_speed``."""

    low_speed: LowSpeedSettings | None = None
    """The robot's accelerations in the plant's low-speed form (``vehicles.low_speed``: kinematic below
    v_kin, blended up to v_dyn), so the grid's Ux axis may start at 0; None: the dynamic bicycle (Ux > 0)."""

    name = "slew"
    state = SLEW_STATE

    @property
    def standstill(self) -> bool:
        return self.low_speed is not None

    def description(self) -> dict:
        out = super().description()
        if self.low_speed is not None:
            out["low_speed"] = asdict(self.low_speed)
        return out

    def check_grid(self, grid: Grid) -> None:
        super().check_grid(grid)
        d = self.params.delta_max
        if not np.allclose([grid.lo[DELTA_AXIS], grid.hi[DELTA_AXIS]], [-d, d], rtol=0.0, atol=1e-9 * d):
            raise ValueError(f"the slew grid's delta axis [{grid.lo[DELTA_AXIS]}, {grid.hi[DELTA_AXIS]}] must span "
                             f"the steering range +-delta_max = +-{d:.4f} rad (its faces are the steering limits)")

    def table(self, grid: Grid) -> RobotTable:
        self.check_grid(grid)
        return slew_robot_table(grid.axis(3), grid.axis(4), grid.axis(6), grid.axis(DELTA_AXIS), self.params,
                                self.steer_terms, low_speed=self.low_speed)

    def dynamics(self, grid: Grid, table: RobotTable | None = None) -> Dynamics:
        table = self.table(grid) if table is None else table
        info, trig = self.grid_info(grid)
        h = grid.spacing[DELTA_AXIS]
        info = np.concatenate([info, [grid.lo[DELTA_AXIS], 1 / h, grid.shape[DELTA_AXIS]]])
        aux = (self.human_limits.packed(), info, table.points, table.bounds, trig, float(self.params.delta_rate_max))
        return Dynamics(self.name, slew_hamiltonian, slew_partials, aux, self.description(), slew_sweep)


# ------------------------------------------------------------------------------------------ point-wise
@njit(cache=True)
def slew_input_kernel(g, x, p, delta_max, rate, steer_terms, tol, ls):
    """(delta_dot*, Fx*, Fx objective, gap) at one state ``x`` (8,) for the gradient ``g`` (8,): bang-bang
    slew on sign(g7) (0 at a face for an outward sign), ``fx_branch_and_bound`` at the state's delta
    (clipped to +-delta_max)."""
    delta = min(max(x[7], -delta_max), delta_max)
    scale = tol * (abs(g[3]) + abs(g[4]) + abs(g[6]))
    fx, val, gap = fx_branch_and_bound(g[3], g[4], g[6], x[3], x[4], x[6], delta, p, steer_terms, scale, ls)
    rate_dot = 0.0
    if g[7] > 0.0 and delta < delta_max - FACE_TOL:
        rate_dot = rate
    elif g[7] < 0.0 and delta > -delta_max + FACE_TOL:
        rate_dot = -rate
    return rate_dot, fx, val, gap


@njit(cache=True)
def _slew_game_kernel(g, x, p, lim, delta_max, rate, steer_terms, tol, ls):
    n = max(g.shape[0], x.shape[0])
    out = np.empty((n, 6))  # delta_dot, fx, omega, a, H, gap
    for k in range(n):
        gi = g[k if g.shape[0] > 1 else 0]
        xj = x[k if x.shape[0] > 1 else 0]
        delta_dot, fx, _, gap = slew_input_kernel(gi, xj, p, delta_max, rate, steer_terms, tol, ls)
        omega, a = human_input_kernel(gi[2], gi[5], xj[5], lim)
        delta = min(max(xj[7], -delta_max), delta_max)
        f = relative_dynamics_scalar(xj[0], xj[1], xj[2], xj[3], xj[4], xj[5], xj[6], delta, fx, omega, a, p,
                                     steer_terms, ls)
        h = gi[7] * delta_dot
        for c in range(7):
            h += gi[c] * f[c]
        out[k, 0], out[k, 1], out[k, 2], out[k, 3], out[k, 4], out[k, 5] = delta_dot, fx, omega, a, h, gap
    return out


def solve_slew_game(grad, x, params: VehicleParams = X1, limits: HumanLimits = X1_HUMAN, steer_terms: bool = False,
                    tol: float = GAP_TOL, low_speed: LowSpeedSettings | None = None) -> GameSolution:
    """Saddle point of the 8-D game at (grad V, x) pairs (..., 8), broadcasting: robot (delta_dot [rad/s],
    Fx [N]), human (omega, a), H = grad . f8 and the certified Fx gap; ``low_speed``: the game's low-speed
    form (``SlewGame.low_speed``; then Ux >= 0, else Ux > 0)."""
    lead, gf, xf = game_batches(grad, x, params, limits, tol, 8,
                                "slew state (x_rel, y_rel, psi_rel, Ux, Uy, v_H, r, delta)",
                                standstill=low_speed is not None)
    out = _slew_game_kernel(gf, xf, params.packed(), limits.packed(), float(params.delta_max),
                            float(params.delta_rate_max), bool(steer_terms), float(tol), packed_blend(low_speed))
    return game_solution(out, lead, gf.shape[0] == 1 and xf.shape[0] == 1)

def slew_optimal_robot_input(grad, x, params: VehicleParams = X1, steer_terms: bool = False,
                             low_speed: LowSpeedSettings | None = None) -> np.ndarray:
    """u_R* = (delta_dot, Fx) (..., 2) of the 8-D game (the human's term does not depend on u_R)."""
    return solve_slew_game(grad, x, params, steer_terms=steer_terms, low_speed=low_speed).robot


def slew_worst_case_human_input(grad, x, limits: HumanLimits = X1_HUMAN) -> np.ndarray:
    """u_H* = (omega, a) (..., 2) of the 8-D game: the 7-D game's (it reads grad[2], grad[5], v_H only)."""
    return solve_slew_game(grad, x, limits=limits).human

