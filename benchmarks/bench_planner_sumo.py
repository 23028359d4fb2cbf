"""Weave success of the interaction planner in seeded SUMO runs (libsumo, SUMO-driven humans).

For each seed the scenario is run with ``robot.planner = 'interaction'`` at the given demand; a run
succeeds when the weave completes (robot within 0.5 m of its goal lane centre inside the section) with
no collision (our box check or SUMO's) and without leaving the road.

    .venv/bin/python benchmarks/bench_planner_sumo.py [--scenario sumo_scenarios/scenarios/merge_swap.toml]
        [--runs 50] [--demand medium] [--controller safe] [--value-function analytic]
        [--human-params fitted.json] [--duration 50] [--out results.csv]

``--duration`` [s] overrides the scenario's: long enough for the robot to reach the end of the weaving
section, success is judged over the whole section, not over its first part.

``--human-params`` takes the JSON written by ``bench_planner_fit.py`` (a calibrated human model).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="sumo_scenarios/scenarios/merge_swap.toml")
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--demand", default="medium")
    ap.add_argument("--controller", default=None, help="override robot.controller")
    ap.add_argument("--value-function", default=None, help="override value_function.path ('analytic', 'auto', a file)")
    ap.add_argument("--duration", type=float, default=None, help="override the scenario's duration [s]")
    ap.add_argument("--human-params", default=None, help="JSON of HumanModelParams for the planner")
    ap.add_argument("--out", default=None, help="CSV of per-run summaries (written atomically)")
    args = ap.parse_args()

    import pandas as pd
    from tqdm import tqdm

    from weaving_cosim.cosim.loop import run_scenario
    from weaving_cosim.cosim.network import build_network
    from weaving_cosim.cosim.road import load_network_map
    from weaving_cosim.planning import HumanModelParams, InteractionPlanner, PlannerSettings
    from weaving_cosim.scenario import load_scenario, scenario_from_dict

    base = load_scenario(args.scenario)
    settings = PlannerSettings()
    if args.human_params:
        with open(args.human_params) as fh:
            raw = json.load(fh)
        settings = PlannerSettings(human=HumanModelParams(**{k: tuple(v) if k == "prior" else v for k, v in raw.items()}))
    road = load_network_map(build_network(base.sumo.network)).road
    rows = []
    tic = time.perf_counter()
    for seed in tqdm(range(args.first_seed, args.first_seed + args.runs), desc="seeded runs", unit="run"):
        d = base.to_dict()
        d["seed"] = seed
        d["sumo"]["demand"] = args.demand
        d["robot"]["planner"] = "interaction"
        if args.duration is not None:
            d["duration"] = args.duration
        if args.controller:
            d["robot"]["controller"] = args.controller
        if args.value_function:
            d["value_function"]["path"] = args.value_function
        scenario = scenario_from_dict(d, base.source)
        planner = InteractionPlanner(settings, road=road, goal_lane=scenario.robot.goal_lane,
                                     designated=[h.id for h in scenario.humans])
        s = run_scenario(scenario, planner=planner).summary
        ok = s["weave_completed"] and not s["collided"] and not s["sumo_collision"] and not s["off_road"]
        rows.append(dict(seed=seed, success=bool(ok), **{k: s.get(k) for k in (
            "weave_completed", "weave_time", "collided", "sumo_collision", "collision_with", "off_road",
            "min_distance", "min_V", "ended", "time_plan", "real_time_factor")}))
    df = pd.DataFrame(rows)
    if args.out:
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)) or ".", suffix=".csv")
        os.close(fd)
        df.to_csv(tmp, index=False)
        os.replace(tmp, args.out)
    print(df.to_string(index=False))
    n = len(df)
    print(f"\n{base.name}, demand {args.demand}, controller {args.controller or base.robot.controller}: "
          f"{int(df.success.sum())}/{n} = {100 * df.success.mean():.0f} % weave completed without collision "
          f"(completed {int(df.weave_completed.sum())}, collided {int((df.collided | df.sumo_collision).sum())}, "
          f"off road {int(df.off_road.sum())}); median weave time "
          f"{np.nanmedian(df.weave_time.astype(float)):.2f} s; {time.perf_counter() - tic:.0f} s wall")


if __name__ == "__main__":
    main()
