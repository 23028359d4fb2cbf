"""Batch throughput: cases per hour of the demo sweep on 1 and 2 local workers, and the scaling ratio.

Usage: python benchmarks/bench_batch.py [--seeds 1] [--workers 1 2]
Each worker count runs the same cases into a fresh temporary folder (value function and network are built
before timing starts).
"""

from __future__ import annotations

import argparse
import tempfile
import time

from weaving_cosim.batch import run_batch, sweep_from_dict
from weaving_cosim.batch.runner import prebuild
from weaving_cosim.commands.demo import DEMO_SWEEP
from weaving_cosim.scenario import read_toml


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    spec = read_toml(DEMO_SWEEP, "sweep")
    spec["seeds"] = {"start": 1, "count": args.seeds}
    sweep = sweep_from_dict(spec, str(DEMO_SWEEP), DEMO_SWEEP.parent)
    prebuild(sweep, sweep.cases)
    rates = {}
    for workers in args.workers:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            result = run_batch(sweep, out, workers=workers, progress=False)
            wall = time.perf_counter() - t0
        assert not result.failed, result.failed
        rates[workers] = len(sweep.cases) / wall * 3600
        sim = result.summary["wall_time"].median()
        print(f"{workers} worker(s): {len(sweep.cases)} cases in {wall:6.1f} s = {rates[workers]:6.0f} cases/h "
              f"(median case run {sim:.1f} s in its process)")
    if 1 in rates and len(rates) > 1:
        for w, r in rates.items():
            if w != 1:
                print(f"scaling 1 -> {w} workers: {r / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
