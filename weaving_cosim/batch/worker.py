"""Run one batch case in a worker process: ``worker_command(CASE_DIR, PARENT_PID)``.

Reads ``CASE_DIR/case.json`` (the case and its resolved scenario dict), runs the co-simulation and writes
``log.parquet`` then ``summary.json`` atomically (the summary last, marking the case done).  One case
per process: libsumo holds one simulation per process.  The worker ends with its parent: its first
statements, before any import of this package (numba alone takes a second), ask Linux for SIGKILL when
the parent dies (``prctl(PR_SET_PDEATHSIG)``; at once, even inside SUMO; the next batch removes what it
left) and exit if the parent is already gone.  SIGTERM and SIGINT stop it with exit code 143 / 130 and
nothing written under a final name.  It runs under the case lock its parent holds and passed it
(``runner.execute_case``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..interrupt import exit_code, handle_sigterm
from ..runlog.io import write_log, write_summary
from ..runlog.traffic import TRAFFIC_FILE, write_traffic
from .draws import DRAWN_PREFIX


_BOOT = """import ctypes, os, signal, sys
if sys.platform.startswith("linux") and ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0) != 0:
    sys.exit("worker: prctl(PR_SET_PDEATHSIG) failed")
if os.getppid() != int(sys.argv[2]):
    sys.exit("worker: parent process is gone")
from weaving_cosim.batch.worker import main
sys.exit(main())
"""
"""The worker's program (``python -c``): PR_SET_PDEATHSIG = 1 (prctl(2)), then ``main``."""


def worker_command(case_dir: Path, parent_pid: int) -> list[str]:
    """Command line of a worker for ``case_dir`` that dies with process ``parent_pid`` (see the docstring)."""
    return [sys.executable, "-c", _BOOT, str(case_dir), str(parent_pid)]


def run_case_dir(case_dir: Path, value_function=None) -> dict:
    """Run the case and write its files; the summary row is the case's id, seed and overrides and the run's
    summary (``runlog.summary.summarize``: outcome and safety statistics).  ``value_function``: the one
    ``cosim.components.make_value_function`` gives for the case's scenario, already loaded (``forkserver``),
    else None (loaded here)."""
    from ..cosim import run_scenario
    from ..scenario import scenario_from_dict

    spec = json.loads((case_dir / "case.json").read_text())
    scenario = scenario_from_dict(spec["scenario"], spec["source"])
    t0 = time.perf_counter()
    result = run_scenario(scenario, value_function=value_function)
    wall = time.perf_counter() - t0
    write_log(case_dir / "log.parquet", result.log)
    write_traffic(case_dir / TRAFFIC_FILE, result.traffic)
    summary = {"case_id": spec["case_id"], "seed": spec["seed"], "scenario": scenario.name,
               **{k: v for k, v in spec["overrides"]}, **{DRAWN_PREFIX + k: v for k, v in spec.get("draws", [])},
               **result.summary, "wall_time": wall}
    write_summary(case_dir / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m weaving_cosim.batch.worker CASE_DIR PARENT_PID", file=sys.stderr)
        return 2
    return run_case(Path(argv[0]))


def run_case(case_dir: Path, value_function=None) -> int:
    """``run_case_dir`` with SIGTERM / Ctrl-C ending it with exit code 143 / 130; returns the exit code."""
    try:
        with handle_sigterm():
            run_case_dir(case_dir, value_function)
    except KeyboardInterrupt as exc:
        print(f"worker: {str(exc) or 'interrupted'}", file=sys.stderr)
        return exit_code(exc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
