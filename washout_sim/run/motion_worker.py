"""Where a run's samples go: the motion side and the recording, here or in a forked process.

``fly`` is a pipeline of two stages that never wait for each other: the flight (JSBSim and
the scripted pilot, in Python) produces aircraft cues; the motion side (compiled) and the
recording consume them, and nothing flows back -- the pilot flies the aircraft, not the
platform. On a machine with two cores the two stages can therefore run at the same time:
:class:`ForkedSink` forks a child process that runs the motion side and writes the
recording while this process flies. The recording is the same, message for message, as
with :class:`MotionSink` in-process (``tests/test_e2e.py`` checks it).

The child is forked once the inputs are checked, before anything heavy is imported and
before any thread is started: each side imports and sets up what it runs, side by side
(the flight JSBSim and its compiled step; the child numba, the motion loop's kernels and
the recorder; Rerun's recorder, which has threads, is created in the child). The flight
does not wait for the child's set-up (``wait_ready=False``): its samples queue in the
socket meanwhile, and a failure to set up (bad washout parameters, an output that cannot
be written) reaches it at its next request. Stopping is the
parent's job: the child ignores Ctrl-C, and passes a SIGTERM or SIGHUP it receives on to
the parent (SIGTERM to the whole process group, from systemd, a CI runner or ``timeout``,
and the SIGHUP a shell sends its jobs when the terminal closes, reach both), which
finishes the run as on Ctrl-C and tells the child to finish the files. If the parent
dies (SIGKILL), the kernel kills the child too (Linux ``PR_SET_PDEATHSIG``), leaving the
``.partial`` file just as a killed single process would. If the child dies (SIGKILL), the
parent notices at its next message, recovers what reached the disk into the final name
and says so (:class:`~washout_sim.infra.run_failed.RunFailed`). An error in the child reaches the
parent at its next sample block; a full disk keeps the partial file and names it.

Set ``WASHOUT_SIM_FORK=0`` to run everything in one process.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import os
import signal
import socket
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection, Pipe
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.output_path import partial_path_for
from washout_sim.infra.process_signals import (
    STOP_SIGNALS,
    deferred_signals,
    leave_hung_up_terminal,
    stop_signals,
)
from washout_sim.infra.run_failed import RunFailed

if TYPE_CHECKING:  # the motion process imports them (numba, the recorder), not the flight's
    from washout_sim.record.run_recorder import RunRecorder
    from washout_sim.run.loop import MotionLoop

__all__ = ["MotionSink", "ForkedSink", "can_fork"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


class MotionSink:
    """Runs blocks of samples through the motion loop and records them, in this process.

    Parameters
    ----------
    loop : MotionLoop
    rec : RunRecorder
    steps : int, optional
        The run's length in steps, if known (the summary's arrays are allocated once).
    """

    def __init__(self, loop: MotionLoop, rec: RunRecorder, steps: int | None = None) -> None:
        from washout_sim.metrics.block_signals import CueSignalsGatherer
        from washout_sim.record.contract import F_A, W_A

        self._f_A, self._w_A = F_A, W_A
        self.loop, self.rec = loop, rec
        self._gather = CueSignalsGatherer(loop, steps)
        #: The run's cue metrics (``MetricSet``), once :meth:`close` finished the files.
        self.metrics = None

    @property
    def url(self) -> str | None:
        """Rerun web viewer URL in ``serve`` mode."""
        return self.rec.url

    def block(self, t_ns: np.ndarray, rows: np.ndarray, events: list) -> None:
        """Run and record samples: ``t_ns`` (n,), ``rows`` (n, width) of aircraft cues
        (``CUE_FIELDS``: ``f_A``, ``w_A`` first), run events ``(step, t_ns, kind, detail)``.

        A Ctrl-C or SIGTERM arriving meanwhile takes effect after the block is recorded.
        """
        with deferred_signals():
            f_A, w_A = rows[:, self._f_A], rows[:, self._w_A]
            blk = self.loop.run_block(f_A, w_A)
            self.rec.write_block(t_ns, rows, blk, events)
            self._gather.add(t_ns, f_A, w_A, blk)  # what the recording holds, for the summary

    def event(self, t_ns: int, kind: str, detail: str) -> None:
        """Record a run event now (whole, whatever signal arrives meanwhile)."""
        with deferred_signals():
            self.rec.event(t_ns, kind, detail)

    def close(self, *, keep_serving: bool = False) -> Path:
        """Finish the recordings; returns the MCAP path. Then :attr:`metrics` holds the
        run's cue metrics, from the blocks it ran: the numbers of
        :func:`~washout_sim.metrics.recording.recording_metrics` of the file, without reading
        it back."""
        from washout_sim.metrics import compute_metrics

        def summary() -> None:  # while the file goes to the disk
            if self.metrics is None and self._gather.steps:
                self.metrics = compute_metrics(self._gather.signals())

        return self.rec.close(keep_serving=keep_serving, while_syncing=summary)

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


#: What the flight may send ahead of the motion process, bytes. While the child sets up
#: (imports numba, loads the motion loop's kernels: a few tenths of a second) the flight
#: goes on at about 200 times real time, sending ~25 kB per simulated second at 120 Hz
#: (several MB a second); the default buffer (Linux ``net.core.wmem_default``, ~200 kB)
#: filled up and held the flight back. Linux caps the request at ``net.core.wmem_max``
#: (4 MB here; the default 208 kB elsewhere), and doubles it.
SEND_BUFFER_BYTES = 4 << 20


def _widen_send_buffer(conn: Connection) -> None:
    """Let ``conn`` hold :data:`SEND_BUFFER_BYTES` unread (a Unix stream socket's limit is
    its sender's buffer); where that is refused, the default is only slower."""
    with contextlib.suppress(OSError), socket.socket(fileno=os.dup(conn.fileno())) as sk:
        sk.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)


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


_STOP_SIGNALS = set(STOP_SIGNALS)


def _pass_sigterm_on(parent: int) -> None:
    """In the child: SIGINT ignored, the first SIGTERM or SIGHUP passed on to the parent.

    SIGHUP (the terminal closed) reaches both processes, as SIGTERM to the group does: the
    child must not die of it (the parent would find it lost and recover the file, not
    finish it), and it leaves the hung-up terminal as the parent does.
    """
    passed = False

    def on_term(signum, frame):
        nonlocal passed
        if signum == signal.SIGHUP:
            leave_hung_up_terminal()
        if not passed and os.getppid() == parent:
            passed = True
            os.kill(parent, signum)

    hup = signal.SIGHUP in stop_signals()  # not if ignored (nohup), as in the parent
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, on_term)
    if hup:
        signal.signal(signal.SIGHUP, on_term)


def _ended(status: int) -> str:
    """How a child with wait status ``status`` ended, in words."""
    code = os.waitstatus_to_exitcode(status)
    if code < 0:
        return f"was killed by {signal.Signals(-code).name}"
    return f"ended with exit code {code}"


def _child(conn: Connection, make_sink: Callable[[], MotionSink], parent: int) -> None:
    """The child's whole life: serve the parent's requests, then ``os._exit``."""
    code = 1
    try:
        _pass_sigterm_on(parent)  # the parent stops us, cleanly
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)  # blocked over the fork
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
                    path = sink.close()
                    conn.send(("closed", str(path), sink.metrics))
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


#: Motion processes that finished their files and are exiting, not yet reaped.
_exiting: list[int] = []


def _reap_exited() -> None:
    """Reap the motion processes of :data:`_exiting` that have exited (never waits)."""
    for pid in list(_exiting):
        try:
            done, _ = os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:  # reaped elsewhere (a caller's own wait)
            done = pid
        if done:
            _exiting.remove(pid)


class ForkedSink:
    """A :class:`MotionSink` in a forked child process, with the same interface.

    Parameters
    ----------
    make_sink : callable
        Builds the :class:`MotionSink` (opens the recordings); called in the child.
    final_path : pathlib.Path, optional
        The MCAP file the child writes: if the child dies, what reached the disk (its
        ``.partial`` file) is recovered into it.
    rrd_path : pathlib.Path, optional
        The ``.rrd`` file the child writes, if any: dropped if the child dies.
    wait_ready : bool
        Wait here until the child has made its sink (and raise its failure to). With
        False, the first request that finds the child's answer takes it.

    Raises
    ------
    ConfigError
        If ``make_sink`` fails with one in the child (the output cannot be written, ...):
        from the constructor, or without ``wait_ready`` from a later request.
    RunFailed
        From any method, if the child fails to write (disk full) or dies.
    """

    url = None
    #: As :attr:`MotionSink.metrics`, from the child once :meth:`close` returned.
    metrics = None

    def __init__(
        self,
        make_sink: Callable[[], MotionSink],
        *,
        final_path: Path | None = None,
        rrd_path: Path | None = None,
        wait_ready: bool = True,
    ) -> None:
        self.final_path, self.rrd_path = final_path, rrd_path
        self._status: int | None = None
        self._ready = False
        _reap_exited()
        parent_conn, child_conn = Pipe()
        _widen_send_buffer(parent_conn)
        sys.stdout.flush()
        sys.stderr.flush()
        me = os.getpid()
        # A SIGTERM or SIGHUP must not reach the child before it has its handler (it
        # would die).
        old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
        # Python's recipe for a fork without exec (``gc.freeze``): what is alive now (the
        # imported modules, numba's registries, the loaded kernels) is left out of the
        # child's collections, which would otherwise walk it and copy every page it is on
        # (~0.07 s of each fly). The parent takes its objects back.
        gc.freeze()
        try:
            pid = os.fork()
            if pid == 0:
                parent_conn.close()
                _child(child_conn, make_sink, me)
        finally:
            gc.unfreeze()
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        child_conn.close()
        self._conn, self._pid = parent_conn, pid
        if wait_ready:
            self._take_ready()

    def _take_ready(self) -> None:
        """Receive the child's first reply: ready, or why it could not make its sink."""
        if self._ready:
            return
        reply = self._recv()
        if reply[0] != "ready":
            self._fail(reply)
        self._ready = True

    def _recv(self) -> tuple:
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            return ("lost",)

    def _reap(self) -> None:
        if self._pid:
            self._conn.close()
            _, self._status = os.waitpid(self._pid, 0)
            self._pid = 0

    def _fail(self, reply: tuple) -> None:
        """Reap the child and raise what its reply (or its silence) means."""
        self._reap()
        if reply[0] == "lost":
            self._salvage()
        _raise_reply(reply)

    def _salvage(self) -> None:
        """The child died: recover what reached the disk into the final name, and say so."""
        from washout_sim.record import recover

        how = "ended" if self._status is None else _ended(self._status)
        if self.rrd_path is not None:
            partial_path_for(self.rrd_path).unlink(missing_ok=True)
        partial = None if self.final_path is None else partial_path_for(self.final_path)
        if partial is None or not partial.exists():
            raise RunFailed(f"the motion process {how} before it wrote anything")
        try:
            rep = recover(partial, self.final_path, force=True)
        except (OSError, ValueError) as exc:
            raise RunFailed(
                f"the motion process {how}; recovering {partial} failed ({exc}): it is kept",
                file=self.final_path,
            ) from None
        partial.unlink()
        upto = "none" if rep.last_time_ns is None else f"up to t = {rep.last_time_ns / 1e9:.3f} s"
        raise RunFailed(
            f"the motion process {how}: recovered what it had written "
            f"({rep.messages_kept} messages, {upto}) into this file; the rest of the run is "
            "not recorded",
            file=self.final_path,
        )

    def _send(self, msg: tuple) -> None:
        if not self._pid:
            raise RuntimeError("the motion process has ended")
        # It only speaks on its own to say it is ready, or to report a failure (or dies).
        while self._conn.poll():
            reply = self._recv()
            if reply[0] == "ready" and not self._ready:
                self._ready = True
                continue
            self._fail(reply)
        try:
            with deferred_signals():  # a message cut in half would garble the pipe
                self._conn.send(msg)
        except OSError:
            self._fail(self._recv())

    def block(self, t_ns: np.ndarray, rows: np.ndarray, events: list) -> None:
        """As :meth:`MotionSink.block` (the arrays are copied to the child)."""
        self._send(("block", t_ns, rows, events))

    def event(self, t_ns: int, kind: str, detail: str) -> None:
        """As :meth:`MotionSink.event`."""
        self._send(("event", t_ns, kind, detail))

    def close(self, *, keep_serving: bool = False) -> Path:
        """Finish the recordings in the child; returns the MCAP path."""
        self._send(("close",))
        self._take_ready()
        reply = self._recv()
        if reply[0] != "closed":
            self._fail(reply)
        # The files are finished and renamed: what is left of the child is its exit, the
        # kernel tearing down its address space (7-10 ms). Nothing waits for it; it is
        # reaped by the next run's ForkedSink, or by init once this process has ended.
        self._conn.close()
        _exiting.append(self._pid)
        self._pid = 0
        _reap_exited()
        self.metrics = reply[2]
        return Path(reply[1])

    def abort(self) -> None:
        """Drop the partial recordings (if the child is still there to do it)."""
        if not self._pid:
            return
        try:
            self._conn.send(("abort",))
            while self._recv()[0] == "ready":  # the reply to the abort comes after it
                pass
        except OSError:
            pass
        self._reap()
