"""Discretisation error of V in straight chases (BENCHMARKS.md, "The straight chase").

    .venv/bin/python benchmarks/bench_hji_chase_error.py [--value-file FILE] [--horizon 3]

The straight chase (``reachability.systems.chase``: two aligned cars in one lane, the robot's and the human's
straight-line limits, exact tube from the dominant strategies) solved by the project's solver (ENO2/RK2,
local Lax-Friedrichs, to ``--horizon`` s) on the shipped spacing (13 x 11 x 11: 2.5 m on x_rel, 1.2 m/s on
Ux and v_H, as ``slew-speed-stop``) and on 2, 4 and 8 times finer grids.  Per grid, V - exact (> 0: V
overstates the distance, the unsafe direction) near the boundary (-0.5 < exact < 1.5 m):
- ``nodes``: at the nodes, all and per region (``behind``: human behind, x_rel < 0; ``scenario``: behind at
  the acceptance sweep's speeds, Ux and v_H >= 4.8 m/s, and |x_rel| <= 10 m);
- ``between``: the multilinear interpolant at ``--n`` random states of the same box.
With ``--value-file`` (an 8-D standstill V, e.g. ``slew-speed-stop``'s) the same at its own slab y_rel =
psi_rel = Uy = r = delta = 0 over the chase nodes of the 13 x 11 x 11 grid.  That V may legitimately read
more (the robot can swerve), so only its excess over the 1-D solve's reading at the same nodes is a bound.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from weaving_cosim.reachability import ValueFunction
from weaving_cosim.reachability.solver import SolverSettings, solve
from weaving_cosim.reachability.systems.chase import BOUNDARY, ChaseGame, chase_grid

SHAPES = ((13, 11, 11), (25, 21, 21), (49, 41, 41), (97, 81, 81))
GAME = ChaseGame()


def stats(d) -> dict:
    d = np.asarray(d, dtype=float)
    if d.size == 0:
        return {"n": 0}
    return {"n": int(d.size), "max": float(d.max()), "p99": float(np.percentile(d, 99)),
            "p90": float(np.percentile(d, 90)), "p50": float(np.percentile(d, 50))}


def regions(x, exact) -> dict:
    near = (exact > -0.5) & (exact < 1.5)
    behind = near & (x[..., 0] < 0)
    scenario = behind & (x[..., 1] >= 4.8) & (x[..., 2] >= 4.8) & (np.abs(x[..., 0]) <= 10.0)
    return {"all": near, "behind": behind, "ahead": near & (x[..., 0] > 0), "scenario": scenario}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=3.0)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--value-file", default=None, help="an 8-D standstill V to read on its chase slab")
    args = ap.parse_args()
    v_max = chase_grid(SHAPES[0]).hi[1]
    rng = np.random.default_rng(0)
    lo, hi = np.array(chase_grid(SHAPES[0]).lo), np.array(chase_grid(SHAPES[0]).hi)
    samples = lo + (hi - lo) * rng.random((args.n, 3))
    exact_samples = GAME.play(samples, args.horizon, v_max)
    out = {"horizon_s": args.horizon, "grids": []}
    coarse = None
    for shape in SHAPES:
        grid = chase_grid(shape)
        x = grid.states()
        t = time.perf_counter()
        values = solve(grid, GAME.dynamics(), GAME.terminal_value(x).astype(np.float32),
                       SolverSettings(horizon=args.horizon, tol=None), boundary=BOUNDARY).values.reshape(shape)
        solve_s = time.perf_counter() - t
        exact = GAME.play(x, args.horizon, v_max)
        vf = ValueFunction(grid, values, params=None, human_limits=None)
        between = vf.value(samples) - exact_samples
        row = {"shape": shape, "spacing": [round(float(s), 4) for s in grid.spacing], "solve_s": round(solve_s, 2),
               "nodes": {k: stats((values - exact)[m]) for k, m in regions(x, exact).items()},
               "between": {k: stats(between[m]) for k, m in regions(samples, exact_samples).items()}}
        out["grids"].append(row)
        if coarse is None:
            coarse = (x, values, exact)
        print(f"{shape}: solve {solve_s:.2f} s; nodes max/p99 over-statement: "
              + ", ".join(f"{k} {v.get('max', float('nan')):.3f}/{v.get('p99', float('nan')):.3f}"
                          for k, v in row["nodes"].items()), flush=True)
    if args.value_file:
        x, values, exact = coarse
        slab = np.zeros(x.shape[:-1] + (8,))
        slab[..., 0], slab[..., 3], slab[..., 5] = x[..., 0], x[..., 1], x[..., 2]
        v8 = ValueFunction.load(args.value_file).value(slab.reshape(-1, 8)).reshape(exact.shape)
        out["slab"] = {"file": args.value_file,
                       "minus_exact": {k: stats((v8 - exact)[m]) for k, m in regions(x, exact).items()},
                       "minus_1d_solve": {k: stats((v8 - values)[m]) for k, m in regions(x, exact).items()}}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
