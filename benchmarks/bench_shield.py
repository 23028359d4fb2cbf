"""A random-action agent on highway-env with and without ``SafetyShield``: collisions per episode.

    SDL_VIDEODRIVER=dummy .venv/bin/python benchmarks/bench_shield.py [--episodes 20]
        [--value-function analytic|PRESET|PATH[,...]] [--action discrete|continuous] [--vehicles 25]
        [--density 1.5] [--json FILE]

Environment ``weaving-cosim/slow-highway-v0`` (highway-v0 with 3 lanes, here 25 IDM/MOBIL vehicles at
``vehicles_density`` 1.5 (at 2 the traffic runs into an idle ego in most episodes), traffic speed limit 12 m/s, ego at 8 m/s, 20 s episodes, 2 Hz decisions).  Episode i resets with seed i and the
agent draws its actions from ``action_space`` seeded with i, so both arms see the same scenes and the same
action sequence until their trajectories part.  An episode ends at the env's first crash (highway-env's
``crashed``) or after 20 s.  With the shield, an episode "stayed on the grid" when no pair-step was classified clamped or
unverified (``info['shield_clamped']``, ``info['shield_unverified']``: inside the grid's position extent,
beyond another face; ``reachability.off_grid``).  Several value functions (comma-separated) share one
unshielded arm; grid presets are read from the cache folder of ``weaving_cosim.cache_dir``
(``$WEAVING_COSIM_CACHE_DIR``, else the repository's ``hji_cache/``).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def value_function(name: str):
    if name == "analytic":
        from weaving_cosim.reachability.analytic import AnalyticValueFunction

        return AnalyticValueFunction()
    from weaving_cosim.reachability.build import PRESETS

    if name in PRESETS:
        from weaving_cosim.reachability import load_value_function

        return load_value_function(name, progress=False)
    from weaving_cosim.reachability.value_function import ValueFunction

    return ValueFunction.load(name)


def episode(env, seed: int, shielded: bool) -> dict:
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    steps, v_min, intervened, off_grid = 0, math.inf, 0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        if shielded:
            v = info["shield_V"]
            v_min = min(v_min, v) if not math.isnan(v) else v_min
            intervened += int(info["shield_intervened"])
            off_grid += info["shield_clamped"] + info["shield_unverified"]
        if terminated or truncated:
            return {"seed": seed, "crashed": bool(info["crashed"]), "steps": steps, "min_V": v_min,
                    "intervened_steps": intervened, "off_grid": off_grid, "time": env.unwrapped.time}


def summary_line(arm: str, eps: list[dict], wall: float, shielded: bool) -> str:
    crashes = sum(e["crashed"] for e in eps)
    line = (f"{arm:>9}: {crashes} collisions in {len(eps)} episodes ({crashes / len(eps):.2f} per episode), "
            f"{statistics.median(e['time'] for e in eps):.1f} s median episode, wall {wall:.0f} s")
    if shielded:
        on_grid = [e for e in eps if e["off_grid"] == 0]
        line += (f"; {len(on_grid)} episodes stayed on the grid, {sum(e['crashed'] for e in on_grid)} collisions "
                 f"in them (seeds {[e['seed'] for e in eps if e['crashed']]} collided); min V "
                 f"{min(e['min_V'] for e in eps):.3f} m; intervened on {sum(e['intervened_steps'] for e in eps)} "
                 f"of {sum(e['steps'] for e in eps)} decision steps")
    return line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--value-function", default="analytic")
    ap.add_argument("--action", choices=("discrete", "continuous"), default="discrete")
    ap.add_argument("--vehicles", type=int, default=25)
    ap.add_argument("--density", type=float, default=1.5)
    ap.add_argument("--json", default=None, help="write the per-episode results here")
    args = ap.parse_args()

    import gymnasium as gym

    import weaving_cosim.shield as shield

    config = {"vehicles_count": args.vehicles, "vehicles_density": args.density}
    if args.action == "continuous":
        config["action"] = {"type": "ContinuousAction", "speed_range": [1.0, 12.0]}
    arms = [("no shield", None)] + [(f"shield ({name})", name) for name in args.value_function.split(",")]
    results = {}
    for arm, vf_name in arms:
        env = gym.make(shield.ENV_ID, config=config)
        if vf_name is not None:
            env = shield.SafetyShield(env, value_function(vf_name))
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results[arm] = [episode(env, i, vf_name is not None) for i in range(args.episodes)]
        print(summary_line(arm, results[arm], time.perf_counter() - t0, vf_name is not None), flush=True)
    if args.json:
        from weaving_cosim.atomic import atomic_write_json

        atomic_write_json(args.json, {"value_functions": args.value_function, "action": args.action,
                                      "episodes": results})


if __name__ == "__main__":
    main()
