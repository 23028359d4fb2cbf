"""Paper-grid HJI solve: wall time, time per step, peak memory; first vs second order.

    .venv/bin/python benchmarks/bench_hji_paper.py [--preset paper] [--horizon 3] [--skip-first-order]

Builds (or reuses) the cached second-order value function of the preset in hji_cache/ (the controllers'
cache), then solves the same grid at first order (also cached), and prints: wall time, steps, median
sweep time, peak RSS, the fraction of nodes whose sign differs between the two, which of the two is more
optimistic for the robot, and V side by side at Ux = v_H = 8 m/s (x_rel = psi_rel = Uy = r = 0).
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from dataclasses import replace

import numpy as np

from weaving_cosim.reachability.build import PRESETS, build_value_function
from weaving_cosim.reachability.cache_file import read_value_file
from weaving_cosim.reachability.value_function import ValueFunction


def peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def build(preset: str, settings, label: str) -> tuple[ValueFunction, dict]:
    start = time.perf_counter()
    path = build_value_function(preset, settings=settings, progress=True)
    wall = time.perf_counter() - start
    _, meta = read_value_file(path)
    conv = meta["convergence"]
    row = {"label": label, "path": str(path), "call_wall_s": round(wall, 1), "solve_wall_s": round(conv["wall_time_s"], 1),
           "table_s": round(meta["robot_table"]["build_time_s"], 1), "steps": conv["steps"], "dt": conv["dt"],
           "horizon_s": conv["time"], "converged": conv["converged"], "history": conv["history"],
           "sweep_median_s": round(conv["sweep_time_s"], 3),
           "step_s": round(conv["wall_time_s"] / max(conv["steps"], 1), 3), "peak_rss_gb": round(peak_rss_gb(), 2)}
    print(json.dumps(row), flush=True)
    return ValueFunction.load(path), row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--horizon", type=float, default=None)
    ap.add_argument("--skip-first-order", action="store_true")
    args = ap.parse_args()
    base = PRESETS[args.preset].settings
    if args.horizon is not None:
        base = replace(base, horizon=args.horizon)
    second, _ = build(args.preset, base, "ENO2 + TVD-RK2")
    ys = np.array([3.4, 4.3, 5.0])
    states = np.stack([np.zeros(3), ys, np.zeros(3), np.full(3, 8.0), np.zeros(3), np.full(3, 8.0), np.zeros(3)], -1)
    print("V at 8 m/s, y_rel =", ys.tolist(), "second order:", np.round(second.evaluate(states).value, 3).tolist())
    if args.skip_first_order:
        return
    first, _ = build(args.preset, replace(base, space_order=1, time_order=1), "first order upwind + Euler")
    a, b = first.values, second.values
    differ = np.sign(a) != np.sign(b)
    print(json.dumps({"sign_differs_fraction": float(differ.mean()),
                      "first_order_higher_where_differ": float((a[differ] > b[differ]).mean()) if differ.any() else None,
                      "mean_V_first_minus_second": float((a - b).mean()),
                      "V_8ms_first": np.round(first.evaluate(states).value, 3).tolist(),
                      "V_8ms_second": np.round(second.evaluate(states).value, 3).tolist()}))


if __name__ == "__main__":
    main()
