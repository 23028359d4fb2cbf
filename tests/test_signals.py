"""Ctrl-C (SIGINT) and SIGTERM stop ``run``, ``batch`` and ``demo`` promptly: exit 130 / 143, one line on
stderr, no result that looks complete (issue 12, item 1).  Real subprocesses, real signals."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from weaving_cosim.atomic import TMP_SUFFIX
from weaving_cosim.batch import load_sweep, run_batch
from weaving_cosim.batch.lock import process_start

DATA = Path(__file__).parent / "data"
STOP_LIMIT = 10.0
"""Seconds a command may take to exit after the signal."""
MESSAGE = {signal.SIGINT: (130, "interrupted (SIGINT); unfinished results were not saved"),
           signal.SIGTERM: (143, "terminated (SIGTERM); unfinished results were not saved")}

OSQP_SCRIPT = """
import os, signal, sys, threading, time
from weaving_cosim.control import MPCSettings, NominalTrajectory, TrackingMPC, simulate_closed_loop

# tolerances no solve can meet: the first QP runs until interrupted
settings = MPCSettings(osqp_max_iter=10**9, osqp_eps_abs=1e-30, osqp_eps_rel=1e-30, osqp_check_dualgap=False)
mpc = TrackingMPC(NominalTrajectory.arc(8.0, 0.0, 5.0), settings=settings)
main = threading.main_thread().ident

def interrupt_inside_osqp():
    while True:
        frame = sys._current_frames().get(main)
        name = frame.f_code.co_filename if frame is not None else ""  # OSQP's wrapper, or qp.py calling its extension
        if frame is not None and frame.f_code.co_name == "solve" and ("osqp" in name or name.endswith("qp.py")):
            time.sleep(0.3)
            os.kill(os.getpid(), signal.SIGINT)
            return
        time.sleep(0.01)

threading.Thread(target=interrupt_inside_osqp, daemon=True).start()
try:
    result = simulate_closed_loop(mpc, [0, 0, 0, 8.0, 0, 0], [], duration=0.05)
    print("finished with modes", sorted(set(info.mode for info in result.infos)))
except KeyboardInterrupt as exc:
    print(f"KeyboardInterrupt: {exc}")
"""


def test_osqp_interrupt_becomes_keyboard_interrupt_not_a_hold_step():
    proc = subprocess.run([sys.executable, "-c", OSQP_SCRIPT], capture_output=True, text=True, timeout=120,
                          preexec_fn=terminal_sigint)
    assert "KeyboardInterrupt: OSQP solve interrupted by SIGINT" in proc.stdout, proc.stdout + proc.stderr


def scenario_file(tmp_path: Path) -> Path:
    """The batch base scenario with the robot at 4 m/s: the 120 s run then ends by its duration (about 480 m
    of road), not at the end of the road (86.6 s at 9 m/s, under 7 s of wall time on a quiet machine)."""
    base = (DATA / "batch_base.toml").read_text()
    assert "speed = 9.0\ngoal_lane" in base
    path = tmp_path / "scenario.toml"
    path.write_text(base.replace("speed = 9.0\ngoal_lane", "speed = 4.0\ngoal_lane")
                    + '\n[value_function]\npath = "analytic"\n')
    return path


def terminal_sigint() -> None:
    """In the child before exec: SIGINT as a terminal's foreground command has it.  A shell's background job
    (``cmd &`` without job control, e.g. a CI script started that way) ignores SIGINT, and an ignored signal
    stays ignored across exec, so without this the command under test would never see the Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT,))


def spawn(args: list[str], **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, preexec_fn=terminal_sigint, **kw)


def stop(proc: subprocess.Popen, sig: int, group: bool = False) -> tuple[int, str, float]:
    """Send ``sig`` (to the process group: what Ctrl-C in a terminal does); (exit code, stderr, seconds)."""
    t0 = time.perf_counter()
    os.killpg(proc.pid, sig) if group else proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"still running 60 s after {signal.Signals(sig).name}")
    return proc.returncode, err.decode(), time.perf_counter() - t0


def assert_stopped(rc: int, err: str, seconds: float, sig: int, command: str) -> None:
    code, text = MESSAGE[sig]
    assert rc == code, err
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip() and "%|" not in ln]  # no progress bar
    assert lines == [f"weaving-cosim {command}: {text}"]
    assert seconds < STOP_LIMIT


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGINT, signal.SIGTERM])
def test_run_stops_and_writes_nothing(tmp_path, sig):
    out = tmp_path / "out"
    proc = spawn(["-m", "weaving_cosim.cli", "run", str(scenario_file(tmp_path)), "--controller", "safe",
                  "--duration", "120", "--no-progress", "--out", str(out)])
    time.sleep(random.uniform(4.0, 7.0))  # start-up takes about 3 s: mostly inside the control loop
    assert proc.poll() is None
    assert_stopped(*stop(proc, sig), sig, "run")
    assert not out.exists() or not list(out.iterdir())


def thread_masks(pid: int) -> dict[int, tuple[int, str]]:
    """Thread id -> (its blocked-signal mask, its system call line), from ``/proc``."""
    masks = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        status = dict(line.split(":\t", 1) for line in (task / "status").read_text().splitlines() if ":\t" in line)
        masks[int(task.name)] = (int(status["SigBlk"], 16), (task / "syscall").read_text())
    return masks


RT_SIGTIMEDWAIT = {"x86_64": 128, "aarch64": 137}.get(os.uname().machine)


@pytest.mark.skipif(RT_SIGTIMEDWAIT is None or not Path("/proc/self/task").exists(),
                    reason="reads thread masks and system calls from /proc (Linux x86_64 / aarch64)")
def test_no_thread_of_a_run_can_take_sigint_but_the_relay(tmp_path):
    """Every thread of a running ``run`` (numpy's, Arrow's, the main one) blocks SIGINT but the relay, which
    waits for it in ``sigwait`` (the kernel lists the waited signals as unblocked meanwhile); so OSQP's
    handler, installed during each solve, can never catch a Ctrl-C and drop it (it did: exit 0)."""
    proc = spawn(["-m", "weaving_cosim.cli", "run", str(scenario_file(tmp_path)), "--controller", "safe",
                  "--duration", "120", "--no-progress", "--out", str(tmp_path / "out")])
    try:
        time.sleep(5.0)
        assert proc.poll() is None
        masks = thread_masks(proc.pid)
        takers = [tid for tid, (mask, _) in masks.items() if not mask & (1 << (signal.SIGINT - 1))]
        assert len(masks) >= 3 and len(takers) == 1 and takers[0] != proc.pid, masks
        assert masks[takers[0]][1].split()[0] == str(RT_SIGTIMEDWAIT), masks
        assert_stopped(*stop(proc, signal.SIGINT), signal.SIGINT, "run")
    finally:
        proc.kill()
        proc.communicate()


def wait_running(out: Path, proc: subprocess.Popen, n: int = 2) -> dict:
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            manifest = json.loads((out / "manifest.json").read_text())
        except (OSError, ValueError):
            manifest = {}
        running = {k: v for k, v in manifest.items() if v.get("status") == "running"}
        if len(running) >= n:
            return running
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.05)
    pytest.fail("no cases running within 120 s")


def assert_batch_left_no_result(out: Path, running: dict) -> None:
    assert not any(process_start(v["pid"]) for v in running.values()), "a worker outlived the batch"
    manifest = json.loads((out / "manifest.json").read_text())
    assert {v["status"] for v in manifest.values()} <= {"done", "interrupted"}
    assert all(manifest[k]["status"] == "interrupted" for k in running)
    assert not (out / "summary.parquet").exists() and not (out / "report.html").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith((TMP_SUFFIX, ".lock"))]


def sweep_file(tmp_path: Path, seeds: int = 2) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'name = "sig"\nbase = "{DATA / "batch_base.toml"}"\nseeds = {{ start = 1, count = {seeds} }}\n'
                    '[parameters]\n"robot.controller" = ["safe"]\n"value_function.path" = ["analytic"]\n'
                    '"duration" = [60.0]\n')  # still running when the other case starts (cases start warm: forkserver)
    return path


@pytest.mark.parametrize("sig, group", [(signal.SIGTERM, False), (signal.SIGINT, True)])
def test_batch_stops_its_workers_and_resumes(tmp_path, sig, group):
    sweep, out = sweep_file(tmp_path), tmp_path / "out"
    proc = spawn(["-m", "weaving_cosim.cli", "batch", str(sweep), "--out", str(out), "--no-progress"],
                 start_new_session=True)
    running = wait_running(out, proc)
    time.sleep(random.uniform(0.5, 2.0))
    assert_stopped(*stop(proc, sig, group), sig, "batch")
    assert_batch_left_no_result(out, running)
    result = run_batch(load_sweep(sweep), out, progress=False)
    assert result.failed == {} and len(result.summary) == 2


DEMO = """
import sys
from pathlib import Path
from weaving_cosim.cli import main
from weaving_cosim.commands import demo
demo.DEMO_SWEEP = Path(sys.argv[1])
sys.exit(main(["demo", "--out", sys.argv[2]]))
"""


def test_demo_stops_on_sigint_without_a_report(tmp_path):
    out = tmp_path / "demo"
    proc = spawn(["-c", DEMO, str(sweep_file(tmp_path)), str(out)], start_new_session=True)
    running = wait_running(out, proc)
    assert_stopped(*stop(proc, signal.SIGINT, group=True), signal.SIGINT, "demo")
    assert_batch_left_no_result(out, running)
