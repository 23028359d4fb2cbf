"""Run every case of a sweep, on local worker processes or a Dask cluster, resumably.

Each case runs in its own child process (``weaving_cosim.batch.worker``) under a wall-clock limit, so a
crash or hang is recorded as that case's failure and the batch goes on.  ``execute_case`` is the unit of
work on both back ends: local runs call it from a thread pool (``workers`` at a time), Dask runs submit it
to the cluster (the output folder must then be visible to the workers).  Rerunning a batch on the same
folder runs only the cases that are missing, failed or whose files are unreadable.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from ..atomic import atomic_write_json
from .store import ResultStore
from .sweep import Sweep, case_dict


@dataclass(frozen=True)
class BatchResult:
    """What a batch left in its folder: the summary table and the cases that failed (id -> error)."""

    out_dir: Path
    summary: pd.DataFrame
    failed: dict[str, str]
    ran: int
    skipped: int


def execute_case(case_dir: str, timeout: float | None) -> dict:
    """Run the case in ``case_dir`` in a child process; returns {status, error, seconds}.

    The child's pid is written to ``case_dir/pid`` while it runs.  A non-zero exit, a signal, or running
    past ``timeout`` [s] (the child is killed) is a failure whose error says which.
    """
    d = Path(case_dir)
    t0 = time.perf_counter()
    with open(d / "stderr.txt", "wb") as err:
        proc = subprocess.Popen([sys.executable, "-m", "weaving_cosim.batch.worker", str(d)],
                                stdout=subprocess.DEVNULL, stderr=err)
        (d / "pid").write_text(str(proc.pid))
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return {"status": "failed", "error": f"timed out after {timeout:g} s",
                    "seconds": time.perf_counter() - t0}
        finally:
            (d / "pid").unlink(missing_ok=True)
    seconds = time.perf_counter() - t0
    if code == 0:
        return {"status": "done", "error": "", "seconds": seconds}
    if code < 0:
        error = f"killed by signal {signal.Signals(-code).name}"
    else:
        lines = (d / "stderr.txt").read_text(errors="replace").strip().splitlines()
        error = f"exit code {code}: {lines[-1] if lines else 'no error output'}"
    return {"status": "failed", "error": error, "seconds": seconds}


def prepare_case(store: ResultStore, sweep: Sweep, case) -> Path:
    d = store.case_dir(case.case_id)
    d.mkdir(parents=True, exist_ok=True)
    atomic_write_json(d / "case.json", {**case.to_json(), "scenario": case_dict(sweep.base, case),
                                        "source": f"{sweep.source} [case {case.case_id}: {case.label()}]"})
    for stale in ("summary.json", "log.parquet"):
        (d / stale).unlink(missing_ok=True)
    return d


def prebuild(sweep: Sweep, cases) -> None:
    """Build, once and here, the networks and value functions the cases need (cached on disk), so that
    workers neither build them concurrently nor each fail late on a missing one."""
    from ..cosim import build_network
    from ..cosim.components import make_value_function

    networks, value_functions = set(), {}
    for case in cases:
        scenario = sweep.scenario(case)
        networks.add(scenario.sumo.network)
        key = (scenario.value_function.path, scenario.robot.controller, tuple(h.behaviour for h in scenario.humans))
        value_functions.setdefault(key, scenario)
    for name in sorted(networks):
        build_network(name)
    for scenario in value_functions.values():
        make_value_function(scenario)


def run_batch(sweep: Sweep, out_dir: str | Path, workers: int = 2, scheduler: str | None = None,
              timeout: float | None = 600.0, force: bool = False, progress: bool = True) -> BatchResult:
    """Run the missing or failed cases of ``sweep`` into ``out_dir``; see the module docstring."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be > 0 s, got {timeout}")
    store = ResultStore(out_dir)
    store.open_for(sweep, force=force)
    manifest = store.manifest()
    todo = []
    for case in sweep.cases:
        problem = store.check_case(case.case_id)
        if problem is None and manifest.get(case.case_id, {}).get("status") == "done":
            continue
        if problem is None:  # results complete but the manifest missed it (interrupted before updating)
            store.update(case.case_id, status="done", error="")
            continue
        if problem != "no summary":
            print(f"case {case.case_id}: {problem}; running it again", file=sys.stderr)
        todo.append(case)
    prebuild(sweep, todo)
    failed: dict[str, str] = {}
    bar = tqdm(total=len(todo), desc=f"batch {sweep.name}", unit="case", disable=not progress,
               initial=0, dynamic_ncols=True)
    client = pool = None
    try:
        if scheduler:
            from dask.distributed import Client  # optional extra: pip install 'weaving-cosim[dask]'

            client = Client(scheduler)
            submit = client.submit
        else:
            pool = ThreadPoolExecutor(max_workers=workers)
            submit = pool.submit
        futures: dict[Future, object] = {}
        for case in todo:
            d = prepare_case(store, sweep, case)
            attempts = manifest.get(case.case_id, {}).get("attempts", 0) + 1
            store.update(case.case_id, status="queued", error="", attempts=attempts)
            kwargs = {"pure": False} if client is not None else {}
            futures[submit(execute_case, str(d), timeout, **kwargs)] = case
        completed = as_completed(futures) if client is None else _dask_as_completed(futures)
        for fut in completed:
            case = futures[fut]
            outcome = fut.result()
            if outcome["status"] == "done" and store.check_case(case.case_id) is not None:
                outcome = {**outcome, "status": "failed", "error": store.check_case(case.case_id)}
            store.update(case.case_id, **outcome)
            if outcome["status"] != "done":
                failed[case.case_id] = outcome["error"]
                bar.write(f"case {case.case_id} ({case.label()}) failed: {outcome['error']}")
            bar.update(1)
    finally:  # on Ctrl-C: start no further case (running ones get the same SIGINT and stop)
        bar.close()
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if client is not None:
            client.close()
    summary = store.summaries([c.case_id for c in sweep.cases])
    store.write_summary_table(summary)
    return BatchResult(out_dir=Path(out_dir), summary=summary, failed=failed, ran=len(todo),
                       skipped=len(sweep.cases) - len(todo))


def _dask_as_completed(futures):
    from dask.distributed import as_completed as dask_as_completed

    return dask_as_completed(list(futures))
