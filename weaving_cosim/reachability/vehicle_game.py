"""The vehicle game of the paper on a grid: Hamiltonian tables, partial bounds and terminal value.

The robot's term h(q) = max_{delta, Fx} q . (dUx, dUy, dr), q = (p3, p4, p6), is the support function of
the achievable-acceleration set at the node's (Ux, Uy, r), which takes n_Ux n_Uy n_r distinct values on
the grid (729 on the paper's grid).  Without the steer terms the optimal steering is +-delta_max
(``game``), so h = max(h+, h-), h+- the support functions of the two steering branches (curves in Fx),
each convex and positively homogeneous (keeping the branches apart keeps the steering switch exact).
Each branch is tabulated per (Ux, Uy, r) over directions: a cube map with
``DIRECTION_RES`` x ``DIRECTION_RES`` squares per face; at every square corner q_c (a point on the cube's
surface) the table holds the certified upper values h_c >= h+-(q_c) of both branches and the maximiser
a_c of the better branch there (``game.fx_branch_and_bound``, certified over Fx).  A node evaluates the
four corners of its square:

    H_table(q) = max_c q . a_c              (achievable accelerations: H_table <= h(q), never optimistic)
    h(q) <= max_branch sum_c w_c h_c        (q / |q|_inf = sum_c w_c q_c, w_c >= 0 bilinear; sublinearity)

so the per-node error h - H_table is certified by the difference; ``RobotTable.gap`` holds its maximum
per unit |q| over a 9 x 9 sample of each square (concave in w, so the sample can slightly understate the
supremum).  That certificate is loose where h+- have kinks (flat pieces of a curve's hull, where the
maximiser jumps along the curve): about 0.47 per unit |q| on the paper's grid at ``DIRECTION_RES`` 12,
while the error measured against the branch and bound over 3000 random (cell, direction) pairs of the
paper's grid is 0 at the median, 0.019 per unit |q| at p99 and 0.078 at most (``tests/reachability/test_hji_vehicle.py``
checks <= 0.05).  Keeping only the better branch at each corner (instead of both) measured the same
errors and makes the lookup 4 dot products instead of 8.  With ``steer_terms=True`` both "branches" hold the sampled-steering
optimum of ``game.robot_input_kernel`` and the bound is not certified.

The human's term is the closed form of ``game.human_input_kernel``.  Partial bounds |dH/dp_i| <= |f_i|:
exact for the kinematic rows, omega_max + |r| for dpsi, a_max for dv_H, and h(+-e_i) for the robot's rows.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np
from numba import njit, prange

from ..vehicles.low_speed import NO_BLEND, low_speed_accel
from ..vehicles.params import X1, X1_HUMAN, HumanLimits, VehicleParams
from .game import GAP_TOL, fx_branch_and_bound, human_input_kernel, robot_input_kernel
from .grid import Grid
from .relative_dynamics import STATE, terminal_value
from .solver import Dynamics, sweep_kernel

DIRECTION_RES = 12
"""Squares per cube-map face edge of the robot tables."""
VELOCITY_AXES = (3, 5)
"""Ux and v_H: their faces get the Neumann (speed-saturation) boundary, see ``VehicleGame.boundary``."""


@njit(cache=True, inline="always")
def _face_direction(face, i, j, res):
    """Corner (i, j) of the cube-map face ``face`` = 2 axis + (negative side) as (q3, q4, q6)."""
    axis = face // 2
    q = np.zeros(3)
    q[axis] = 1.0 - 2.0 * (face % 2)
    q[(axis + 1) % 3] = -1.0 + 2.0 * i / res
    q[(axis + 2) % 3] = -1.0 + 2.0 * j / res
    return q


@njit(cache=True, parallel=True)
def build_tables(ux_axis, uy_axis, r_axis, deltas, p, delta_max, steer_terms, sample_steering, res, tol, ls):
    """(points, upper) of shape (n_cells, n_branch, 6, res + 1, res + 1[, 3]): per (Ux, Uy, r) cell and
    steering branch ``deltas[b]``, the maximiser over Fx at every cube-map corner and its certified upper
    value; with ``sample_steering`` every branch holds ``game.robot_input_kernel``'s sampled optimum.  ``ls``:
    the packed low-speed blend of the accelerations (``vehicles.low_speed``; ``NO_BLEND``: none)."""
    nv, nr, nb = uy_axis.shape[0], r_axis.shape[0], deltas.shape[0]
    ncell = ux_axis.shape[0] * nv * nr
    points = np.empty((ncell, nb, 6, res + 1, res + 1, 3))
    upper = np.empty((ncell, nb, 6, res + 1, res + 1))
    for cc in prange(ncell):
        c = np.int64(cc)
        ux, uy, r = ux_axis[c // (nv * nr)], uy_axis[(c // nr) % nv], r_axis[c % nr]
        for face in range(6):
            for i in range(res + 1):
                for j in range(res + 1):
                    q = _face_direction(face, i, j, res)
                    scale = tol * (abs(q[0]) + abs(q[1]) + abs(q[2]))
                    for b in range(nb):
                        if sample_steering:
                            delta, fx, val, gap = robot_input_kernel(q[0], q[1], q[2], ux, uy, r, p, delta_max,
                                                                     steer_terms, scale, ls)
                        else:
                            delta = deltas[b]
                            fx, val, gap = fx_branch_and_bound(q[0], q[1], q[2], ux, uy, r, delta, p, steer_terms,
                                                               scale, ls)
                        a = low_speed_accel(ux, uy, r, delta, fx, p, steer_terms, ls)
                        points[c, b, face, i, j, 0], points[c, b, face, i, j, 1], points[c, b, face, i, j, 2] = a
                        upper[c, b, face, i, j] = q[0] * a[0] + q[1] * a[1] + q[2] * a[2] + gap
    return points, upper


@njit(cache=True, parallel=True)
def _better_branch(points, res):
    """(n_cells, 6, res + 1, res + 1, 3): at each corner q_c the branch maximiser with the larger q_c . a."""
    ncell = points.shape[0]
    best = np.empty((ncell, 6, res + 1, res + 1, 3))
    for cc in prange(ncell):
        c = np.int64(cc)
        for face in range(6):
            for i in range(res + 1):
                for j in range(res + 1):
                    q = _face_direction(face, i, j, res)
                    a0, a1 = points[c, 0, face, i, j], points[c, 1, face, i, j]
                    pick = a0 if q[0] * a0[0] + q[1] * a0[1] + q[2] * a0[2] >= q[0] * a1[0] + q[1] * a1[1] + q[2] * a1[2] else a1
                    best[c, face, i, j, :] = pick
    return best


@njit(cache=True, parallel=True)
def table_gap(points, upper, res):
    """Max over cells, squares and a 9 x 9 sample of bilinear weights of the certified error per unit |q|
    (``points`` the corner maximisers, ``upper`` the per-branch upper values)."""
    ncell = points.shape[0]
    worst = np.zeros(ncell)
    for cc in prange(ncell):
        c = np.int64(cc)
        for face in range(6):
            for i in range(res):
                for j in range(res):
                    for si in range(9):
                        for sj in range(9):
                            s, t = si / 8.0, sj / 8.0
                            w = ((1 - s) * (1 - t), s * (1 - t), (1 - s) * t, s * t)
                            q = (w[0] * _face_direction(face, i, j, res) + w[1] * _face_direction(face, i + 1, j, res)
                                 + w[2] * _face_direction(face, i, j + 1, res)
                                 + w[3] * _face_direction(face, i + 1, j + 1, res))
                            up = -math.inf
                            low = -math.inf
                            for b in range(upper.shape[1]):
                                up = max(up, w[0] * upper[c, b, face, i, j] + w[1] * upper[c, b, face, i + 1, j]
                                         + w[2] * upper[c, b, face, i, j + 1] + w[3] * upper[c, b, face, i + 1, j + 1])
                            for di in range(2):
                                for dj in range(2):
                                    a = points[c, face, i + di, j + dj]
                                    low = max(low, q[0] * a[0] + q[1] * a[1] + q[2] * a[2])
                            worst[c] = max(worst[c], (up - low) / math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2))
    return worst


@njit(cache=True, inline="always")
def robot_support(q0, q1, q2, points, c, res):
    """Tabulated max q . a over the four corners of the cube-map square containing q = (p3, p4, p6)."""
    b0, b1, b2 = abs(q0), abs(q1), abs(q2)
    if b0 >= b1 and b0 >= b2:
        axis, big, e1, e2, lead = 0, b0, q1, q2, q0
    elif b1 >= b2:
        axis, big, e1, e2, lead = 1, b1, q2, q0, q1
    else:
        axis, big, e1, e2, lead = 2, b2, q0, q1, q2
    if big == 0.0:
        return 0.0
    face = 2 * axis + (1 if lead < 0.0 else 0)
    s = (e1 / big + 1.0) * 0.5 * res
    t = (e2 / big + 1.0) * 0.5 * res
    i0 = min(int(s), res - 1)
    j0 = min(int(t), res - 1)
    best = -math.inf
    for i in range(i0, i0 + 2):
        for j in range(j0, j0 + 2):
            best = max(best, q0 * points[c, face, i, j, 0] + q1 * points[c, face, i, j, 1] + q2 * points[c, face, i, j, 2])
    return best


@dataclass(frozen=True)
class RobotTable:
    """Cube-map tables of the robot's support function per (Ux, Uy, r); cell c = (iUx n_Uy + iUy) n_r + ir."""

    points: np.ndarray
    """(n_cells, 6, res + 1, res + 1, 3) maximisers (dUx, dUy, dr) of the better branch at the square corners."""
    upper: np.ndarray
    """(n_cells, n_branch, 6, res + 1, res + 1) certified upper values h_c (2 branches in 7-D, 1 in 8-D)."""
    bounds: np.ndarray
    """(n_cells, 3) bounds on |dUx|, |dUy|, |dr| over the achievable set (partial bounds)."""
    gap: np.ndarray
    """(n_cells,) error bound of the table per unit |q| (see the module doc)."""
    certified: bool
    """False with steer_terms (steering sampled)."""

    @property
    def res(self) -> int:
        return self.points.shape[2] - 1


def robot_table(ux_axis, uy_axis, r_axis, params: VehicleParams = X1, steer_terms: bool = False,
                res: int = DIRECTION_RES) -> RobotTable:
    """Build the tables for every (Ux, Uy, r) of the given axes (see the module doc)."""
    ux_axis, uy_axis, r_axis = check_table_inputs(ux_axis, uy_axis, r_axis, res=res)
    branches = np.array([params.delta_max, -params.delta_max])
    points, upper = build_tables(ux_axis, uy_axis, r_axis, branches, params.packed(), float(params.delta_max),
                                 bool(steer_terms), bool(steer_terms), int(res), GAP_TOL, NO_BLEND)
    best = _better_branch(points, int(res))
    return RobotTable(best, upper, support_bounds(upper), table_gap(best, upper, int(res)), not steer_terms)


def check_table_inputs(*axes, res: int, standstill: bool = False) -> tuple[np.ndarray, ...]:
    """The table axes as contiguous float64 after checking ``res`` and the first one, Ux: > 0, or >= 0 with
    ``standstill`` (the low-speed form, kinematic at a standstill)."""
    axes = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in axes)
    if not ((axes[0] >= 0).all() if standstill else (axes[0] > 0).all()):
        raise ValueError(f"robot tables need Ux {'>=' if standstill else '>'} 0 m/s, got min {axes[0].min()}")
    if res < 2 or res % 2:
        raise ValueError(f"res must be an even integer >= 2, got {res!r}")
    return axes


def support_bounds(upper: np.ndarray) -> np.ndarray:
    """(n_cells, 3) bounds on |dUx|, |dUy|, |dr|: the face centres of the cube map are +-e_i, and h(+-e_i)
    over all branches bounds |accel_i|."""
    mid = (upper.shape[-1] - 1) // 2
    top = upper.max(axis=1)
    return np.stack([np.maximum(top[:, 2 * i, mid, mid], top[:, 2 * i + 1, mid, mid]) for i in range(3)], -1)


@njit(cache=True, inline="always")
def cell_index(x, info):
    """Table cell of the node with coordinates x; info = (lo, 1 / h, n) for Ux, Uy, r, then (lo, 1 / h) for psi."""
    iu = int(math.floor((x[3] - info[0]) * info[1] + 0.5))
    iv = int(math.floor((x[4] - info[3]) * info[4] + 0.5))
    ir = int(math.floor((x[6] - info[6]) * info[7] + 0.5))
    return (iu * int(info[5]) + iv) * int(info[8]) + ir


@njit(cache=True, inline="always")
def _psi_trig(psi, info, trig):
    """(cos psi, sin psi) of a node's psi_rel from the per-node-row table ``trig``."""
    ip = int(math.floor((psi - info[9]) * info[10] + 0.5))
    return trig[ip, 0], trig[ip, 1]


@njit(cache=True, inline="always")
def kinematic_human_term(x, p, k, lim, info, trig):
    """The robot-independent part of H at node k: p0 dx_rel + p1 dy_rel - p2 r + min_uH (p2 omega + p5 a)."""
    xr, yr, psi, ux, uy, vh, r = x[k, 0], x[k, 1], x[k, 2], x[k, 3], x[k, 4], x[k, 5], x[k, 6]
    cp, sp = _psi_trig(psi, info, trig)
    h = p[k, 0] * (vh * cp - ux + yr * r) + p[k, 1] * (vh * sp - uy - xr * r) - p[k, 2] * r
    omega, a = human_input_kernel(p[k, 2], p[k, 5], vh, lim)
    return h + p[k, 2] * omega + p[k, 5] * a


@njit(cache=True, inline="always")
def fill_partials(x, k, c, lim, info, bounds, trig, out):
    """Partial bounds of the 7 relative-dynamics rows at node k (robot rows from table cell c)."""
    xr, yr, psi, ux, uy, vh, r = x[k, 0], x[k, 1], x[k, 2], x[k, 3], x[k, 4], x[k, 5], x[k, 6]
    v = max(vh, 1e-6)
    cp, sp = _psi_trig(psi, info, trig)
    out[k, 0] = abs(vh * cp - ux + yr * r)
    out[k, 1] = abs(vh * sp - uy - xr * r)
    out[k, 2] = min(lim[3] * v, lim[0] / v) + abs(r)
    out[k, 3] = bounds[c, 0]
    out[k, 4] = bounds[c, 1]
    out[k, 5] = lim[0]
    out[k, 6] = bounds[c, 2]


@njit(cache=True, fastmath=True)
def vehicle_hamiltonian(x, p, aux, out):
    """H at grid nodes: kinematics + closed-form human minimum + tabulated robot maximum."""
    lim, info, points, trig = aux[0], aux[1], aux[2], aux[4]
    res = points.shape[2] - 1
    for k in range(x.shape[0]):
        h = kinematic_human_term(x, p, k, lim, info, trig)
        out[k] = h + robot_support(p[k, 3], p[k, 4], p[k, 6], points, cell_index(x[k], info), res)


@njit(cache=True, fastmath=True)
def vehicle_partials(x, aux, out):
    lim, info, bounds, trig = aux[0], aux[1], aux[3], aux[4]
    for k in range(x.shape[0]):
        fill_partials(x, k, cell_index(x[k], info), lim, info, bounds, trig, out)


@njit(cache=True, parallel=True, fastmath=True)
def vehicle_sweep(v, base, out, c_base, c_new, dt, data, aux):
    sweep_kernel(v, base, out, c_base, c_new, dt, data, vehicle_hamiltonian, vehicle_partials, aux)


@dataclass(frozen=True)
class VehicleGame:
    """The paper's game: robot X1 (bicycle, Fiala tires) maximises, human (unicycle) minimises."""

    params: VehicleParams = X1
    human_limits: HumanLimits = X1_HUMAN
    steer_terms: bool = False
    human_size: VehicleParams = X1
    """Vehicle whose length and width give the human's bounding box."""

    name: ClassVar[str] = "vehicle"
    state: ClassVar[tuple[str, ...]] = STATE
    """The grid's axes."""

    @property
    def ndim(self) -> int:
        return len(self.state)

    @property
    def standstill(self) -> bool:
        """Whether the robot's model holds down to Ux = 0 (a low-speed form; the dynamic bicycle's slip angles
        divide by Ux)."""
        return False

    def check_grid(self, grid: Grid) -> None:
        if grid.ndim != self.ndim:
            raise ValueError(f"the {self.name} game needs a {self.ndim}-D grid {self.state}, got {grid.ndim} axes")
        if self.standstill:
            if grid.lo[3] < 0:
                raise ValueError(f"the {self.name} grid needs Ux >= 0 m/s (the robot does not reverse), got lo "
                                 f"{grid.lo[3]}")
        elif grid.lo[3] <= 0:
            raise ValueError(f"the vehicle grid needs Ux > 0 m/s (slip angles divide by it), got lo {grid.lo[3]}")
        if grid.lo[5] < 0:
            raise ValueError(f"the vehicle grid needs v_H >= 0 m/s, got lo {grid.lo[5]}")
        if any(grid.periodic):
            raise ValueError("the vehicle grid has no periodic axes (psi_rel spans less than 2 pi)")

    def table(self, grid: Grid) -> RobotTable:
        self.check_grid(grid)
        return robot_table(grid.axis(3), grid.axis(4), grid.axis(6), self.params, self.steer_terms)

    @staticmethod
    def grid_info(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
        """(info, trig) for ``cell_index`` / ``_psi_trig``: (lo, 1 / h, n) of Ux, Uy, r, (lo, 1 / h) of psi_rel,
        and (cos, sin) of every psi_rel node."""
        h = grid.spacing
        info = np.array([grid.lo[3], 1 / h[3], grid.shape[3], grid.lo[4], 1 / h[4], grid.shape[4], grid.lo[6], 1 / h[6],
                         grid.shape[6], grid.lo[2], 1 / h[2]], dtype=np.float64)
        psi = grid.axis(2)
        return info, np.ascontiguousarray(np.stack([np.cos(psi), np.sin(psi)], -1))

    def dynamics(self, grid: Grid, table: RobotTable | None = None) -> Dynamics:
        table = self.table(grid) if table is None else table
        info, trig = self.grid_info(grid)
        aux = (self.human_limits.packed(), info, table.points, table.bounds, trig)
        return Dynamics("vehicle", vehicle_hamiltonian, vehicle_partials, aux, self.description(), vehicle_sweep)

    def description(self) -> dict:
        return {"name": self.name, "params": asdict(self.params), "human_limits": asdict(self.human_limits),
                "steer_terms": bool(self.steer_terms), "human_size": [self.human_size.length, self.human_size.width]}

    def terminal_value(self, grid: Grid) -> np.ndarray:
        """Signed distance between the bounding boxes at every node, float32."""
        self.check_grid(grid)
        pose = np.stack(np.meshgrid(grid.axis(0), grid.axis(1), grid.axis(2), indexing="ij"), -1)
        sd = terminal_value(np.concatenate([pose, np.ones(pose.shape[:-1] + (4,))], -1), self.params, self.human_size)
        return np.ascontiguousarray(np.broadcast_to(sd.reshape(sd.shape + (1,) * (grid.ndim - 3)), grid.shape),
                                    dtype=np.float32)

    @staticmethod
    def boundary(grid: Grid) -> tuple[str, ...]:
        """Linear extrapolation on every axis except the speed axes Ux and v_H, whose faces are Neumann
        (zero normal slope: the speed saturates at the box).  Outward flow through a speed face then reads
        the face's own value instead of an extrapolated slope, so the faces cannot run V down into
        invented unsafe states (plain extrapolation there gave V ~ -11 on the paper's grid, far below
        min V0 ~ -3); with it the first-order scheme is monotone and V >= min V0 holds everywhere.  ENO2 is
        not monotone (V dipped 0.13 below min V0 at the medium grid's faces); the solver's tube clip
        V >= min V0 (a property of the exact tube) removes that."""
        return tuple("neumann" if i in VELOCITY_AXES else "extrapolate" for i in range(grid.ndim))
