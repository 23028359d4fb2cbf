"""Real-time factor of the co-simulation, pinned to one core, with the wall-time breakdown; several
demands and planners side by side in one run.

    .venv/bin/python benchmarks/bench_cosim.py [--scenario sumo_scenarios/scenarios/weave_bench.toml]
        [--repeats 3] [--controller safe] [--value-function PATH] [--cpu 0]
        [--demands medium high] [--planners fixed interaction] [--duration 20]

Default: 60 s weave, ~40 vehicles in SUMO (medium demand after a 150 s warm-up), 100 Hz SafeMPC, the
scenario's planner.  One warm-up run (numba compilation, netconvert cache) is discarded; the value
function is loaded once and shared by every run (as a sweep worker does); each case runs ``--repeats``
seeds (scenario seed + 0, 1, ...), medians reported; the cases alternate run by run, so machine load
falls on them alike.  Real-time factor = simulated seconds / loop wall seconds.
"""

from __future__ import annotations

import argparse
import os
import statistics
import warnings

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

BUCKETS = ("sumo", "control", "checks", "dynamics", "perception", "plan")


def case_scenario(base: dict, source, demand, planner, seed, args):
    from weaving_cosim.scenario import scenario_from_dict

    d = {**base, "seed": seed, "sumo": dict(base["sumo"]), "robot": dict(base["robot"])}
    if demand:
        d["sumo"]["demand"] = demand
    if planner:
        d["robot"]["planner"] = planner
    if args.controller:
        d["robot"]["controller"] = args.controller
    if args.duration:
        d["duration"] = args.duration
    return scenario_from_dict(d, source)


def report(sc, runs, label):
    med = {k: statistics.median(r[k] for r in runs) for k in
           ["real_time_factor", "wall_time", "max_vehicles_sumo"] + [f"time_{b}" for b in BUCKETS]}
    print(f"{label}: {sc.duration:g} s simulated, controller {sc.robot.controller}, planner {sc.robot.planner}, "
          f"up to {med['max_vehicles_sumo']:.0f} vehicles in SUMO; {len(runs)} runs, medians")
    print(f"  real-time factor {med['real_time_factor']:.1f}x  (loop wall time {med['wall_time']:.2f} s; "
          f"all runs: {', '.join(format(r['real_time_factor'], '.1f') for r in runs)})")
    steps = sc.duration / sc.robot.control_dt
    for b in BUCKETS:
        t = med[f"time_{b}"]
        print(f"  {b:<11} {t:7.3f} s  {100 * t / med['wall_time']:5.1f} %  {1e6 * t / steps:8.1f} us/control step")
    print(f"  outcomes: collided {sum(bool(r['collided']) for r in runs)}/{len(runs)}, weave completed "
          f"{sum(bool(r['weave_completed']) for r in runs)}/{len(runs)}")
    return med["real_time_factor"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="sumo_scenarios/scenarios/weave_bench.toml")
    ap.add_argument("--repeats", type=int, default=3, help="seeds per case")
    ap.add_argument("--controller", default=None, choices=("tracking", "safe", "switching"))
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--value-function", default=None, help="override value_function.path (a cache file, 'auto:<preset>')")
    ap.add_argument("--demands", nargs="+", default=[None], help="sumo.demand per case (default: the scenario's)")
    ap.add_argument("--planners", nargs="+", default=[None], help="robot.planner per case (default: the scenario's)")
    ap.add_argument("--cpu", type=int, default=0, help="core to pin the process to (-1: no pinning)")
    args = ap.parse_args()
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})

    from weaving_cosim.cosim import run_scenario
    from weaving_cosim.cosim.components import make_value_function
    from weaving_cosim.scenario import load_scenario

    sc0 = load_scenario(args.scenario)
    base = sc0.to_dict()
    if args.value_function:
        base["value_function"]["path"] = args.value_function
    warnings.simplefilter("ignore")
    first = case_scenario(base, sc0.source, args.demands[0], args.planners[0], sc0.seed, args)
    vf = make_value_function(first)
    for planner in args.planners:  # warm-up: compile, build caches, the value function's lazy tables
        warm = case_scenario({**base, "duration": 2.0}, sc0.source, args.demands[0], planner, sc0.seed, args)
        run_scenario(warm, value_function=vf)
    cases = [(d, p) for d in args.demands for p in args.planners]
    runs = {c: [] for c in cases}
    for i in range(args.repeats):
        for demand, planner in cases:
            sc = case_scenario(base, sc0.source, demand, planner, sc0.seed + i, args)
            runs[(demand, planner)].append(run_scenario(sc, value_function=vf).summary)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    rtf = {}
    for demand, planner in cases:
        sc = case_scenario(base, sc0.source, demand, planner, sc0.seed, args)
        rtf[(demand, planner)] = report(sc, runs[(demand, planner)], f"{sc.name}, demand {sc.sumo.demand}")
    if len(args.planners) > 1:
        for demand in args.demands:
            ref = rtf[(demand, args.planners[0])]
            print(f"demand {demand}: " + ", ".join(f"{p} {rtf[(demand, p)]:.1f}x ({rtf[(demand, p)] / ref:.2f} of "
                                                   f"{args.planners[0]})" for p in args.planners))


if __name__ == "__main__":
    main()
