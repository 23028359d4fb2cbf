"""Ctrl-C and SIGTERM: how a command stops.

SIGINT raises ``KeyboardInterrupt`` (Python's default), SIGTERM raises ``Terminated`` (a subclass, so
every ``except KeyboardInterrupt`` and every ``finally`` treats both alike: SUMO is closed, temporary
files of ``weaving_cosim.atomic`` are removed, nothing is written under a final name).  Exit codes follow
the shell convention 128 + signal number: 130 for SIGINT, 143 for SIGTERM.

OSQP swaps in its own SIGINT handler during a solve and looks at it only between ADMM iterations, so a
Ctrl-C landing after its last look was lost (the command went on to exit 0).  The CLI therefore keeps
SIGINT away from every handler but Python's (``sigint_to_main_thread``); where that is not active (the
package used as a library), ``control.qp`` turns OSQP's "interrupted" status back into
``KeyboardInterrupt``.
"""

from __future__ import annotations

import contextlib
import signal
import threading

_RT = getattr(signal, "SIGRTMIN", None)
"""The first real-time signal; None where there are none (macOS): there ``sigint_to_main_thread`` is a no-op."""
_WAKE = None if _RT is None else _RT + 6
"""Sent by the relay to the main thread, whose handler raises ``KeyboardInterrupt`` (a signal, unlike
``_thread.interrupt_main``, also ends a blocking call such as a sleep or a wait)."""
_STOP = None if _RT is None else _RT + 7
"""Sent to the relay to end it."""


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


@contextlib.contextmanager
def sigint_to_main_thread():
    """While active (main thread, Python's default SIGINT handler, real-time signals; else a no-op): SIGINT
    is blocked in every thread (threads started meanwhile inherit the mask), and a relay thread takes it
    with ``sigwait`` and raises ``KeyboardInterrupt`` in the main thread through ``_WAKE``.  No SIGINT
    handler a C library installs (OSQP's, during each solve) can then catch a Ctrl-C and drop it; the main
    thread sees it within one call into compiled code.  Child processes inherit the blocked SIGINT: the
    batch runner stops its workers with SIGTERM / SIGKILL.  A SIGINT still pending at exit is delivered
    then."""
    if _RT is None or threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    main = threading.get_ident()
    previous_wake = signal.signal(_WAKE, signal.default_int_handler)
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, _STOP))

    def relay() -> None:
        while signal.sigwait((signal.SIGINT, _STOP)) == signal.SIGINT:
            signal.pthread_kill(main, _WAKE)

    thread = threading.Thread(target=relay, name="sigint-relay", daemon=True)
    thread.start()
    try:
        yield
    finally:
        signal.pthread_kill(thread.ident, _STOP)
        thread.join()
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        signal.signal(_WAKE, previous_wake)
