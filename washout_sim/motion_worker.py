"""Where a run's samples go: the motion side and the recording, here or in a forked process.

``fly`` is a pipeline of two stages that never wait for each other: the flight (JSBSim and
the scripted pilot, in Python) produces aircraft cues; the motion side (compiled) and the
recording consume them, and nothing flows back -- the pilot flies the aircraft, not the
platform. On a machine with two cores the two stages can therefore run at the same time:
:class:`ForkedSink` forks a child process that runs the motion side and writes the
recording while this process flies. The recording is the same, message for message, as
with :class:`MotionSink` in-process (``tests/test_e2e.py`` checks it).

The child is forked after everything is imported and configured, before any thread is
started (Rerun's recorder, which has threads, is created in the child). It ignores Ctrl-C:
the parent handles it and tells the child to finish the files. If the parent dies (SIGKILL),
the kernel kills the child too (Linux ``PR_SET_PDEATHSIG``), leaving the ``.partial`` file
just as a killed single process would. An error in the child reaches the parent at its next
sample block; the child drops its partial files, as an in-process run does, but a full disk
keeps the partial MCAP file and names it.

Set ``WASHOUT_SIM_FORK=0`` to run everything in one process.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection, Pipe
from pathlib import Path

import numpy as np

from washout_sim.config_error import ConfigError
from washout_sim.pipeline import MotionLoop, RunRecorder
from washout_sim.record import deferred_signals
from washout_sim.run_failed import RunFailed

__all__ = ["MotionSink", "ForkedSink", "can_fork"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


class MotionSink:
    """Runs blocks of samples through the motion loop and records them, in this process.

    Parameters
    ----------
    loop : MotionLoop
    rec : RunRecorder
    """

    def __init__(self, loop: MotionLoop, rec: RunRecorder) -> None:
        self.loop, self.rec = loop, rec

    @property
    def url(self) -> str | None:
        """Rerun web viewer URL in ``serve`` mode."""
        return self.rec.url

    def block(self, t_ns: np.ndarray, rows: np.ndarray, events: list) -> None:
        """Run and record samples: ``t_ns`` (n,), ``rows`` (n, width) of aircraft cues
        (``f_A`` in columns 0-2, ``w_A`` in 3-5), run events ``(step, t_ns, kind, detail)``.

        A Ctrl-C or SIGTERM arriving meanwhile takes effect after the block is recorded.
        """
        with deferred_signals():
            blk = self.loop.run_block(rows[:, 0:3], rows[:, 3:6])
            self.rec.write_block(t_ns, rows, blk, events)

    def event(self, t_ns: int, kind: str, detail: str) -> None:
        """Record a run event now (whole, whatever signal arrives meanwhile)."""
        with deferred_signals():
            self.rec.event(t_ns, kind, detail)

    def close(self, *, keep_serving: bool = False) -> Path:
        """Finish the recordings; returns the MCAP path."""
        return self.rec.close(keep_serving=keep_serving)

    def abort(self) -> None:
        """Drop the partial recordings."""
        self.rec.abort()


def can_fork(rerun: str) -> bool:
    """Whether ``fly`` may run its motion side in a forked process.

    Needs ``os.fork`` and Linux's parent-death signal, two usable cores, a Rerun mode that
    does not talk to a viewer from the process (``off`` or ``save``), and no other thread
    in this process (forking copies only the calling thread; a host application with
    threads gets the one-process run).
    """
    if os.environ.get("WASHOUT_SIM_FORK", "1") == "0" or rerun not in ("off", "save"):
        return False
    if threading.active_count() > 1:
        return False
    if not (hasattr(os, "fork") and sys.platform.startswith("linux")):
        return False
    return len(os.sched_getaffinity(0)) >= 2


def _error_reply(exc: BaseException) -> tuple:
    if isinstance(exc, ConfigError):
        return ("config_error", exc.reason, exc.file, exc.line, exc.key)
    if isinstance(exc, RunFailed):
        return ("run_failed", exc.reason, exc.file)
    return ("error", f"{type(exc).__name__}: {exc}")


def _raise_reply(reply: tuple) -> None:
    if reply[0] == "config_error":
        _, reason, file, line, key = reply
        raise ConfigError(reason, file=file, line=line, key=key)
    if reply[0] == "run_failed":
        raise RunFailed(reply[1], file=reply[2])
    raise RuntimeError(f"the motion process failed: {reply[1]}")


def _child(conn: Connection, make_sink: Callable[[], MotionSink], parent: int) -> None:
    """The child's whole life: serve the parent's requests, then ``os._exit``."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us, cleanly
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent:  # died before prctl took effect
            os._exit(1)
        try:
            sink = make_sink()
        except BaseException as exc:
            conn.send(_error_reply(exc))
            return
        conn.send(("ready",))
        while True:
            try:
                op, *args = conn.recv()
            except (EOFError, OSError):  # the parent is gone without closing
                return
            try:
                if op == "block":
                    sink.block(*args)
                elif op == "event":
                    sink.event(*args)
                elif op == "close":
                    conn.send(("closed", str(sink.close())))
                    code = 0
                    return
                elif op == "abort":
                    sink.abort()
                    conn.send(("aborted",))
                    code = 0
                    return
            except BaseException as exc:
                try:
                    sink.abort()
                finally:
                    conn.send(_error_reply(exc))
                return
    finally:
        os._exit(code)  # never the parent's atexit handlers or buffers


class ForkedSink:
    """A :class:`MotionSink` in a forked child process, with the same interface.

    Parameters
    ----------
    make_sink : callable
        Builds the :class:`MotionSink` (opens the recordings); called in the child.

    Raises
    ------
    ConfigError
        If ``make_sink`` fails with one in the child (the output cannot be written, ...).
    """

    url = None

    def __init__(self, make_sink: Callable[[], MotionSink]) -> None:
        parent_conn, child_conn = Pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        me = os.getpid()
        pid = os.fork()
        if pid == 0:
            parent_conn.close()
            _child(child_conn, make_sink, me)
        child_conn.close()
        self._conn, self._pid = parent_conn, pid
        reply = self._recv()
        if reply[0] != "ready":
            self._reap()
            _raise_reply(reply)

    def _recv(self) -> tuple:
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            return ("error", "it ended without a word")

    def _reap(self) -> None:
        if self._pid:
            self._conn.close()
            os.waitpid(self._pid, 0)
            self._pid = 0

    def _send(self, msg: tuple) -> None:
        if not self._pid:
            raise RuntimeError("the motion process has ended")
        if self._conn.poll():  # it only speaks on its own to report a failure
            reply = self._recv()
            self._reap()
            _raise_reply(reply)
        try:
            with deferred_signals():  # a message cut in half would garble the pipe
                self._conn.send(msg)
        except OSError:
            reply = self._recv()
            self._reap()
            _raise_reply(reply)

    def block(self, t_ns: np.ndarray, rows: np.ndarray, events: list) -> None:
        """As :meth:`MotionSink.block` (the arrays are copied to the child)."""
        self._send(("block", t_ns, rows, events))

    def event(self, t_ns: int, kind: str, detail: str) -> None:
        """As :meth:`MotionSink.event`."""
        self._send(("event", t_ns, kind, detail))

    def close(self, *, keep_serving: bool = False) -> Path:
        """Finish the recordings in the child; returns the MCAP path."""
        self._send(("close",))
        reply = self._recv()
        self._reap()
        if reply[0] != "closed":
            _raise_reply(reply)
        return Path(reply[1])

    def abort(self) -> None:
        """Drop the partial recordings (if the child is still there to do it)."""
        if not self._pid:
            return
        try:
            self._conn.send(("abort",))
            self._recv()
        except OSError:
            pass
        self._reap()
