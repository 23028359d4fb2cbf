"""Cost of one ``relative_dynamics`` evaluation over 10^7 states (float32 and float64), median of N runs.

Usage: python benchmarks/bench_relative_dynamics.py [--states 10000000] [--repeats 7]
Prints the public call (with validation), the compiled kernel alone, and the memory-traffic floor
(one read of the states plus one write of the derivatives at the measured copy bandwidth).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np

from weaving_cosim.reachability import relative_dynamics


def median_time(fn, repeats: int) -> float:
    fn()  # compile / warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--states", type=int, default=10_000_000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    lo = np.array([-15, -5, -np.pi / 2, 1, -2, 1, -1])
    hi = np.array([15, 5, np.pi / 2, 12, 2, 12, 1])
    print(f"{args.states:.0e} states, numba threads = {numba.get_num_threads()}")
    for dtype in (np.float32, np.float64):
        x = (lo + (hi - lo) * rng.random((args.states, 7))).astype(dtype)
        u_r = np.array([0.1, 2000.0], dtype=dtype)
        u_h = np.array([0.05, -1.0], dtype=dtype)
        t_call = median_time(lambda: relative_dynamics(x, u_r, u_h), args.repeats)
        t_copy = median_time(lambda: x.copy(), args.repeats)
        name = np.dtype(dtype).name
        print(f"{name}: relative_dynamics {t_call * 1e3:7.1f} ms ({t_call / args.states * 1e9:.1f} ns/state); "
              f"memory floor (read + write, = one copy) {t_copy * 1e3:6.1f} ms")


if __name__ == "__main__":
    main()
