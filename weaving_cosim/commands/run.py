"""``weaving-cosim run``: one SUMO co-simulation from a scenario file, with a printed summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cache_dir import add_cache_dir_argument, with_cache_dir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a SUMO co-simulation scenario (TOML)",
                       description="Run one scenario: SUMO drives the traffic and the humans, the plugin "
                                   "drives the robot (X1 bicycle model, 100 Hz controller).  Prints collided "
                                   "or not, min V, min distance, weave completed or not, real-time factor.")
    p.add_argument("scenario", help="scenario file (.toml), see sumo_scenarios/scenarios/")
    p.add_argument("--controller", choices=("tracking", "safe", "switching"), default=None,
                   help="override robot.controller")
    p.add_argument("--gui", action="store_true", help="run sumo-gui through TraCI instead of libsumo")
    p.add_argument("--out", default=None, help="write log.parquet and summary.json into this folder")
    p.add_argument("--duration", type=float, default=None, help="override duration [s]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cache_dir_argument(p)
    p.set_defaults(func=run)


@with_cache_dir
def run(args: argparse.Namespace) -> int:
    from ..cosim import run_scenario
    from ..cosim.loop import write_outputs
    from ..scenario import load_scenario, scenario_from_dict

    scenario = load_scenario(args.scenario)
    if args.controller is not None or args.duration is not None or args.gui:
        d = scenario.to_dict()
        if args.controller is not None:
            d["robot"]["controller"] = args.controller
        if args.duration is not None:
            d["duration"] = args.duration
        d["sumo"]["gui"] = d["sumo"]["gui"] or args.gui
        scenario = scenario_from_dict(d, scenario.source)
    result = run_scenario(scenario, progress=not args.no_progress)  # Ctrl-C / SIGTERM: nothing written
    if args.out:  # summary.json last: a folder without one holds no complete result
        (Path(args.out) / "summary.json").unlink(missing_ok=True)
        write_outputs(result, args.out)
    s = result.summary

    def num(v, fmt):
        return "n/a" if v is None else format(v, fmt)

    print(f"scenario {s['scenario']} ({s['controller']} controller): {s['sim_time']:.1f} s simulated, "
          f"ended: {s['ended']}")
    print(f"  collided          {'YES at t = ' + num(s['collision_time'], '.2f') + ' s with ' + str(s['collision_with']) if s['collided'] else 'no'}"
          f"  (SUMO reported: {'yes' if s['sumo_collision'] else 'no'})")
    print(f"  min V             {num(s['min_V'], '.3f')}  (clamped steps {s['clamped_steps']}, unverified "
          f"steps {s['unverified_steps']})")
    print(f"  min distance      {num(s['min_distance'], '.3f')} m")
    print(f"  weave completed   {'yes at t = ' + num(s['weave_time'], '.2f') + ' s' if s['weave_completed'] else 'no'}")
    print(f"  left the road     {'YES at t = ' + num(s['off_road_time'], '.2f') + ' s' if s['off_road'] else 'no'}")
    print(f"  real-time factor  {num(s['real_time_factor'], '.1f')}x  (SUMO {s['time_sumo']:.2f} s, control "
          f"{s['time_control']:.2f} s, dynamics {s['time_dynamics']:.2f} s, checks {s['time_checks']:.2f} s)")
    if s["unverified_steps"]:
        print(f"WARNING: on {s['unverified_steps']} steps a human's relative state lay off the value function's "
              "grid beyond its trust margin (unverified, reachability.off_grid): V did not vouch for those steps",
              file=sys.stderr)
    if args.out:
        print(f"  wrote {args.out}/log.parquet and {args.out}/summary.json")
    return 0
