"""Calibrate the human intent mixture to SUMO's drivers: run seeded co-simulations, fit
``fit_human_model`` on their per-step logs, print the fitted parameters and the fit time.

    .venv/bin/python benchmarks/bench_planner_fit.py [--scenario sumo_scenarios/scenarios/merge_swap.toml]
        [--runs 10] [--demand medium] [--min-tracks 1.0] [--out fitted.json]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import asdict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="sumo_scenarios/scenarios/merge_swap.toml")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--demand", default="medium")
    ap.add_argument("--min-tracks", type=float, default=1.0, help="fit_human_model(min_tracks=...)")
    ap.add_argument("--out", default=None, help="JSON of the fitted HumanModelParams (written atomically)")
    args = ap.parse_args()

    from tqdm import tqdm

    from weaving_cosim.cosim.loop import run_scenario
    from weaving_cosim.cosim.network import build_network
    from weaving_cosim.cosim.road import load_network_map
    from weaving_cosim.planning import INTENTS, fit_human_model
    from weaving_cosim.scenario import load_scenario, scenario_from_dict

    base = load_scenario(args.scenario)
    logs = []
    for seed in tqdm(range(args.runs), desc="seeded runs", unit="run"):
        d = base.to_dict()
        d["seed"] = seed
        d["sumo"]["demand"] = args.demand
        logs.append(run_scenario(scenario_from_dict(d, base.source)).log)
    road = load_network_map(build_network(base.sumo.network)).road
    tic = time.perf_counter()
    fit = fit_human_model(logs, road, robot_goal_lane=base.robot.goal_lane, min_tracks=args.min_tracks)
    elapsed = time.perf_counter() - tic
    p = fit.params
    print(f"fitted on {fit.n_tracks} tracks / {fit.n_transitions} transitions in {elapsed:.1f} s "
          f"(log-likelihood {fit.log_likelihood:.1f})")
    print("  prior " + ", ".join(f"{n} {v:.2f}" for n, v in zip(INTENTS, p.prior)))
    for name in ("a_yield", "a_accel", "merge_gap", "lane_change_speed", "careless_speed", "sigma_a", "sigma_vy"):
        print(f"  {name:<18s} {getattr(p, name):.3f}")
    if args.out:
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)) or ".", suffix=".json")
        with os.fdopen(fd, "w") as fh:
            json.dump(asdict(p), fh, indent=2)
        os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
