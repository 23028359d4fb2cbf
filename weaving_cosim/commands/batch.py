"""``weaving-cosim batch SWEEP.toml --out DIR``: run a scenario sweep, resumably."""

from __future__ import annotations

import argparse

from ..cache_dir import add_cache_dir_argument, with_cache_dir


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("batch", help="run every case of a sweep file (resumes an interrupted batch)",
                       description="Expand a sweep TOML file over its parameter lists and seeds and run every "
                                   "case, one process per case; rerunning on the same --out runs only the "
                                   "cases not done (missing, failed or interrupted).  One batch per folder "
                                   "at a time; Ctrl-C or SIGTERM stops the workers and writes no summary.")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--out", required=True, help="output folder (one sweep per folder)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (e.g. tcp://host:8786); needs the 'dask' extra")
    p.add_argument("--timeout", type=float, default=900.0, help="per-case wall-clock limit [s] (default 900)")
    p.add_argument("--force", action="store_true", help="overwrite a folder holding another sweep's results")
    p.add_argument("--report", action="store_true", help="write the HTML report when the batch ends")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cache_dir_argument(p)
    p.set_defaults(func=run)


@with_cache_dir
def run(args: argparse.Namespace) -> int:
    from ..batch import load_sweep, run_batch

    sweep = load_sweep(args.sweep)
    result = run_batch(sweep, args.out, workers=args.workers, scheduler=args.scheduler, timeout=args.timeout,
                       force=args.force, progress=not args.no_progress)
    print(f"batch {sweep.name}: {len(sweep.cases)} cases, ran {result.ran}, already done {result.skipped}, "
          f"failed {len(result.failed)}; results in {result.out_dir}")
    for case_id, error in result.failed.items():
        print(f"  failed {case_id}: {error}")
    if args.report:
        from analysis.report import write_report

        print(f"report: {write_report(args.out)}")
    return 1 if result.failed else 0
