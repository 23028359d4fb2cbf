"""Warm worker processes: a fork server per local worker slot, so a case pays no interpreter start-up.

A case run in a fresh interpreter spends seconds before its first step: importing numba, OSQP, libsumo
and pandas, resolving and checking the value-function file and the interpolant's off-grid Lipschitz
constants.  A ``ForkServer`` is a process that has done all of that once; for each case it forks a child
that runs the case exactly as ``worker.main`` does (one case, one process, a fresh libsumo) and reports
the child's exit status.  The child inherits the loaded modules and the value function (copy-on-write).

Protocol (a Unix socket pair): the runner sends ``{"case_dir": ...}`` with the case-lock file descriptor
and the open ``stderr.txt`` attached (``socket.send_fds``), so the child holds the lock and writes its
errors exactly as a ``worker_command`` process does;
the server answers ``{"pid": child}`` when the child runs and ``{"pid": child, "code": c}`` when it ended
(``c`` as ``subprocess.Popen.returncode``: negative for a signal).  Lifetimes: the server asks for SIGKILL
when the runner's thread that started it ends (``PR_SET_PDEATHSIG``), each child asks the same of the
server, so a killed runner leaves no process behind.  The runner stops a case by signalling the child's
pid, as it stops a ``worker_command`` process.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

_BOOT = """import ctypes, os, signal, sys
if sys.platform.startswith("linux") and ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0) != 0:
    sys.exit("fork server: prctl(PR_SET_PDEATHSIG) failed")
if os.getppid() != int(sys.argv[1]):
    sys.exit("fork server: parent process is gone")
from weaving_cosim.batch.forkserver import serve
sys.exit(serve(int(sys.argv[2])))
"""
"""The server's program (``python -c``), as ``worker._BOOT``; argv: parent pid, socket fd."""

PRELOAD = ("weaving_cosim.batch.worker", "weaving_cosim.cosim", "weaving_cosim.control", "weaving_cosim.planning",
           "weaving_cosim.reachability.value_function", "weaving_cosim.cosim.components", "libsumo")
"""Modules the server imports before its first fork."""


def available() -> bool:
    """Fork servers need ``os.fork`` and ``PR_SET_PDEATHSIG`` (Linux)."""
    return sys.platform.startswith("linux") and hasattr(socket, "send_fds")


class ForkServer:
    """The runner's end of one server; one case at a time (``run`` then ``ForkedCase.wait``)."""

    def __init__(self) -> None:
        ours, theirs = socket.socketpair()
        self._sock = ours
        self._proc = subprocess.Popen([sys.executable, "-c", _BOOT, str(os.getpid()), str(theirs.fileno())],
                                      pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                                      stdout=subprocess.DEVNULL)
        theirs.close()
        self._buffer = b""

    def run(self, case_dir: Path, lock_fd: int, stderr_fd: int) -> "ForkedCase":
        """Fork a child that runs the case in ``case_dir`` holding ``lock_fd``, its stderr ``stderr_fd``;
        RuntimeError if the server is gone."""
        try:
            socket.send_fds(self._sock, [json.dumps({"case_dir": str(case_dir)}).encode() + b"\n"],
                            [lock_fd, stderr_fd])
            reply = self._receive(None)
        except (OSError, EOFError) as exc:
            raise RuntimeError(f"fork server (pid {self._proc.pid}) is gone: {exc}") from exc
        return ForkedCase(self, int(reply["pid"]))

    def _receive(self, timeout: float | None) -> dict:
        """The next reply line; TimeoutError after ``timeout`` s, EOFError if the server ended."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while b"\n" not in self._buffer:
            self._sock.settimeout(None if deadline is None else max(1e-3, deadline - time.monotonic()))
            try:
                chunk = self._sock.recv(4096)
            except socket.timeout as exc:
                raise TimeoutError from exc
            if not chunk:
                raise EOFError("the fork server closed its socket")
            self._buffer += chunk
        line, _, self._buffer = self._buffer.partition(b"\n")
        return json.loads(line)

    @property
    def alive(self) -> bool:
        return self._proc.poll() is None

    def close(self) -> None:
        """End the server (its children end with it)."""
        self._sock.close()
        if self._proc.poll() is None:
            self._proc.kill()
        self._proc.wait()


class ForkedCase:
    """A running case in a fork server's child: the part of ``subprocess.Popen`` the runner uses."""

    def __init__(self, server: ForkServer, pid: int) -> None:
        self.server, self.pid, self.returncode = server, pid, None
        self._waiting = threading.Lock()

    def wait(self, timeout: float | None = None) -> int:
        """The exit code (``Popen.wait``; safe from two threads: the runner's and ``WorkerSet.stop``)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        if not self._waiting.acquire(timeout=-1 if timeout is None else timeout):
            raise subprocess.TimeoutExpired(f"case process {self.pid}", timeout)
        try:
            if self.returncode is None:
                try:
                    reply = self.server._receive(None if deadline is None else deadline - time.monotonic())
                except TimeoutError as exc:
                    raise subprocess.TimeoutExpired(f"case process {self.pid}", timeout) from exc
                except (OSError, EOFError):
                    reply = {"code": -signal.SIGKILL}  # the server died, and its child with it
                self.returncode = int(reply["code"])
        finally:
            self._waiting.release()
        return self.returncode

    def _signal(self, sig: int) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self._signal(signal.SIGTERM)

    def kill(self) -> None:
        self._signal(signal.SIGKILL)


def serve(fd: int) -> int:
    """The server loop (in the server process): preload, then one forked child per request."""
    import importlib

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the runner and the children, not us
    for name in PRELOAD:
        importlib.import_module(name)
    sock = socket.socket(fileno=fd)
    value_functions: dict[str, object] = {}
    warmed_up = False
    while True:
        msg, fds, _, _ = socket.recv_fds(sock, 65536, 2)
        if not msg:
            return 0
        case_dir = Path(json.loads(msg)["case_dir"])
        value_function = _preload_value_function(case_dir, value_functions)
        if not warmed_up:
            warmed_up = True
            _warm_up(case_dir, value_function)
        pid = os.fork()
        if pid == 0:
            sock.close()
            os._exit(_child(case_dir, fds[1], value_function))
        for fd_ in fds:
            os.close(fd_)
        sock.sendall(json.dumps({"pid": pid}).encode() + b"\n")
        _, status = os.waitpid(pid, 0)
        sock.sendall(json.dumps({"pid": pid, "code": os.waitstatus_to_exitcode(status)}).encode() + b"\n")


def _preload_value_function(case_dir: Path, memo: dict):
    """The case's value function, loaded once per distinct ``value_function`` table (None on any error: the
    child then loads it itself and reports the error as the worker would)."""
    from ..cache_dir import cache_dir
    from ..cosim.components import make_value_function
    from ..scenario import scenario_from_dict

    try:
        spec = json.loads((case_dir / "case.json").read_text())
        key = json.dumps([spec["scenario"].get("value_function"), str(cache_dir(None))], sort_keys=True)
        if key not in memo:
            memo[key] = make_value_function(scenario_from_dict(spec["scenario"], spec["source"]))
            warm = getattr(memo[key], "prepare", None)
            if warm is not None:
                warm()
        return memo[key]
    except Exception:  # noqa: BLE001 -- reported by the child, which loads it again
        return None


WARM_UP_DURATION = 0.5
"""Seconds the server simulates once, without traffic warm-up and writing nothing, so that its children
inherit numba's compiled kernels already loaded from the cache (tens of ms each, per process)."""


def _warm_up(case_dir: Path, value_function) -> None:
    """Run the case's scenario for ``WARM_UP_DURATION`` s here (libsumo is closed again before any fork);
    a failure only costs the children the kernel loading (the case itself reports its own errors)."""
    from ..cosim import run_scenario
    from ..scenario import scenario_from_dict

    try:
        spec = json.loads((case_dir / "case.json").read_text())
        short = {**spec["scenario"], "duration": WARM_UP_DURATION,
                 "sumo": {**spec["scenario"].get("sumo", {}), "warmup": 0.0}}
        run_scenario(scenario_from_dict(short, spec["source"] + " [fork-server warm-up]"),
                     value_function=value_function)
    except Exception:  # noqa: BLE001 -- see the docstring
        pass


def _child(case_dir: Path, stderr_fd: int, value_function) -> int:
    """In the forked child: die with the server, default signals, stdout to /dev/null, stderr to
    ``stderr_fd`` (the runner's open ``stderr.txt``), then ``worker.run_case`` on the case."""
    import ctypes

    if ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0) != 0 or os.getppid() == 1:
        return 70
    signal.signal(signal.SIGINT, signal.default_int_handler)
    null = os.open(os.devnull, os.O_RDWR)
    for src, dst in ((null, 0), (null, 1), (stderr_fd, 2)):
        os.dup2(src, dst)
    from .worker import run_case

    try:
        code = run_case(case_dir, value_function)
    except BaseException:  # noqa: BLE001 -- a child must never return into the server's loop
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    return code
