"""``weaving-cosim animate RUN_DIR``: a GIF (or MP4 with ffmpeg) of a run's log and traffic file, drawn with
matplotlib (``weaving_cosim.animation``) or highway-env's off-screen renderer (``cosim.highway_render``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("animate", help="write an animation (GIF, or MP4 with ffmpeg) of a run's log",
                       description="Animate a run folder's log.parquet (from 'run --out' or a batch case): the "
                                   "robot, the humans, the traffic boxes (traffic.parquet), the plan, a min-V "
                                   "gauge and a marker while the safety layer intervenes, over the lane lines "
                                   "of the run's road (the network is read from the case's case.json, or given "
                                   "by --network).  --renderer highway-env draws the road and the vehicles with "
                                   "highway-env's off-screen renderer instead (needs the network), for runs of "
                                   "either backend.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="folder holding log.parquet (or the log file itself)")
    p.add_argument("--out", default=None, help="output file, .gif or .mp4 (default RUN_DIR/animation.gif)")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second of the file (default 10)")
    p.add_argument("--every", type=float, default=0.1, help="seconds of the run between frames (default 0.1)")
    p.add_argument("--network", default=None, help="SUMO network of the run, for its lane lines (default: "
                                                   "the one in RUN_DIR/case.json; none: no lane lines)")
    p.add_argument("--renderer", choices=RENDERERS, default=RENDERERS[0],
                   help="matplotlib (default: plan, V gauge, safety marker) or highway-env (road and vehicles)")
    p.set_defaults(func=run)


RENDERERS = ("matplotlib", "highway-env")


def run_network(run_dir: Path) -> str | None:
    """The network named by a batch case's ``case.json`` (None without one)."""
    case = run_dir / "case.json"
    if not case.is_file():
        return None
    try:
        return str(json.loads(case.read_text())["scenario"]["sumo"]["network"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{case}: cannot read key 'scenario.sumo.network' ({exc})") from None


def run(args: argparse.Namespace) -> int:
    from ..animation import check_fps, check_output, render_frames, write_frames
    from ..runlog import read_log, read_traffic

    check_fps(args.fps)
    src = Path(args.run_dir)
    folder = src if src.is_dir() else src.parent
    log, traffic = read_log(src), read_traffic(folder)
    network = args.network or run_network(folder)
    netmap = None
    if network is not None:
        from ..cosim import build_network, load_network_map
        from ..cosim.network import available_networks

        if network not in available_networks():
            raise ValueError(f"--network must be one of {', '.join(map(repr, available_networks()))}, got {network!r}")
        netmap = load_network_map(build_network(network))
    elif args.renderer == "highway-env":
        raise ValueError(f"--renderer highway-env needs the run's network: {folder} has no case.json; pass --network")
    else:
        print(f"animate: {folder} names no network (no case.json) and --network was not given: no lane lines",
              file=sys.stderr)
    out = check_output(Path(args.out) if args.out else folder / "animation.gif")
    if args.renderer == "highway-env":
        from ..cosim.highway_render import render_highway_frames

        frames = render_highway_frames(log, netmap, args.every, traffic)
    else:
        frames = render_frames(log, None if netmap is None else netmap.road, args.every, traffic=traffic)
    path, n = write_frames(frames, out, fps=args.fps)
    print(f"animate: wrote {path} ({n} frames, {n / args.fps:.1f} s at {args.fps:g} fps, {args.renderer}; "
          f"{traffic['t'].nunique() if len(traffic) else 0} traffic snapshots)")
    return 0
