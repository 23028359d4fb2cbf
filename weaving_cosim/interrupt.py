"""Ctrl-C and SIGTERM: how a command stops.

SIGINT raises ``KeyboardInterrupt`` (Python's default), SIGTERM raises ``Terminated`` (a subclass, so
every ``except KeyboardInterrupt`` and every ``finally`` treats both alike: SUMO is closed, temporary
files of ``weaving_cosim.atomic`` are removed, nothing is written under a final name).  Exit codes follow
the shell convention 128 + signal number: 130 for SIGINT, 143 for SIGTERM.  OSQP catches SIGINT itself
during a solve; ``control.qp`` turns its "interrupted" status back into ``KeyboardInterrupt``.
"""

from __future__ import annotations

import contextlib
import signal
import threading

class Terminated(KeyboardInterrupt):
    """Raised in the main thread by the SIGTERM handler of ``handle_sigterm``."""


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal number: 143 for ``Terminated`` (SIGTERM), 130 for Ctrl-C (SIGINT)."""
    return 128 + (signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)


def _raise_terminated(signum, frame) -> None:
    raise Terminated(f"terminated by {signal.Signals(signum).name}")


@contextlib.contextmanager
def handle_sigterm():
    """While active (main thread only; elsewhere a no-op), SIGTERM raises ``Terminated``."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
