"""Median time of one InteractionPlanner replanning step (4096 candidates x 16 human samples x 15 steps),
with its split: robot rollouts + robot-only reward, human sampling + interaction scoring, hindsight.

    .venv/bin/python benchmarks/bench_planner.py [--n 200] [--samples 16]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200, help="replans to time")
    ap.add_argument("--samples", type=int, default=16, help="human samples per decision")
    args = ap.parse_args()

    from weaving_cosim.planning import InteractionPlanner, PlannerSettings
    from weaving_cosim.road import WeavingRoad
    from weaving_cosim.planning.actions import candidate_commands, rollout
    from weaving_cosim.planning.hindsight import hindsight_choice
    from weaving_cosim.planning.human_model import draw_samples, score_interaction
    from weaving_cosim.planning.reward import candidate_reward, crossover_weight

    road = WeavingRoad((0.0, 3.7), 3.7, 0.0, 1e6)
    settings = PlannerSettings(n_samples=args.samples)
    planner = InteractionPlanner(settings)
    rng = np.random.default_rng(0)
    total = []
    # a human alongside the robot, weaving noise in both: the planner always has an interacting human
    for k in range(args.n + 5):
        t = 0.3 * k
        robot = [8.0 * t, 0.3 * rng.standard_normal(), 0.0, 8.0, 0.0, 0.0]
        human = [[8.0 * t + 4.0 * rng.standard_normal(), 3.7, 0.0, 8.0 + rng.standard_normal()]]
        tic = time.perf_counter()
        planner.plan(t, robot, human, road)
        if k >= 5:  # after compilation / cache load
            total.append(time.perf_counter() - tic)
    lib, st = settings.actions, settings
    parts = {"rollout+robot reward": [], "human sampling+scoring": [], "hindsight": []}
    for _ in range(args.n // 4):
        tic = time.perf_counter()
        _, acc, yt = candidate_commands(lib, (0.0, 0.0), (0.0, 3.7))
        traj = rollout(lib, (0.0, 0.0, 8.0, 0.0, 0.0), acc, yt)
        rr, _ = candidate_reward(st.reward, traj, road, 3.7, 0.0, lib.dt, 0.0,
                                 tree=(lib.n_actions, lib.n_plies, lib.steps_per_ply))
        t1 = time.perf_counter()
        samples = draw_samples(rng, st.human.prior_array(), args.samples, lib.n_steps, st.human)
        inter, hit = score_interaction(st.human, samples, (0.0, 3.7, 8.0, 0.0), traj, crossover_weight(st.reward, traj, road),
                                       (3.7, 0.0), 3.7, st.length, st.width, lib.dt, st.reward)
        t2 = time.perf_counter()
        hindsight_choice(rr[None, :] + inter, lib.n_actions, lib.n_plies, hit)
        t3 = time.perf_counter()
        for key, dt in zip(parts, (t1 - tic, t2 - t1, t3 - t2)):
            parts[key].append(dt)
    ms = 1e3 * np.array(total)
    print(f"InteractionPlanner.plan, {lib.n_actions ** lib.n_plies} candidates x {args.samples} samples x "
          f"{lib.n_steps} steps, {len(ms)} replans:")
    print(f"  median {np.median(ms):.2f} ms   p90 {np.percentile(ms, 90):.2f} ms   p99 {np.percentile(ms, 99):.2f} ms")
    for key, v in parts.items():
        print(f"  {key:<24s} median {1e3 * np.median(v):.2f} ms")


if __name__ == "__main__":
    main()
