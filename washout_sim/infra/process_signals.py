"""What SIGINT, SIGTERM and SIGHUP do to a run: stop it cleanly, never in the middle of a write.

SIGHUP (the terminal closed: a terminal window, an ssh session, a ``screen`` gone) is a stop
like SIGTERM, everywhere: a run stopped by it finishes its files as one stopped by SIGTERM
does; a command started with SIGHUP ignored (``nohup``) keeps ignoring it. A hung-up
terminal fails every write with ``EIO``, so on SIGHUP the standard streams that were on it
are pointed at ``/dev/null`` first (:func:`leave_hung_up_terminal`): a progress line or the
summary must not end the run with an error while it finishes.

Two policies, each a context manager that changes the process's handlers for its block and
restores them on exit (only the main thread can; elsewhere both are no-ops):

* :func:`install_signal_handlers` turns the first stop signal into an exception
  (``KeyboardInterrupt`` for SIGINT, ``SystemExit(128 + signum)`` for the others: 143 for
  SIGTERM, 129 for SIGHUP), so ``with`` blocks unwind and an open recording finishes its
  file; later signals are ignored until the block is left.
* :func:`deferred_signals` holds the stop signals for work a stop must not cut in half
  (finishing a file, a block of steps, a message on a pipe, a tuning trial told to its
  study) and delivers them when the block ends.
"""

from __future__ import annotations

import _signal  # the C module behind ``signal`` (see deferred_signals)
import contextlib
import errno
import os
import signal
import threading
from collections.abc import Iterator

__all__ = [
    "STOP_SIGNALS",
    "deferred_signals",
    "install_signal_handlers",
    "leave_hung_up_terminal",
    "stop_reason",
    "stop_signals",
]

#: What stops a run: Ctrl-C, a kill (systemd, CI runners, ``timeout``), the terminal closing.
STOP_SIGNALS: tuple[int, ...] = tuple(
    s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None
)
_SIGHUP = getattr(signal, "SIGHUP", None)


def stop_signals() -> tuple[int, ...]:
    """The stop signals to handle now: :data:`STOP_SIGNALS`, but SIGHUP only if it is not
    ignored. ``nohup`` starts a command with SIGHUP ignored so that it outlives its
    terminal: that choice is kept (SIGINT is handled even if ignored, as background jobs
    inherit it ignored, :func:`install_signal_handlers`)."""
    return tuple(s for s in STOP_SIGNALS if s != _SIGHUP or signal.getsignal(s) != signal.SIG_IGN)


def stop_reason(signum: int) -> str:
    """Words for a stop by ``signum``, for a summary or an event.

    Examples
    --------
    >>> stop_reason(signal.SIGHUP)
    'stopped by SIGHUP (the terminal closed)'
    """
    if signum == signal.SIGINT:
        return "stopped by the user"
    if signum == _SIGHUP:
        return "stopped by SIGHUP (the terminal closed)"
    return f"stopped by {signal.Signals(signum).name}"


def _hung_up(fd: int) -> bool:
    """Whether ``fd`` is a terminal that has hung up (every query of it fails with EIO)."""
    import termios

    try:
        termios.tcgetattr(fd)
    except termios.error as exc:
        return bool(exc.args) and exc.args[0] == errno.EIO
    except (OSError, ValueError):
        return False
    return False


def leave_hung_up_terminal() -> None:
    """Point the standard streams (0, 1, 2) on a hung-up terminal at ``/dev/null``.

    Called on SIGHUP. The kernel hangs the terminal up before it sends SIGHUP, and from
    then on a write to it fails with ``EIO``: what the run would still print (its progress
    line, its summary) goes nowhere instead, as nobody can read it. Streams on anything
    else (a live terminal, when SIGHUP came from ``kill``; a pipe; a file) are left alone.
    Safe in a signal handler.
    """
    fds = [fd for fd in (0, 1, 2) if _hung_up(fd)]
    if not fds:
        return
    try:
        null = os.open(os.devnull, os.O_RDWR)
    except OSError:
        return
    try:
        for fd in fds:
            os.dup2(null, fd)
    finally:
        os.close(null)


#: How many :func:`deferred_signals` blocks the main thread is in (an inner one holds what
#: the outer one already holds: it costs nothing, which is what the loop's blocks need).
_held_depth = 0


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT/SIGTERM/SIGHUP for the duration of the block, then deliver them.

    For work a stop must not cut in half: finishing the file (a second Ctrl-C during
    ``close()`` must not leave a half-finished file), or recording a block of steps. Each
    held signal is delivered once, after the previous handlers are restored: a Python
    handler is called, a default action is raised again, an ignored signal stays ignored.
    A SIGHUP leaves a hung-up terminal at once (:func:`leave_hung_up_terminal`), whatever
    is done with it afterwards. A block inside another holds nothing more and costs
    nothing: the outer one delivers. Only the main thread can change handlers; elsewhere
    this is a no-op.
    """
    global _held_depth
    if _held_depth or threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    # ``signal.signal`` converts every handler it returns to an enum member and back, an
    # exception per callable (~10 us a call, ~80 us a block of steps: a microsecond per
    # loop step); ``_signal`` is the C module it wraps, with the same semantics.
    old = {s: _signal.getsignal(s) for s in STOP_SIGNALS}

    def hold(signum, frame):
        if signum == _SIGHUP:
            leave_hung_up_terminal()
        pending.append(signum)

    for s in STOP_SIGNALS:
        _signal.signal(s, hold)
    _held_depth = 1
    try:
        yield
    finally:
        _held_depth = 0
        for s, h in old.items():
            _signal.signal(s, h)
        for s in dict.fromkeys(pending):
            handler = old[s]
            if callable(handler):
                handler(s, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(s)


@contextlib.contextmanager
def install_signal_handlers() -> Iterator[None]:
    """Turn SIGINT, SIGTERM and SIGHUP into clean exceptions for the duration of the block.

    SIGINT raises ``KeyboardInterrupt`` (Python's default, re-installed here in case the
    process inherited SIGINT ignored, as background jobs do); SIGTERM and SIGHUP raise
    ``SystemExit(128 + signum)`` (143 and 129, the shell convention). Either unwinds the
    ``with`` blocks, so an open :class:`~washout_sim.record.McapRecorder` finishes its file.
    Only the first signal stops: later ones, until the block is left, are ignored, so the
    work of finishing the files inside the block is never interrupted (every SIGHUP still
    leaves a hung-up terminal, :func:`leave_hung_up_terminal`). The previous handlers are
    restored on exit. A SIGHUP ignored when the block starts (``nohup``) stays ignored
    (:func:`stop_signals`). Only possible in the main thread; elsewhere this is a no-op.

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
        if signum == _SIGHUP:
            leave_hung_up_terminal()
        # One stop: a second signal (an impatient Ctrl-C, or SIGTERM to the whole process
        # group arriving twice) must not cut the finishing of the files in half.
        nonlocal stopping
        if stopping:
            return
        stopping = True
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)

    old = {s: signal.signal(s, on_signal) for s in stop_signals()}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
