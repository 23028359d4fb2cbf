"""Interpolation error of the HJI value function between its nodes (BENCHMARKS.md, "HJI interpolation error").

    .venv/bin/python benchmarks/bench_hji_interp_error.py [--n 400000] [--cache-dir DIR] [--paper FILE] [--play 300]

1. ``pair``: the vehicle game solved to ``--horizon`` (3 s) on the paper's x_rel, y_rel, psi_rel spacing
   (13 x 13 x 9) and on half that spacing (25 x 25 x 17), both with 3 nodes on Ux, Uy, v_H, r (so that
   the fine solve stays at a few minutes on a loaded 2-core machine; cached in ``--cache-dir``): the coarse interpolant minus the
   fine value at ``--n`` fine nodes off the coarse grid, per region and interpolation mode
   (``reachability.interp_error``): of the coarse solve (``total``) and of the interpolation alone (the fine
   values at the coarse nodes interpolated), and coarse minus fine at the shared nodes (discretisation alone).
2. ``paper``: the paper grid's V (``--paper``, 9 nodes on the other axes, to 5 s) at the same points
   against the same fine solve (so also the other axes' resolution and the horizon differ).
3. ``terminal``: the paper grid's interpolant of the terminal value V0 against the exact box distance at
   ``--n`` uniform random states with |psi_rel| <= 0.5 (where V = V0, the tube active, this is V's own
   interpolation error); ``conservative`` here is the overstatement estimate alone (no V0 bound).  (The
   ``residual`` interpolation reads V0 exactly there, so part 3 leaves it out.)
4. ``play`` (with ``--play K``): the first K of uniform states around a car-following pose (the closed-loop
   check's box) with -0.5 < V < 1 on the paper grid, played for 2 s by ``interp_error.play``: how many end
   in contact among those each mode reads above each of ``EPS_LEVELS``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from weaving_cosim.reachability import PRESETS, ValueFunction, VehicleGame, build_value_function, terminal_value
from weaving_cosim.reachability.build import vehicle_grid
from weaving_cosim.reachability.interpolation import INTERPOLATIONS
from weaving_cosim.reachability.interp_error import (EPS_LEVELS, REGIONS, by_region, compare, errors_at, play,
                                                     report)
from weaving_cosim.reachability.solver import SolverSettings

PAIR = ((13, 13, 9, 3, 3, 3, 3), (25, 25, 17, 3, 3, 3, 3))


def rounded(obj, digits=3):
    if isinstance(obj, dict):
        return {k: rounded(v, digits) for k, v in obj.items()}
    return round(obj, digits) if isinstance(obj, float) else obj


def terminal(n: int, seed: int = 0) -> dict:
    """Part 3 of the module doc."""
    grid = PRESETS["paper"].grid
    vf = ValueFunction(grid, VehicleGame().terminal_value(grid), params=None, human_limits=None)
    lo, hi = np.array(grid.lo), np.array(grid.hi)
    lo[2], hi[2] = -0.5, 0.5
    x = lo + (hi - lo) * np.random.default_rng(seed).random((n, 7))
    exact = terminal_value(x)
    s = (x[:, :3] - lo[:3]) / grid.spacing[:3]
    cell = np.minimum(np.floor(s), np.asarray(grid.shape[:3]) - 2)
    face = ((cell[:, :2] == 0) | (cell[:, :2] == np.asarray(grid.shape[:2]) - 2)).any(axis=1)
    region = np.where(face, 1, np.where(np.abs(exact) < 1.0, 0, 2))  # psi faces lie outside |psi| <= 0.5
    return by_region(errors_at(vf, x, exact), exact, region)


def played(paper: ValueFunction, k: int, seed: int = 0) -> dict:
    """Part 4 of the module doc."""
    lo, hi = np.array([-8, -4, -0.3, 5, -0.3, 5, -0.2]), np.array([8, 4, 0.3, 10, 0.3, 10, 0.2])
    cand = lo + (hi - lo) * np.random.default_rng(seed).random((50 * k, 7))
    v = paper.value(cand)
    starts = cand[(v > -0.5) & (v < 1.0)][:k]
    contact = play(paper, starts, 2.0) <= 0.0
    out = {"n": len(starts), "contact": int(contact.sum())}
    for mode in INTERPOLATIONS:
        read = paper.with_interpolation(mode).value(starts)
        out[mode] = {str(e): f"{int((contact & (read > e)).sum())} of {int((read > e).sum())}" for e in EPS_LEVELS}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400_000)
    ap.add_argument("--horizon", type=float, default=3.0)
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--paper", default=None, help="the paper-grid V file (default: the cached preset)")
    ap.add_argument("--play", type=int, default=0, help="states to play (part 4; 0: skip)")
    args = ap.parse_args()
    settings = SolverSettings(horizon=args.horizon, tol=1e-3)
    t = time.perf_counter()
    coarse, fine = (ValueFunction.load(build_value_function(vehicle_grid(s), settings=settings,
                                                            cache_dir=args.cache_dir)) for s in PAIR)
    build_s = time.perf_counter() - t
    t = time.perf_counter()
    comparison = compare(coarse, fine, modes=INTERPOLATIONS, n=args.n)
    out = {"pair": {"shapes": PAIR, "horizon_s": args.horizon, "build_or_load_s": round(build_s, 1),
                    **report(comparison)}}
    compare_s = time.perf_counter() - t
    paper = ValueFunction.load(args.paper or build_value_function("paper"))
    out["paper"] = by_region(errors_at(paper, comparison.states, comparison.fine, INTERPOLATIONS), comparison.fine,
                             comparison.region)
    out["terminal"] = terminal(args.n)
    if args.play:
        out["play"] = played(paper, args.play)
    out["regions"] = REGIONS
    out["compare_s"] = round(compare_s, 1)
    print(json.dumps(rounded(out), indent=1))


if __name__ == "__main__":
    main()
