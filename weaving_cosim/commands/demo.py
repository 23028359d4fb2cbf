"""``weaving-cosim demo``: the README's main job -- a small weaving sweep and its safety report."""

from __future__ import annotations

import argparse

from ..cache_dir import add_cache_dir_argument, with_cache_dir
from pathlib import Path

DEMO_SWEEP = Path(__file__).resolve().parents[2] / "sumo_scenarios" / "sweeps" / "demo.toml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the demo sweep (3 controllers x 3 human behaviours x seeds) and report",
                       description="Build what the demo needs (SUMO network, the default HJI value function, "
                                   "cached), run sumo_scenarios/sweeps/demo.toml on local workers and write the "
                                   "HTML safety report. Rerunning resumes the batch.")
    p.add_argument("--out", default="results/demo", help="output folder (default results/demo)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--seeds", type=int, default=None, help="number of seeds per case (default: the sweep file's count)")
    p.add_argument("--force", action="store_true", help="overwrite a folder holding another sweep's results")
    add_cache_dir_argument(p)
    p.set_defaults(func=run)


@with_cache_dir
def run(args: argparse.Namespace) -> int:
    from analysis.report import headline_table, result_in_words, write_report

    from ..batch import run_batch, sweep_from_dict
    from ..scenario import read_toml

    spec = read_toml(DEMO_SWEEP, "sweep")
    if args.seeds is not None:
        if args.seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
        spec["seeds"] = {"start": 1, "count": args.seeds}
    sweep = sweep_from_dict(spec, str(DEMO_SWEEP), DEMO_SWEEP.parent)
    print(f"demo: {len(sweep.cases)} cases ({sweep.source})")
    result = run_batch(sweep, args.out, workers=args.workers, force=args.force)
    report = write_report(args.out)
    table = headline_table(result.summary)
    cols = [c for c in ("controller", "humans.0.behaviour", "n", "collided", "safe_start_n",
                        "collided_given_safe_start", "min_V", "min_distance",
                        "intervention_fraction", "mean_lateral_deviation", "weave_completed") if c in table.columns]
    print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    for sentence in result_in_words(result.summary):
        print(sentence)
    print(f"failed cases: {len(result.failed)}" if result.failed else "all cases done")
    print(f"report: {report}")
    return 1 if result.failed else 0
