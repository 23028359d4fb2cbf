"""Exclusive lock files: one batch per output folder, one run per case folder.

A lock is an exclusive ``flock(2)`` on a lock file that records its holder (pid, host, process start
time).  The kernel releases a ``flock`` when its holder dies, SIGKILL included, so a lock file left behind
by a crash is stale by construction and the next taker proceeds (saying whose lock it takes over).  As a
second check, for file systems whose ``flock`` is not effective, a lock file naming a process on this
host that is still alive (same pid and start time) is never taken.  The file is removed on release.

The lock belongs to the open file: a child process started with the file descriptor in ``pass_fds``
shares it, and the lock then lasts until both have closed it (a batch worker keeps its case locked after
its parent was killed, until it exits itself).
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import threading
import time
from pathlib import Path


class LockedError(ValueError):
    """The lock is held by a live process (the message names the file, pid and host)."""


def process_start(pid: int) -> int | None:
    """Start time of process ``pid`` in clock ticks since boot (/proc/<pid>/stat field 22); None if it
    does not exist or is a zombie (Linux; elsewhere None if it does not exist, else 0)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return None
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return None
        except PermissionError:
            pass
        return 0
    fields = stat[stat.rindex(")") + 2:].split()  # the command name may hold spaces and parentheses
    return None if fields[0] in ("Z", "X") else int(fields[19])


def holder_alive(info: dict) -> bool:
    """Whether the process a lock file names is alive: same host, same pid and same start time."""
    if info.get("host") != socket.gethostname() or not isinstance(info.get("pid"), int):
        return False
    start = process_start(info["pid"])
    return start is not None and start == info.get("start", start)


def describe(info: dict) -> str:
    return f"pid {info.get('pid')} on host {info.get('host')} since {info.get('since')}"


def read_info(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text() or "{}")
    except (OSError, ValueError):
        return {}


class FileLock:
    """``with FileLock(path, what):`` holds ``path`` exclusively (see the module docstring)."""

    def __init__(self, path: str | Path, what: str):
        self.path = Path(path)
        self.what = what
        self.fd: int | None = None
        self.previous: dict = {}
        """Holder recorded in a stale lock file this lock took over ({} if none)."""

    def acquire(self, wait: float = 0.0, poll: float = 0.2, stop: threading.Event | None = None) -> "FileLock":
        """Take the lock, retrying for ``wait`` seconds (or until ``stop`` is set); LockedError naming the
        holder otherwise."""
        deadline = time.monotonic() + wait
        stop = stop or threading.Event()
        while True:
            try:
                if self._try():
                    return self
            except LockedError:
                if time.monotonic() >= deadline or stop.wait(poll):
                    raise

    def _try(self) -> bool:
        """Take the lock now (True), or False if the file was replaced meanwhile (retry at once)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise LockedError(f"{self.what} is locked by {describe(read_info(self.path))} "
                                  f"(lock file {self.path})") from None
            if os.fstat(fd).st_ino != _inode(self.path):  # removed by its releasing holder meanwhile
                os.close(fd)
                return False
            info = read_info(self.path)
            if info and info.get("pid") != os.getpid() and holder_alive(info):
                raise LockedError(f"{self.what} is locked by {describe(info)} (lock file {self.path}; its "
                                  "flock was free: does this file system support flock?)")
            self.previous = info
            me = {"pid": os.getpid(), "host": socket.gethostname(), "start": process_start(os.getpid()),
                  "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(me).encode(), 0)
        except BaseException:
            os.close(fd)
            raise
        self.fd = fd
        return True

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self.fd is None:
            return
        try:
            if os.fstat(self.fd).st_ino == _inode(self.path):
                self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> "FileLock":
        return self if self.fd is not None else self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _inode(path: Path) -> int | None:
    try:
        return os.stat(path).st_ino
    except FileNotFoundError:
        return None
