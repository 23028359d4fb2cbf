"""Cost of one Hamiltonian sweep and of one solver step on a vehicle grid (default: the paper's).

    .venv/bin/python benchmarks/bench_hji_sweep.py [--preset paper] [--steps 6] [--repeat 5]

Prints medians of: one fused sweep (stencil + Hamiltonian + LF dissipation + RK stage) at first order and
at ENO2 over the y >= 0 half grid the build solves (``symmetry``), the pieces of a sweep (derivatives,
Hamiltonian, partial bounds) measured single-threaded on a slab of the grid, the time step dt, and the
projected wall time of a full solve (2 sweeps per RK2 step).
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import numba
import numpy as np

from weaving_cosim.reachability.build import PRESETS
from weaving_cosim.reachability.schemes import block_derivatives, stencil_tables
from weaving_cosim.reachability.solver import SolverSettings, boundary_codes, solve
from weaving_cosim.reachability.symmetry import MIRROR, half_grid
from weaving_cosim.reachability.vehicle_game import VehicleGame


def median_time(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--steps", type=int, default=6, help="solver steps timed per order")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    preset = PRESETS[args.preset]
    full, game = preset.grid, VehicleGame()
    grid = half_grid(full)
    t = time.perf_counter()
    table = game.table(grid)
    table_s = time.perf_counter() - t
    dyn = game.dynamics(grid, table)
    v0 = game.terminal_value(grid)
    row = {"preset": args.preset, "nodes": full.size, "solved_nodes": grid.size, "threads": numba.get_num_threads(), "table_s": round(table_s, 2)}
    for order in (1, 2):
        settings = SolverSettings(space_order=order, time_order=order, horizon=0.05, tol=None)
        warm = solve(grid, dyn, v0, settings, boundary=game.boundary(grid), reflection=MIRROR)  # compiles; evolves V for 0.05 s
        dt = warm.dt
        settings = SolverSettings(space_order=order, time_order=order, horizon=args.steps * dt, tol=None)
        r = solve(grid, dyn, warm.values, settings, boundary=game.boundary(grid), reflection=MIRROR)
        steps_3s = int(np.ceil(3.0 / dt))
        row[f"order{order}"] = {"dt_s": round(dt, 5), "sweep_median_s": round(r.sweep_time, 3),
                                "step_s": round(r.sweep_time * order, 3), "ns_per_solved_node_sweep": round(r.sweep_time / grid.size * 1e9, 1),
                                "projected_3s_solve_s": round(r.sweep_time * order * steps_3s, 0),
                                "projected_5s_solve_s": round(r.sweep_time * order * int(np.ceil(5.0 / dt)), 0)}
    # pieces, single-threaded, on the first two outer slabs of the evolved V
    v = warm.values.reshape(-1)
    m = grid.size // grid.shape[0]
    off, w, flags = (t.ravel() for t in stencil_tables(grid.shape, grid.strides,
                                                       boundary_codes(grid, game.boundary(grid)), MIRROR.axis))
    flip = MIRROR.flip_strides(grid)
    xs, ps, js, hs, al = np.empty((m, 7)), np.empty((m, 7)), np.empty((m, 7)), np.empty(m), np.empty((m, 7))
    numba.set_num_threads(1)
    pieces = {}
    for order in (1, 2):
        fn = lambda: block_derivatives(v, 0, m, False, np.zeros(7, dtype=np.int64), 1, np.asarray(grid.shape),
                                       grid.strides, grid.spacing, np.asarray(grid.lo), off, w, flags, MIRROR.axis, flip, order,
                                       xs, ps, js)
        fn()
        pieces[f"derivatives_order{order}_ns"] = round(median_time(fn, args.repeat) / m * 1e9, 1)
    dyn.hamiltonian(xs, ps, dyn.aux, hs)
    pieces["hamiltonian_ns"] = round(median_time(lambda: dyn.hamiltonian(xs, ps, dyn.aux, hs), args.repeat) / m * 1e9, 1)
    dyn.partials(xs, dyn.aux, al)
    pieces["partials_ns"] = round(median_time(lambda: dyn.partials(xs, dyn.aux, al), args.repeat) / m * 1e9, 1)
    row["single_thread_per_node"] = pieces
    row["peak_rss_gb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2, 2)
    print(json.dumps(row, indent=1))


if __name__ == "__main__":
    main()
