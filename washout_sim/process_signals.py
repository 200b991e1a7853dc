"""What SIGINT and SIGTERM do to a run: stop it cleanly, never in the middle of a write.

Two policies, each a context manager that changes the process's handlers for its block and
restores them on exit (only the main thread can; elsewhere both are no-ops):

* :func:`install_signal_handlers` turns the first SIGINT or SIGTERM into an exception
  (``KeyboardInterrupt``, ``SystemExit(143)``), so ``with`` blocks unwind and an open
  recording finishes its file; later signals are ignored until the block is left.
* :func:`deferred_signals` holds SIGINT and SIGTERM for work a stop must not cut in half
  (finishing a file, a block of steps, a message on a pipe, a tuning trial told to its
  study) and delivers them when the block ends.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["deferred_signals", "install_signal_handlers"]

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT/SIGTERM for the duration of the block, then deliver them.

    For work a stop must not cut in half: finishing the file (a second Ctrl-C during
    ``close()`` must not leave a half-finished file), or recording a block of steps. Each
    held signal is delivered once, after the previous handlers are restored: a Python
    handler is called, a default action is raised again, an ignored signal stays ignored.
    Only the main thread can change handlers; elsewhere this is a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    old = {s: signal.getsignal(s) for s in _STOP_SIGNALS}

    def hold(signum, frame):
        pending.append(signum)

    for s in _STOP_SIGNALS:
        signal.signal(s, hold)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for s in dict.fromkeys(pending):
            handler = old[s]
            if callable(handler):
                handler(s, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(s)


@contextlib.contextmanager
def install_signal_handlers() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into clean exceptions for the duration of the block.

    SIGINT raises ``KeyboardInterrupt`` (Python's default, re-installed here in case the
    process inherited SIGINT ignored, as background jobs do); SIGTERM raises
    ``SystemExit(143)`` (128 + 15, the shell convention). Either unwinds the ``with``
    blocks, so an open :class:`~washout_sim.record.McapRecorder` finishes its file. Only the
    first signal stops: later ones, until the block is left, are ignored, so the work of
    finishing the files inside the block is never interrupted. The previous handlers are
    restored on exit. Only possible in the main thread; elsewhere this is a no-op.

    Examples
    --------
    >>> with install_signal_handlers(), McapRecorder(path, metadata=meta) as rec:  # doctest: +SKIP
    ...     run_loop(rec)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    stopping = False

    def on_signal(signum, frame):
        # One stop: a second signal (an impatient Ctrl-C, or SIGTERM to the whole process
        # group arriving twice) must not cut the finishing of the files in half.
        nonlocal stopping
        if stopping:
            return
        stopping = True
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)

    old = {s: signal.signal(s, on_signal) for s in _STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
