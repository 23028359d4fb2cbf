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
With ``--figure PNG``: V against v_H with the human ``FIGURE_X`` m behind a robot at ``FIGURE_UX`` m/s, each
grid's interpolant beside the exact tube (and the 8-D V's slab, with ``--value-file``).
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
FIGURE_X, FIGURE_UX = -10.0, 6.0
"""The figure's line: x_rel [m] and the robot's Ux [m/s]."""


def figure(path: str, curves: list, exact_line, v8_line) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    vh = exact_line[0]
    for shape, v in curves:
        ax.plot(vh, v, label=f"solve {shape[0]} x {shape[1]} x {shape[2]}", lw=1.2)
    ax.plot(vh, exact_line[1], "k", lw=2.0, label="exact tube")
    if v8_line is not None:
        ax.plot(vh, v8_line, "k--", lw=1.2, label="8-D V (slab y = psi = Uy = r = delta = 0)")
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.set(xlabel="human speed v_H [m/s]", ylabel="V [m]", ylim=(-1.5, None),
           title=f"Straight chase: human {-FIGURE_X:.0f} m behind, robot at {FIGURE_UX:.0f} m/s, 3 s tube")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def stats(d) -> dict:
    d = np.asarray(d, dtype=float)
    if d.size == 0:
        return {"n": 0}
    return {"n": int(d.size), "max": float(d.max()), "p99": float(np.percentile(d, 99)),
            "p90": float(np.percentile(d, 90)), "p50": float(np.percentile(d, 50))}


def on_slab(x) -> np.ndarray:
    """Chase states (n, 3) as 8-D slew-grid states with y_rel = psi_rel = Uy = r = delta = 0."""
    slab = np.zeros((len(x), 8))
    slab[:, 0], slab[:, 3], slab[:, 5] = x[:, 0], x[:, 1], x[:, 2]
    return slab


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
    ap.add_argument("--figure", default=None, help="PNG path for the figure (module doc)")
    args = ap.parse_args()
    box = chase_grid(SHAPES[0])
    v_max = box.hi[1]
    lo, hi = np.asarray(box.lo), np.asarray(box.hi)
    samples = lo + (hi - lo) * np.random.default_rng(0).random((args.n, 3))
    exact_samples = GAME.play(samples, args.horizon, v_max)
    out = {"horizon_s": args.horizon, "grids": []}
    coarse = None
    line = np.stack([np.full(200, FIGURE_X), np.full(200, FIGURE_UX), np.linspace(FIGURE_UX, v_max, 200)], axis=-1)
    curves = []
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
        curves.append((shape, vf.value(line)))
        if coarse is None:
            coarse = (x, values, exact)
        print(f"{shape}: solve {solve_s:.2f} s; nodes max/p99 over-statement: "
              + ", ".join(f"{k} {v.get('max', float('nan')):.3f}/{v.get('p99', float('nan')):.3f}"
                          for k, v in row["nodes"].items()), flush=True)
    v8_line = None
    if args.value_file:
        vf8 = ValueFunction.load(args.value_file)
        v8_line = vf8.value(on_slab(line))
        x, values, exact = coarse
        v8 = vf8.value(on_slab(x.reshape(-1, 3))).reshape(exact.shape)
        out["slab"] = {"file": args.value_file,
                       "minus_exact": {k: stats((v8 - exact)[m]) for k, m in regions(x, exact).items()},
                       "minus_1d_solve": {k: stats((v8 - values)[m]) for k, m in regions(x, exact).items()}}
    if args.figure:
        figure(args.figure, curves, (line[:, 2], GAME.play(line, args.horizon, v_max)), v8_line)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
