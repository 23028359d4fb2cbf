"""Batch hardening (issue 12, item 2): folder and case locks, workers that die with their parent, true
manifest states after a crash, canonical parameter values, duplicates and ``seed`` refused; the slow
soak test kills a 50-case batch five times."""

import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from weaving_cosim.atomic import TMP_SUFFIX
from weaving_cosim.batch import load_sweep, run_batch, runner
from weaving_cosim.batch.lock import FileLock, LockedError, process_start
from weaving_cosim.batch.runner import case_spec, execute_case
from weaving_cosim.batch.store import ResultStore

DATA = Path(__file__).resolve().parents[1] / "data"
TIMING = ("real_time_factor", "wall_time", "time_", "control_time")


def write_sweep(tmp_path: Path, params: str, seeds: str = "[1]", mode: str = "product") -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'name = "h"\nbase = "{DATA / "batch_base.toml"}"\nmode = "{mode}"\nseeds = {seeds}\n'
                    f'[parameters]\n{params}')
    return path


def fast_sweep(tmp_path: Path, seeds: int, durations=(1.0,)) -> Path:
    """Short cases: the safe controller with the analytic value function."""
    return write_sweep(tmp_path, '"robot.controller" = ["safe"]\n"value_function.path" = ["analytic"]\n'
                                 f'"duration" = {list(durations)}\n', seeds=f"{{ start = 1, count = {seeds} }}")


def alive(pid: int) -> bool:
    return process_start(pid) is not None


def processes_mentioning(text: str) -> list[int]:
    """Live (non-zombie) processes whose command line contains ``text``."""
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and int(proc.name) != os.getpid():
            try:
                if text.encode() in (proc / "cmdline").read_bytes() and alive(int(proc.name)):
                    found.append(int(proc.name))
            except OSError:
                pass
    return found


def fork_servers_of(parent: int) -> list[int]:
    """Live fork servers (``weaving_cosim.batch.forkserver``) started by process ``parent``."""
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                args = (proc / "cmdline").read_bytes().split(b"\0")
                ppid = (proc / "stat").read_text().rpartition(")")[2].split()[1] if alive(int(proc.name)) else None
            except OSError:
                continue
            if len(args) > 3 and b"forkserver import serve" in args[2] and ppid == str(parent):
                found.append(int(proc.name))
    return found


def read_manifest(out: Path) -> dict:
    try:
        return json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return {}


def running_entries(out: Path) -> dict:
    return {k: v for k, v in read_manifest(out).items() if v.get("status") == "running"}


def leftovers(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.endswith(TMP_SUFFIX) or p.name.endswith(".lock")]


def deterministic(summary: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in summary.columns if not c.startswith(TIMING)]
    return summary[cols].sort_values("case_id").reset_index(drop=True)


# --- sweeps: canonical values, duplicates, seed ---------------------------------------------------------

def test_two_spellings_of_one_value_are_one_case(tmp_path):
    a = load_sweep(write_sweep(tmp_path, '"duration" = [2]\n'))
    b = load_sweep(write_sweep(tmp_path, '"duration" = [2.0]\n'))
    assert [c.case_id for c in a.cases] == [c.case_id for c in b.cases]
    assert a.fingerprint() == b.fingerprint() and a.cases[0].overrides == (("duration", 2.0),)


@pytest.mark.parametrize("params, mode, message", [
    ('"duration" = [2, 2.0]\n', "product", r"'parameters.\"duration\"' lists the value 2.0 twice \(entries 1 and 2"),
    ('"robot.controller" = ["safe", "tracking", "safe"]\n"value_function.path" = ["analytic"]\n', "product",
     r"'parameters.\"robot.controller\"' lists the value 'safe' twice \(entries 1 and 3"),
    ('"duration" = [1.0, 2.0, 1]\n"robot.speed" = [8.0, 9.0, 8]\n', "zip", "entries 1 and 3 of the parameter lists"),
    ('"seed" = [1, 2]\n', "product", r"'parameters.\"seed\"': seeds are set by the top-level key 'seeds'"),
])
def test_duplicate_values_and_seed_parameter_are_refused(tmp_path, params, mode, message):
    path = write_sweep(tmp_path, params, mode=mode)
    with pytest.raises(ValueError, match=message) as exc:
        load_sweep(path)
    assert str(path) in str(exc.value)


def test_zip_may_repeat_a_value_in_one_list(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, '"duration" = [1.0, 1.0]\n"robot.speed" = [8.0, 9.0]\n', mode="zip"))
    assert len({c.case_id for c in sweep.cases}) == 2


# --- locks -------------------------------------------------------------------------------------------

def test_batch_folder_lock_names_a_live_holder_and_takes_over_a_dead_one(tmp_path, capsys):
    sweep = load_sweep(fast_sweep(tmp_path, seeds=1))
    out = tmp_path / "out"
    with ResultStore(out).lock().acquire():
        with pytest.raises(LockedError, match=f"batch folder {out} is locked by pid {os.getpid()} on host "
                                              f"{socket.gethostname()}"):
            run_batch(sweep, out, progress=False)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / "batch.lock").write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(), "since": "then"}))
    assert run_batch(sweep, out, progress=False).failed == {}
    assert f"taking over the batch lock of pid {dead.pid}" in capsys.readouterr().err
    assert not leftovers(out)


def test_lock_file_naming_a_live_process_is_not_taken_even_if_flock_is_free(tmp_path):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        path = tmp_path / "x.lock"
        path.write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname(),
                                    "start": process_start(sleeper.pid)}))
        with pytest.raises(LockedError, match=f"pid {sleeper.pid}.*flock was free"):
            FileLock(path, "test folder").acquire()
        path.write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname(), "start": 1}))  # pid reused
        with FileLock(path, "test folder").acquire() as lock:
            assert lock.previous["pid"] == sleeper.pid
        assert not path.exists()
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_locked_case_is_not_run_and_a_complete_one_is_not_rerun(tmp_path, monkeypatch):
    sweep = load_sweep(fast_sweep(tmp_path, seeds=1))
    out = tmp_path / "out"
    run_batch(sweep, out, progress=False)
    case = sweep.cases[0]
    d = ResultStore(out).case_dir(case.case_id)
    summary = (d / "summary.json").read_bytes()
    # complete for this spec (e.g. finished by a task of an earlier batch): done without running
    outcome = execute_case(str(d), case_spec(sweep, case), timeout=60)
    assert outcome["status"] == "done" and outcome["seconds"] < 1.0
    assert (d / "summary.json").read_bytes() == summary
    # a case somebody else holds: not run, the error names the holder
    monkeypatch.setattr(runner, "CASE_LOCK_WAIT", 0.5)
    (d / "summary.json").unlink()
    with FileLock(d / "case.lock", "held by the test").acquire():
        outcome = execute_case(str(d), case_spec(sweep, case), timeout=60)
    assert outcome["status"] == "failed" and f"locked by pid {os.getpid()}" in outcome["error"]
    assert not (d / "summary.json").exists()


class LateWorker:
    """Test double of a worker process that writes complete results just as its timeout runs out."""

    pid = 0

    def __init__(self, case_dir: Path) -> None:
        self.case_dir = case_dir

    def wait(self, timeout=None):
        if timeout is None:
            return -signal.SIGKILL
        (self.case_dir / "log.parquet").write_bytes(b"a log")
        (self.case_dir / "summary.json").write_text("{}")
        raise subprocess.TimeoutExpired("worker", timeout)

    def kill(self) -> None:
        pass


class LateWorkers(runner.WorkerSet):
    def start(self, case_dir, lock_fd, stderr, on_start=None):
        return LateWorker(Path(case_dir))


def test_a_case_that_timed_out_keeps_no_result_even_one_written_at_the_deadline(tmp_path):
    """The verdict and the folder agree: a timed-out case is failed and holds no result, so a resume reruns
    it (a fast case could finish as the runner killed it, and the resume then skipped it as done)."""
    sweep = load_sweep(fast_sweep(tmp_path, seeds=1))
    case = sweep.cases[0]
    d = ResultStore(tmp_path / "out").case_dir(case.case_id)
    d.mkdir(parents=True)
    outcome = execute_case(str(d), case_spec(sweep, case), timeout=0.3, workers=LateWorkers())
    assert outcome["status"] == "failed" and "timed out after 0.3 s" in outcome["error"]
    assert not (d / "summary.json").exists() and not (d / "log.parquet").exists()


# --- crashes: workers die with the parent, the manifest is made true on resume -------------------------

def start_batch(sweep_path: Path, out: Path, workers: int = 2) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "weaving_cosim.cli", "batch", str(sweep_path), "--out", str(out),
                             "--workers", str(workers), "--no-progress"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def wait_for(predicate, proc: subprocess.Popen, limit: float = 120.0):
    deadline = time.time() + limit
    while time.time() < deadline:
        value = predicate()
        if value:
            return value
        assert proc.poll() is None, f"batch ended early: {proc.stderr.read().decode()[-500:]}"
        time.sleep(0.05)
    pytest.fail("timed out waiting for the batch")


def test_kill_9_of_the_parent_ends_its_workers_and_resume_reruns_the_interrupted_cases(tmp_path):
    sweep_path, out = fast_sweep(tmp_path, seeds=4, durations=(20.0,)), tmp_path / "out"
    proc = start_batch(sweep_path, out)
    try:
        running = wait_for(lambda: running_entries(out) if len(running_entries(out)) == 2 else None, proc)
        servers = fork_servers_of(proc.pid)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert len(servers) == 2, "the local cases run in fork servers' children"
    pids = [v["pid"] for v in running.values()] + servers
    deadline = time.time() + 5
    while any(alive(p) for p in pids) and time.time() < deadline:
        time.sleep(0.05)
    assert not any(alive(p) for p in pids), "a worker or fork server outlived its parent"
    assert not processes_mentioning(str(out))
    stale = read_manifest(out)
    assert {k for k, v in stale.items() if v["status"] == "running"} == set(running)
    store = ResultStore(out)
    # a case can write its results between the manifest read and the kill (the first server's case runs
    # while the second server starts): complete results are kept, whatever the manifest says
    complete = {k for k in stale if store.check_case(k) is None}
    interrupted = set(running) - complete
    assert interrupted, "no case was still running at the kill"
    result = run_batch(load_sweep(sweep_path), out, progress=False)
    assert result.failed == {} and len(result.summary) == 4
    assert result.skipped == len(complete) and result.ran == 4 - len(complete)
    manifest = read_manifest(out)
    assert {v["status"] for v in manifest.values()} == {"done"}
    assert all("pid" not in v for v in manifest.values())
    assert all(manifest[k]["attempts"] == 2 for k in interrupted)
    assert not leftovers(out)


def test_force_on_another_sweep_discards_its_cases(tmp_path):
    out = tmp_path / "out"
    run_batch(load_sweep(fast_sweep(tmp_path, seeds=1, durations=(1.0,))), out, progress=False)
    old = {p.name for p in (out / "cases").iterdir()}
    other = load_sweep(write_sweep(tmp_path, '"robot.controller" = ["safe"]\n"value_function.path" = ["analytic"]\n'
                                             '"duration" = [1.0]\n"robot.speed" = [8.5]\n'))
    run_batch(other, out, force=True, progress=False)
    assert {p.name for p in (out / "cases").iterdir()} == {c.case_id for c in other.cases} != old


# --- soak --------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_soak_fifty_cases_killed_five_times(tmp_path):
    """kill -9 of the batch parent at five random points, then resume: every case done exactly once (a
    finished case's summary is never rewritten), no orphaned worker, no temporary or lock file left, and
    the summary identical to an uninterrupted run's."""
    sweep_path = fast_sweep(tmp_path, seeds=25, durations=(1.0, 1.5))
    sweep = load_sweep(sweep_path)
    assert len(sweep.cases) == 50
    reference = run_batch(sweep, tmp_path / "reference", progress=False)
    assert reference.failed == {}
    out, rng, finished = tmp_path / "out", random.Random(12), {}
    for kill in range(5):
        proc = start_batch(sweep_path, out)
        seen: set[int] = set()
        deadline = time.time() + rng.uniform(2.0, 20.0)
        while time.time() < deadline and proc.poll() is None:
            seen |= {v["pid"] for v in running_entries(out).values()}
            time.sleep(0.05)
        assert proc.poll() is None, f"batch ended before kill {kill + 1}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        time.sleep(0.5)
        assert not [p for p in seen if alive(p)] and not processes_mentioning(str(out)), "orphaned workers"
        for d in (out / "cases").glob("*"):
            if (d / "summary.json").exists():
                text = (d / "summary.json").read_text()
                assert finished.setdefault(d.name, text) == text, f"case {d.name} ran again after it was done"
    result = run_batch(sweep, out, progress=False)
    assert result.failed == {}
    for case_id, text in finished.items():
        assert (out / "cases" / case_id / "summary.json").read_text() == text
    on_disk = pd.read_parquet(out / "summary.parquet")
    assert len(on_disk) == 50 and sorted(on_disk["case_id"]) == sorted(c.case_id for c in sweep.cases)
    assert {v["status"] for v in read_manifest(out).values()} == {"done"}
    assert not leftovers(out), "temporary or lock files left"
    pd.testing.assert_frame_equal(deterministic(on_disk), deterministic(reference.summary))


def test_fork_server_children_give_the_results_of_fresh_worker_processes(tmp_path):
    sweep = load_sweep(fast_sweep(tmp_path, seeds=2, durations=(2.0,)))
    warm = run_batch(sweep, tmp_path / "warm", progress=False, warm=True)
    cold = run_batch(sweep, tmp_path / "cold", progress=False, warm=False)
    assert warm.failed == {} and cold.failed == {} and len(warm.summary) == 2
    pd.testing.assert_frame_equal(deterministic(warm.summary), deterministic(cold.summary))
