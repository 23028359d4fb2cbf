"""Wall time of ``weaving-cosim --help`` (a fresh interpreter each run): median, min and max of N runs.

    .venv/bin/python benchmarks/bench_cli_help.py [--runs 10] [--exe .venv/bin/weaving-cosim]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--exe", default=".venv/bin/weaving-cosim")
    args = ap.parse_args()
    times = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        subprocess.run([args.exe, "--help"], check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    print(f"{args.exe} --help: median {statistics.median(times):.3f} s, min {min(times):.3f} s, "
          f"max {max(times):.3f} s over {args.runs} runs")


if __name__ == "__main__":
    main()
