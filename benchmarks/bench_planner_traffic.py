"""Replanning time of the InteractionPlanner with traffic in range, pinned to one core: a designated
human beside the robot plus ``--cars`` traffic cars in three lanes within 50 m (all in the planner's
range), everyone moving on with noise between replans; the human alone for comparison; the cases take
turns replan by replan in one run.  Wall time and process CPU time (the latter is what a loaded machine
distorts least; with ``--threads`` above 1 it adds up the threads).  ``--threads 1 2`` times each case on
one thread and on two (``PlannerSettings.threads``), the process then pinned to cores
``--cpu`` .. ``--cpu`` + 1.

    .venv/bin/python benchmarks/bench_planner_traffic.py [--n 200] [--cars 20 40] [--max-sampled 2 1] [--cpu 0]
                                                         [--threads 1 2]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # numba's own parallel kernels; the planner's threads are its own

import numpy as np


def scene(rng, t, n_cars):
    """Robot in the middle lane at 8 m/s, the human beside it in the left lane, ``n_cars`` traffic cars
    spread over +-50 m in the three lanes at 7-10 m/s (positions drift with the noise)."""
    robot = [8.0 * t, 3.7 + 0.3 * rng.standard_normal(), 0.0, 8.0, 0.0, 0.0]
    human = [8.0 * t + 4.0 * rng.standard_normal(), 7.4, 0.0, 8.0 + 0.5 * rng.standard_normal()]
    slots = np.linspace(-50.0, 50.0, n_cars) if n_cars else np.empty(0)
    cars = [[8.0 * t + x + rng.standard_normal(), 3.7 * (i % 3), 0.0, 8.5 + rng.uniform(-1.5, 1.5)]
            for i, x in enumerate(slots) if abs(x) > 6.0 or i % 3 != 1]  # no car on top of the robot
    return robot, [human] + cars, ["human"] + [f"car{i}" for i in range(len(cars))]


def time_replans(n, cases, seed=0):
    """Per case (traffic cars, max_sampled, threads): wall and process CPU [ms] of ``n`` replans, sampled and
    predicted counts; the cases take turns replan by replan, so machine load falls on them alike."""
    from weaving_cosim.planning import InteractionPlanner, PlannerSettings
    from weaving_cosim.road import WeavingRoad

    road = WeavingRoad((0.0, 3.7, 7.4), 3.7, 0.0, 1e6)
    planners = [InteractionPlanner(PlannerSettings(goal_lane=2, max_sampled=m, threads=t), designated=["human"])
                for _, m, t in cases]
    rngs = [np.random.default_rng(seed) for _ in cases]
    out = [dict(wall=[], cpu=[], sampled=[], predicted=[]) for _ in cases]
    for k in range(n + 5):
        for (n_cars, _, _), planner, rng, res in zip(cases, planners, rngs, out):
            robot, cars, ids = scene(rng, 0.3 * k, n_cars)
            w0, c0 = time.perf_counter(), time.process_time()
            planner.plan(0.3 * k, robot, cars, road, ids)
            w1, c1 = time.perf_counter(), time.process_time()
            if k >= 5:  # after compilation / cache load
                res["wall"].append(1e3 * (w1 - w0))
                res["cpu"].append(1e3 * (c1 - c0))
                res["sampled"].append(len(planner.last_info.sampled))
                res["predicted"].append(len(planner.last_info.obstacles))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200, help="replans to time per case")
    ap.add_argument("--cars", type=int, nargs="+", default=[20, 40], help="traffic cars around the robot")
    ap.add_argument("--max-sampled", type=int, nargs="+", default=[2], help="PlannerSettings.max_sampled per case")
    ap.add_argument("--cpu", type=int, default=0, help="first core to pin the process to (-1: no pinning)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1], help="PlannerSettings.threads per case")
    args = ap.parse_args()
    if args.cpu >= 0:
        os.sched_setaffinity(0, set(range(args.cpu, args.cpu + max(args.threads))))
    print(f"InteractionPlanner.plan, 4096 candidates, {args.n} replans per case, cores "
          f"{sorted(os.sched_getaffinity(0))}, load average {os.getloadavg()[0]:.1f} at the start")
    cases = [(c, m, t) for t in args.threads for m in args.max_sampled for c in [0] + list(args.cars)]
    for (n_cars, m, t), res in zip(cases, time_replans(args.n, cases)):
        in_range = np.array(res["sampled"]) + np.array(res["predicted"])
        print(f"  human + {n_cars:2d} traffic cars ({np.median(in_range):.0f} in range, max_sampled {m}: "
              f"{max(res['sampled'])} sampled, median {np.median(res['predicted']):.0f} predicted), {t} thread(s):")
        for name in ("wall", "cpu"):
            v = np.array(res[name])
            print(f"    {'wall' if name == 'wall' else 'CPU':<10s} median {np.median(v):6.2f} ms   "
                  f"p90 {np.percentile(v, 90):6.2f} ms   p99 {np.percentile(v, 99):6.2f} ms")
    print(f"  load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
