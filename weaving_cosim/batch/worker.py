"""Run one batch case in this process: ``python -m weaving_cosim.batch.worker CASE_DIR``.

Reads ``CASE_DIR/case.json`` (the case and its resolved scenario dict), runs the co-simulation and writes
``log.parquet`` then ``summary.json`` atomically (the summary last, marking the case done).  One case
per process: libsumo holds one simulation per process.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..runlog.io import write_log, write_summary


def run_case_dir(case_dir: Path) -> dict:
    """Run the case and write its files; the summary row is the case's id, seed and overrides and the run's
    summary (``runlog.summary.summarize``: outcome and safety statistics)."""
    from ..cosim import run_scenario
    from ..scenario import scenario_from_dict

    spec = json.loads((case_dir / "case.json").read_text())
    scenario = scenario_from_dict(spec["scenario"], spec["source"])
    t0 = time.perf_counter()
    result = run_scenario(scenario)
    wall = time.perf_counter() - t0
    write_log(case_dir / "log.parquet", result.log)
    summary = {"case_id": spec["case_id"], "seed": spec["seed"], "scenario": scenario.name,
               **{k: v for k, v in spec["overrides"]}, **result.summary, "wall_time": wall}
    write_summary(case_dir / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m weaving_cosim.batch.worker CASE_DIR", file=sys.stderr)
        return 2
    run_case_dir(Path(argv[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
