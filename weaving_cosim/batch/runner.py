"""Run every case of a sweep, on local worker processes or a Dask cluster, resumably.

Each case runs in its own child process (``weaving_cosim.batch.worker``) under a wall-clock limit, so a
crash or hang is recorded as that case's failure and the batch goes on; local cases run in children forked
by warm fork servers (``forkserver``: no interpreter start-up, value-function load or kernel loading per
case), Dask cases in fresh interpreters.  ``execute_case`` is the unit of
work on both back ends: local runs call it from a thread pool (``workers`` at a time), Dask runs submit it
to the cluster (the output folder must then be visible to the workers).  Rerunning a batch on the same
folder runs only the cases that are not done (missing, failed, interrupted, or with unreadable files).

Locks (``lock``): a batch holds its folder's ``batch.lock`` from start to end (a second batch on the folder
is refused, naming the holder); ``execute_case`` holds the case's ``case.lock`` from before it writes
``case.json`` until the worker has exited and shares it with the worker, so no case runs twice at once.
Workers end with their parent: each asks the kernel for SIGKILL when its parent dies
(``worker``; this covers SIGKILL of the runner), and on Ctrl-C / SIGTERM (or any error)
the runner stops the workers it started, records their cases as ``interrupted`` and writes no summary
table.  A Dask task already running cannot be stopped: it finishes, and its case lock keeps a resumed
batch from running the case at the same time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from ..atomic import atomic_write_json
from .lock import LockedError, describe
from .store import ResultStore, case_lock, check_case_dir, discard_results, remove_temporaries
from .sweep import Sweep, case_dict
from .forkserver import ForkServer, available as fork_servers_available
from .worker import worker_command

CASE_LOCK_WAIT = 30.0
"""Seconds a case waits for its folder's lock (a worker of a killed batch ends well within it)."""
STOP_GRACE = 5.0
"""Seconds stopped workers get to exit after SIGTERM before SIGKILL."""


@dataclass(frozen=True)
class BatchResult:
    """What a batch left in its folder: the summary table and the cases that failed (id -> error)."""

    out_dir: Path
    summary: pd.DataFrame
    failed: dict[str, str]
    ran: int
    skipped: int


class WorkerSet:
    """The worker processes of one batch, so that Ctrl-C / SIGTERM can stop them all.  With ``warm`` the
    cases run in children of fork servers (``forkserver``: no interpreter start-up per case), else each in
    a fresh ``worker_command`` process."""

    def __init__(self, warm: bool = False) -> None:
        self._lock = threading.Lock()
        self._procs: set = set()
        self._servers: set[ForkServer] = set()
        self._idle: list[ForkServer] = []
        self.warm = warm
        self.stopping = threading.Event()

    def start(self, case_dir: Path, lock_fd: int, stderr, on_start=None):
        """Start the case in ``case_dir`` holding ``lock_fd`` (a Popen-like object, or None once ``stop``
        was called); ``on_start(pid)`` runs before any ``stop`` acts on it."""
        if self.warm:
            return self._start_warm(case_dir, lock_fd, stderr.fileno(), on_start)
        with self._lock:
            if self.stopping.is_set():
                return None
            proc = subprocess.Popen(worker_command(case_dir, os.getpid()), stdout=subprocess.DEVNULL,
                                    stderr=stderr, pass_fds=(lock_fd,))
            self._started(proc, on_start)
            return proc

    def _start_warm(self, case_dir: Path, lock_fd: int, stderr_fd: int, on_start):
        with self._lock:
            if self.stopping.is_set():
                return None
            server = self._idle.pop() if self._idle else ForkServer()
            self._servers.add(server)
        try:
            proc = server.run(case_dir, lock_fd, stderr_fd)  # the first case of a server waits for its preload
        except RuntimeError:
            self._drop(server)
            raise
        with self._lock:
            self._started(proc, on_start)
            if self.stopping.is_set():  # ``stop`` ran while the server forked: it did not see this case
                proc.kill()
        return proc

    def _started(self, proc, on_start) -> None:
        self._procs.add(proc)
        try:
            if on_start is not None:
                on_start(proc.pid)
        except BaseException:
            proc.kill()
            proc.wait()
            raise

    def _drop(self, server: ForkServer) -> None:
        with self._lock:
            self._servers.discard(server)
        server.close()

    def finished(self, proc) -> None:
        with self._lock:
            self._procs.discard(proc)
            server = getattr(proc, "server", None)
            if server is not None and server.alive and not self.stopping.is_set():
                self._idle.append(server)
                return
        if server is not None:
            self._drop(server)

    def stop(self, grace: float = STOP_GRACE) -> None:
        """Start no more workers; SIGTERM the running ones, SIGKILL those still alive ``grace`` s later;
        end the fork servers."""
        with self._lock:
            self.stopping.set()
            procs = list(self._procs)
        for proc in procs:
            proc.terminate()
        deadline = time.monotonic() + grace
        for proc in procs:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        with self._lock:
            servers, self._idle = list(self._servers), []
            self._servers.clear()
        for server in servers:
            server.close()


def case_spec(sweep: Sweep, case) -> dict:
    """The content of a case's ``case.json``: the case and its fully resolved scenario."""
    return {**case.to_json(), "scenario": case_dict(sweep.base, case),
            "source": f"{sweep.source} [case {case.case_id}: {case.label()}]"}


def execute_case(case_dir: str, spec: dict, timeout: float | None, workers: WorkerSet | None = None,
                 on_start=None) -> dict:
    """Run case ``spec`` (``case_spec``) in ``case_dir`` in a worker process, holding the case lock;
    returns {status: done | failed | interrupted, error, seconds}.

    A case whose results are already complete for this ``spec`` (finished by the worker of an interrupted
    batch) is done without running.  A non-zero exit, a signal, or running past ``timeout`` [s] (the
    worker is killed) is a failure whose error says which; ``on_start(pid)`` is called when the worker runs.
    """
    d, t0 = Path(case_dir), time.perf_counter()
    workers = workers or WorkerSet()
    if workers.stopping.is_set():
        return _outcome(t0, "interrupted", "the batch was stopping")
    lock = case_lock(d)
    try:
        lock.acquire(wait=CASE_LOCK_WAIT, stop=workers.stopping)
    except LockedError as exc:
        return _outcome(t0, "interrupted" if workers.stopping.is_set() else "failed", str(exc))
    try:
        remove_temporaries(d)
        if check_case_dir(d) is None and _read_json(d / "case.json") == _as_written(spec):
            return _outcome(t0, "done")
        atomic_write_json(d / "case.json", spec)
        discard_results(d)
        return _run_worker(d, lock.fd, timeout, workers, on_start, t0)
    finally:
        lock.release()


def _run_worker(d: Path, lock_fd: int, timeout, workers: WorkerSet, on_start, t0: float) -> dict:
    with open(d / "stderr.txt", "wb") as err:
        proc = workers.start(d, lock_fd, err, on_start)
        if proc is None:
            return _outcome(t0, "interrupted", "the batch was stopping")
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            discard_results(d)  # one that finished as it was killed: the verdict "failed" stands, and reruns
            return _outcome(t0, "failed", f"timed out after {timeout:g} s")
        finally:
            workers.finished(proc)
    if code == 0:
        return _outcome(t0, "done")
    if workers.stopping.is_set():
        return _outcome(t0, "interrupted", "stopped with the batch")
    if code < 0:
        return _outcome(t0, "failed", f"killed by signal {signal.Signals(-code).name}")
    lines = (d / "stderr.txt").read_text(errors="replace").strip().splitlines()
    return _outcome(t0, "failed", f"exit code {code}: {lines[-1] if lines else 'no error output'}")


def _outcome(t0: float, status: str, error: str = "") -> dict:
    return {"status": status, "error": error, "seconds": time.perf_counter() - t0}


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _as_written(obj) -> object:
    """``obj`` as it reads back from ``atomic_write_json``."""
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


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
              timeout: float | None = 600.0, force: bool = False, progress: bool = True,
              warm: bool = True) -> BatchResult:
    """Run the cases of ``sweep`` not done yet into ``out_dir``, holding its batch lock; see the module
    docstring.  The summary table is written when every submitted case has ended.  ``warm``: local cases
    run in children of fork servers (``forkserver``; where available), else each in a fresh interpreter."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be > 0 s, got {timeout}")
    store = ResultStore(out_dir)
    with store.lock().acquire() as lock:
        if lock.previous:
            print(f"{out_dir}: taking over the batch lock of {describe(lock.previous)}, which has ended",
                  file=sys.stderr)
        store.open_for(sweep, force=force)
        problems = {c.case_id: store.check_case(c.case_id) for c in sweep.cases}
        manifest = store.reconcile(problems)
        todo = [c for c in sweep.cases if problems[c.case_id] is not None]
        for case in todo:
            if problems[case.case_id] != "no summary":
                print(f"case {case.case_id}: {problems[case.case_id]}; running it again", file=sys.stderr)
        prebuild(sweep, todo)
        failed = _run_cases(store, sweep, todo, manifest, workers, scheduler, timeout, progress, warm)
        summary = store.summaries([c.case_id for c in sweep.cases])
        store.write_summary_table(summary)
    return BatchResult(out_dir=Path(out_dir), summary=summary, failed=failed, ran=len(todo),
                       skipped=len(sweep.cases) - len(todo))


def _run_cases(store: ResultStore, sweep: Sweep, todo, manifest: dict, workers: int, scheduler: str | None,
               timeout: float | None, progress: bool, warm: bool) -> dict[str, str]:
    """Submit ``todo`` and record each outcome; on any exception (Ctrl-C, SIGTERM) stop the workers and
    mark the cases that did not end ``interrupted``.  Returns the failed cases (id -> error)."""
    failed: dict[str, str] = {}
    bar = tqdm(total=len(todo), desc=f"batch {sweep.name}", unit="case", disable=not progress,
               initial=0, dynamic_ncols=True)
    running, futures = WorkerSet(warm=scheduler is None and warm and fork_servers_available()), {}
    client = pool = None
    try:
        if scheduler:
            from dask.distributed import Client  # optional extra: pip install 'weaving-cosim[dask]'

            client = Client(scheduler)
        else:
            pool = ThreadPoolExecutor(max_workers=workers)
        for case in todo:
            d = store.case_dir(case.case_id)
            d.mkdir(parents=True, exist_ok=True)
            attempts = manifest.get(case.case_id, {}).get("attempts", 0) + 1
            store.update(case.case_id, status="queued", error="", attempts=attempts)
            spec = case_spec(sweep, case)
            fut = (client.submit(execute_case, str(d), spec, timeout, pure=False) if client is not None else
                   pool.submit(execute_case, str(d), spec, timeout, running, partial(store.mark_running, case.case_id)))
            futures[fut] = case
        completed = as_completed(list(futures)) if client is None else _dask_as_completed(futures)
        for fut in completed:
            case = futures[fut]
            outcome = fut.result()
            if outcome["status"] == "done" and store.check_case(case.case_id) is not None:
                outcome = {**outcome, "status": "failed", "error": store.check_case(case.case_id)}
            store.update(case.case_id, **outcome)
            del futures[fut]  # only now: a Ctrl-C before this line leaves it to the ``finally`` below
            if outcome["status"] != "done":
                failed[case.case_id] = outcome["error"]
                bar.write(f"case {case.case_id} ({case.label()}) failed: {outcome['error']}")
            bar.update(1)
    finally:  # after Ctrl-C / SIGTERM: drop the queued cases, stop the running ones
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        running.stop()
        bar.close()
        if pool is not None:
            pool.shutdown(wait=True)
        if client is not None:
            client.cancel(list(futures))
            client.close()
        if futures:
            store.update_many([c.case_id for c in futures.values()], status="interrupted",
                              error="the batch stopped before the case ended")
    return failed
def _dask_as_completed(futures):
    from dask.distributed import as_completed as dask_as_completed

    return dask_as_completed(list(futures))
