"""The 8-D slew game (``reachability.slew_game``): sweep cost beside the 7-D game, the steering-resolution
study, and the paper-scale build.

    .venv/bin/python benchmarks/bench_hji_8d.py sweep [--axes 13,13,9,5,5,5,5] [--deltas 7] [--repeat 5]
    .venv/bin/python benchmarks/bench_hji_8d.py study [--axes 13,13,9,5,5,5,5] [--deltas 5,7,9] [--horizon 3]
    .venv/bin/python benchmarks/bench_hji_8d.py paper [--preset slew-paper] [--order 2]
    .venv/bin/python benchmarks/bench_hji_8d.py compare FIRST_ORDER.npz SECOND_ORDER.npz

``sweep``: median wall time of one fused sweep per solved node (y >= 0 half grids) for the 7-D game on
``--axes`` and the 8-D game on the same axes plus ``--deltas`` steering nodes, first order and ENO2 (the
two games' solves interleaved), the time step, the 8-D / 7-D ratio and the peak RSS (the paper-scale
projection from these figures: BENCHMARKS.md).
``study``: builds (cached, ``--cache-dir``) the 7-D V on ``--axes`` and the 8-D V with each steering
resolution, prints V at the side-by-side probes (x_rel = psi_rel = Uy = r = 0, Ux = v_H = 8 m/s,
y_rel = 3.4 / 4.3 / 5.0 m) at delta = 0 and +-0.1 rad and the BRT volume fraction (V <= 0).
``paper``: the paper-scale 8-D build (``--preset slew-paper``: about an hour of both cores; run it on a
quiet machine; ``--order 1``: first-order upwind + forward Euler, about a third), wall time, peak RSS, the
convergence record and the probes.
``compare``: two value files on the same grid (first and second order): the fraction of nodes where the sign
of V differs, which one is higher there, and the mean difference.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import time

import numba
import numpy as np

from weaving_cosim.reachability.build import PRESETS, build_value_function, game_for, slew_grid, vehicle_grid
from weaving_cosim.reachability.cache_file import read_value_file
from weaving_cosim.reachability.grid import Grid
from weaving_cosim.reachability.solver import SolverSettings, solve
from weaving_cosim.reachability.symmetry import half_grid, mirror_reflection
from weaving_cosim.reachability.value_function import ValueFunction

PROBE_Y = (3.4, 4.3, 5.0)
PROBE_DELTA = (-0.1, 0.0, 0.1)


def peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def prepared(full) -> tuple:
    """(game, half grid, dynamics, V after 0.05 s of ENO2, solve keywords) of the grid ``full``."""
    game = game_for(full)
    grid = half_grid(full)
    dyn = game.dynamics(grid, game.table(full))
    kw = dict(boundary=game.boundary(grid), reflection=mirror_reflection(grid.ndim))
    warm = solve(grid, dyn, game.terminal_value(grid), SolverSettings(horizon=0.05, tol=None), **kw)
    return game, grid, dyn, warm, kw


def run_sweep(args) -> None:
    """Median sweep per solved node of the two games, their solves interleaved (``--repeat`` rounds of
    ``--steps`` steps each) so that a load on the machine affects both alike."""
    axes = tuple(int(s) for s in args.axes.split(","))
    cases = [prepared(vehicle_grid(axes)), prepared(slew_grid(axes + (args.deltas,)))]
    times = {(c, order): [] for c in range(2) for order in (1, 2)}
    for _ in range(args.repeat):
        for order in (1, 2):
            for c, (game, grid, dyn, warm, kw) in enumerate(cases):
                settings = SolverSettings(space_order=order, time_order=order, horizon=args.steps * warm.dt, tol=None)
                times[c, order].append(solve(grid, dyn, warm.values, settings, **kw).sweep_time / grid.size * 1e9)
    rows = []
    for c, (game, grid, dyn, warm, kw) in enumerate(cases):
        rows.append({"game": game.name, "shape": list(grid.shape), "solved_nodes": grid.size, "dt_s": round(warm.dt, 5),
                     **{f"order{o}_ns_per_solved_node": round(float(np.median(times[c, o])), 1) for o in (1, 2)}})
        print(json.dumps(rows[-1]), flush=True)
    paper = PRESETS["slew-paper"]
    nodes = half_grid(paper.grid).size
    ratio = {o: rows[1][f"order{o}_ns_per_solved_node"] / rows[0][f"order{o}_ns_per_solved_node"] for o in (1, 2)}
    print(json.dumps({"threads": numba.get_num_threads(), "ns_ratio_8d_over_7d": {o: round(r, 2) for o, r in ratio.items()},
                      "paper_solved_nodes": nodes, "peak_rss_gb": round(peak_rss_gb(), 2)}))


def probes(vf: ValueFunction) -> dict:
    out = {}
    for delta in PROBE_DELTA if vf.grid.ndim == 8 else (None,):
        x = [[0.0, y, 0.0, 8.0, 0.0, 8.0, 0.0] + ([] if delta is None else [delta]) for y in PROBE_Y]
        out["7-D" if delta is None else f"delta={delta:+.1f}"] = np.round(vf.evaluate(np.array(x)).value, 3).tolist()
    return out


def run_study(args) -> None:
    axes = tuple(int(s) for s in args.axes.split(","))
    settings = SolverSettings(horizon=args.horizon, tol=None)
    for shape in [axes] + [axes + (int(n),) for n in args.deltas.split(",")]:
        start = time.perf_counter()
        path = build_value_function(shape, settings=settings, cache_dir=args.cache_dir, progress=False)
        values, meta = read_value_file(path)
        vf = ValueFunction(Grid.from_dict(meta["grid"]), values)
        print(json.dumps({"shape": list(shape), "path": str(path), "call_s": round(time.perf_counter() - start, 1),
                          "solve_s": round(meta["convergence"]["wall_time_s"], 1), "steps": meta["convergence"]["steps"],
                          "brt_fraction": round(float(np.mean(values <= 0)), 4), "V_at_probes": probes(vf),
                          "peak_rss_gb": round(peak_rss_gb(), 2)}), flush=True)


def run_paper(args) -> None:
    start = time.perf_counter()
    settings = dataclasses.replace(PRESETS[args.preset].settings, space_order=args.order, time_order=args.order)
    path = build_value_function(args.preset, settings=settings, cache_dir=args.cache_dir, progress=True)
    values, meta = read_value_file(path)
    conv = meta["convergence"]
    print(json.dumps({"preset": args.preset, "order": args.order, "path": str(path), "call_s": round(time.perf_counter() - start, 1),
                      "solve_s": round(conv["wall_time_s"], 1), "table_s": round(meta["robot_table"]["build_time_s"], 1),
                      "steps": conv["steps"], "sweep_s": round(conv["sweep_time_s"], 3), "history": conv["history"],
                      "brt_fraction": round(float(np.mean(values <= 0)), 4), "peak_rss_gb": round(peak_rss_gb(), 2)}))
    print(json.dumps({"V_at_probes": probes(ValueFunction(Grid.from_dict(meta["grid"]), values))}))


def run_compare(args) -> None:
    (a, meta_a), (b, meta_b) = read_value_file(args.first), read_value_file(args.second)
    if meta_a["grid"] != meta_b["grid"]:
        raise SystemExit(f"{args.first} and {args.second} are on different grids")
    a, b = a.astype(np.float64), b.astype(np.float64)
    differ = np.sign(a) != np.sign(b)
    print(json.dumps({"nodes": int(a.size), "sign_differs": round(float(differ.mean()), 5),
                      "first_higher_where_differs": round(float((a[differ] > b[differ]).mean()), 4) if differ.any() else None,
                      "mean_first_minus_second": round(float((a - b).mean()), 4),
                      "brt_first": round(float((a <= 0).mean()), 4), "brt_second": round(float((b <= 0).mean()), 4),
                      "orders": [meta_a["solver"]["space_order"], meta_b["solver"]["space_order"]]}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    s = sub.add_parser("sweep")
    s.add_argument("--axes", default="13,13,9,5,5,5,5", help="the 7 axis sizes over the paper's box")
    s.add_argument("--deltas", type=int, default=7)
    s.add_argument("--steps", type=int, default=2)
    s.add_argument("--repeat", type=int, default=5)
    s.set_defaults(func=run_sweep)
    st = sub.add_parser("study")
    st.add_argument("--axes", default="13,13,9,5,5,5,5")
    st.add_argument("--deltas", default="5,7,9")
    st.add_argument("--horizon", type=float, default=3.0)
    st.add_argument("--cache-dir", default="hji_cache")
    st.set_defaults(func=run_study)
    p = sub.add_parser("paper")
    p.add_argument("--preset", default="slew-paper")
    p.add_argument("--cache-dir", default="hji_cache")
    p.add_argument("--order", type=int, choices=(1, 2), default=2, help="space and time order of the solve")
    p.set_defaults(func=run_paper)
    c = sub.add_parser("compare")
    c.add_argument("first")
    c.add_argument("second")
    c.set_defaults(func=run_compare)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
