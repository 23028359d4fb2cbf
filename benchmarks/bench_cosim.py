"""Real-time factor of the co-simulation, pinned to one core, with the wall-time breakdown.

    .venv/bin/python benchmarks/bench_cosim.py [--scenario sumo_scenarios/scenarios/weave_bench.toml]
        [--repeats 3] [--controller safe] [--value-function PATH] [--cpu 0]

Default: 60 s weave, ~40 vehicles in SUMO (medium demand after a 150 s warm-up), 100 Hz SafeMPC.  One
warm-up run (numba compilation, netconvert cache) is discarded; medians over ``--repeats`` runs.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="sumo_scenarios/scenarios/weave_bench.toml")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--controller", default=None, choices=("tracking", "safe", "switching"))
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--value-function", default=None, help="override value_function.path (a cache file, 'auto:<preset>')")
    ap.add_argument("--cpu", type=int, default=0, help="core to pin the process to (-1: no pinning)")
    args = ap.parse_args()
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})

    from weaving_cosim.cosim import run_scenario
    from weaving_cosim.scenario import load_scenario, scenario_from_dict

    sc = load_scenario(args.scenario)
    d = sc.to_dict()
    if args.controller:
        d["robot"]["controller"] = args.controller
    if args.duration:
        d["duration"] = args.duration
    if args.value_function:
        d["value_function"]["path"] = args.value_function
    sc = scenario_from_dict(d, sc.source)
    warnings.simplefilter("ignore")
    run_scenario(scenario_from_dict({**d, "duration": 2.0}, sc.source))  # warm-up: compile, build caches
    runs = [run_scenario(sc).summary for _ in range(args.repeats)]
    med = {k: statistics.median(r[k] for r in runs) for k in
           ["real_time_factor", "wall_time", "max_vehicles_sumo"] + [f"time_{b}" for b in BUCKETS]}
    print(f"{sc.name}: {sc.duration:g} s simulated, controller {sc.robot.controller}, "
          f"{sc.sumo.step_length:g} s SUMO steps, {1 / sc.robot.control_dt:g} Hz control, "
          f"up to {med['max_vehicles_sumo']:.0f} vehicles in SUMO; {args.repeats} runs, medians")
    print(f"  real-time factor {med['real_time_factor']:.1f}x  (loop wall time {med['wall_time']:.2f} s; "
          f"all runs: {', '.join(format(r['real_time_factor'], '.1f') for r in runs)})")
    steps = sc.duration / sc.robot.control_dt
    for b in BUCKETS:
        t = med[f"time_{b}"]
        print(f"  {b:<11} {t:7.3f} s  {100 * t / med['wall_time']:5.1f} %  {1e6 * t / steps:8.1f} us/control step")
    print(f"  outcome: collided={runs[0]['collided']}, weave_completed={runs[0]['weave_completed']}, "
          f"min_V={runs[0]['min_V']}, min_distance={runs[0]['min_distance']:.2f} m")


if __name__ == "__main__":
    main()
