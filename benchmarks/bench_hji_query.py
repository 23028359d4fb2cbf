"""Online cost of one ValueFunction query (V and grad V) and of the game solution at one state.

    .venv/bin/python benchmarks/bench_hji_query.py [--preset coarse | --file V.npz] [--n 5000]

Uses the cached value function of the preset (built on first use) or the given file; ``load_s`` is the
median of 3 ``ValueFunction.load`` calls (read, verify, ready to query: what each batch case pays).
``evaluate_*`` are the default multilinear interpolation, ``conservative_*`` and ``residual_*`` the
``"conservative"`` and ``"residual"`` modes (``reachability.interpolation``), timed in the same run.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from weaving_cosim.reachability import ValueFunction, build_value_function, optimal_robot_input, worst_case_human_input


def per_call_us(fn, n):
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return round(float(np.median(ts)) * 1e6, 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="coarse")
    ap.add_argument("--file", default=None, help="a value-function file instead of --preset")
    ap.add_argument("--n", type=int, default=5000)
    args = ap.parse_args()
    path = args.file or build_value_function(args.preset)
    loads = []
    for _ in range(3):
        t = time.perf_counter()
        vf = ValueFunction.load(path)
        loads.append(time.perf_counter() - t)
    x = np.array([1.0, 3.2, 0.05, 8.0, 0.1, 7.5, 0.02])
    q = vf.evaluate(x)
    optimal_robot_input(q.gradient, x)
    worst_case_human_input(q.gradient, x)
    batch = np.tile(x, (1000, 1))
    cons, res = vf.with_interpolation("conservative"), vf.with_interpolation("residual")
    cons.evaluate(x)
    res.evaluate(x)
    print(json.dumps({"file": str(path), "nodes": vf.grid.size, "load_s": round(float(np.median(loads)), 3),
                      "evaluate_one_us": per_call_us(lambda: vf.evaluate(x), args.n),
                      "conservative_one_us": per_call_us(lambda: cons.evaluate(x), args.n),
                      "residual_one_us": per_call_us(lambda: res.evaluate(x), args.n),
                      "evaluate_1000_us": per_call_us(lambda: vf.evaluate(batch), max(args.n // 50, 20)),
                      "conservative_1000_us": per_call_us(lambda: cons.evaluate(batch), max(args.n // 50, 20)),
                      "residual_1000_us": per_call_us(lambda: res.evaluate(batch), max(args.n // 50, 20)),
                      "optimal_robot_input_us": per_call_us(lambda: optimal_robot_input(q.gradient, x), args.n // 5),
                      "worst_case_human_input_us": per_call_us(lambda: worst_case_human_input(q.gradient, x), args.n)}))


if __name__ == "__main__":
    main()
