"""The forked motion process: requests reach it in order, its failures reach the parent.

The sinks here are stand-ins that log what they are asked to a file (the child's memory is
its own); the real sink is exercised end to end by tests/test_e2e.py (both ways, compared
message for message) and tests/test_record_kill.py (signals).
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.run_failed import RunFailed
from washout_sim.record import McapRecorder, partial_path_for, read_recording
from washout_sim.run.motion_worker import ForkedSink, can_fork

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


class _LogSink:
    """Writes one JSON line per request; fails on request."""

    metrics = None  # what MotionSink has once closed

    def __init__(self, path: Path, fail_on: str = "") -> None:
        self.path, self.fail_on = path, fail_on

    def _log(self, *item) -> None:
        if item[0] == self.fail_on:
            raise OSError(28, "No space left on device")
        with open(self.path, "a") as f:
            f.write(json.dumps(item) + "\n")

    def block(self, t_ns, rows, events):
        self._log("block", t_ns.tolist(), rows.tolist(), events)

    def event(self, t_ns, kind, detail):
        self._log("event", t_ns, kind, detail)

    def close(self, *, keep_serving=False):
        self._log("close")
        return self.path

    def abort(self):
        with open(self.path, "a") as f:
            f.write(json.dumps(["abort"]) + "\n")


def _lines(path: Path) -> list:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_requests_arrive_in_order_and_close_returns_the_path(tmp_path: Path):
    log = tmp_path / "log.jsonl"
    sink = ForkedSink(lambda: _LogSink(log))
    rows = np.arange(12.0).reshape(2, 6)
    sink.event(5, "flight.segment", "segment 1 started")
    sink.block(np.array([0, 10]), rows, [(1, 10, "k", "d")])
    rows[:] = -1.0  # the child has its copy
    assert sink.close() == log
    assert _lines(log) == [
        ["event", 5, "flight.segment", "segment 1 started"],
        ["block", [0, 10], np.arange(12.0).reshape(2, 6).tolist(), [[1, 10, "k", "d"]]],
        ["close"],
    ]


def test_a_closed_motion_processes_exit_is_not_waited_for_and_is_reaped_later(tmp_path: Path):
    """close() returns once the files are finished; the exiting child is reaped by the next
    ForkedSink (or by init after this process), never left to pile up as zombies."""
    import washout_sim.run.motion_worker as mw

    pids = []
    for i in range(3):
        log = tmp_path / f"log{i}.jsonl"
        sink = ForkedSink(lambda log=log: _LogSink(log))
        pids.append(sink._pid)
        assert sink.close() == log and _lines(log) == [["close"]]
        assert not sink._pid  # nothing left to reap by this sink
    assert set(mw._exiting) <= {pids[-1]}  # the earlier ones were reaped
    for pid in pids[:-1]:
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)  # gone: reaped, not a zombie
    deadline = time.monotonic() + 30
    while mw._exiting and time.monotonic() < deadline:
        time.sleep(0.01)
        mw._reap_exited()
    assert mw._exiting == []


class _GatedSink(_LogSink):
    """A :class:`_LogSink` whose first block waits for a byte on ``gate`` (a pipe's read
    end): the motion process busy loading its kernels."""

    def __init__(self, path: Path, gate: int) -> None:
        super().__init__(path)
        self.gate = gate

    def block(self, t_ns, rows, events):
        if self.gate is not None:
            os.read(self.gate, 1)
            self.gate = None
        super().block(t_ns, rows, events)


def test_the_flight_runs_ahead_while_the_motion_process_starts(tmp_path: Path):
    """The flight does not wait for the child's first block: 40 blocks of 120 Hz cues
    (20 s, ~0.5 MB, more than a socket's default buffer) go out while it is busy."""
    from washout_sim.flight.runner import CUE_SIZE

    log = tmp_path / "log.jsonl"
    gate_r, gate_w = os.pipe()
    sink = ForkedSink(lambda: _GatedSink(log, gate_r))
    rows = np.random.default_rng(1).normal(size=(60, CUE_SIZE))
    sent = threading.Event()

    def fly():
        for k in range(40):
            sink.block(np.arange(60) + 60 * k, rows, [])
        sent.set()

    flight = threading.Thread(target=fly, daemon=True)
    flight.start()
    try:
        assert sent.wait(30), "the flight waited for the motion process's first block"
    finally:
        os.write(gate_w, b"x")
        flight.join(60)
    assert sink.close() == log
    logged = _lines(log)
    assert [item[0] for item in logged] == ["block"] * 40 + ["close"]
    assert logged[-2][1][-1] == 40 * 60 - 1


def test_the_child_leaves_the_parents_objects_out_of_its_collections(tmp_path: Path):
    """``gc.freeze`` over the fork: the child's collector skips (and does not copy) what
    was alive at the fork; the parent keeps collecting its objects as before."""
    import gc

    log = tmp_path / "log.jsonl"
    kept = [[object()] for _ in range(1000)]  # long-lived objects of the parent

    def make():
        with open(log, "w") as f:
            f.write(json.dumps(["frozen", gc.get_freeze_count()]) + "\n")
        return _LogSink(log)

    sink = ForkedSink(make)
    assert gc.get_freeze_count() == 0
    sink.close()
    (_, frozen), _ = _lines(log)
    assert frozen >= len(kept)


def test_a_config_error_opening_the_recording_is_raised_in_the_parent(tmp_path: Path):
    def make():
        raise ConfigError("cannot write: Permission denied", file=str(tmp_path / "x.mcap"))

    with pytest.raises(ConfigError) as exc:
        ForkedSink(make)
    assert exc.value.reason == "cannot write: Permission denied"
    assert exc.value.file == str(tmp_path / "x.mcap")


def test_without_waiting_for_ready_a_config_error_reaches_the_next_request(tmp_path: Path):
    """``wait_ready=False`` (fly's flight starts while the child sets up): the child's
    ConfigError is raised by the parent's next request, and the child is gone."""

    def make():
        raise ConfigError("must be below the Nyquist frequency", file="w.toml", key="x")

    sink = ForkedSink(make, wait_ready=False)
    with pytest.raises(ConfigError) as exc:
        for k in range(1000):  # the child's reply arrives while the flight goes on
            sink.block(np.array([k]), np.zeros((1, 6)), [])
            time.sleep(0.001)
    assert (exc.value.reason, exc.value.key) == ("must be below the Nyquist frequency", "x")
    sink.abort()  # nothing left to abort: no error, no hang


def test_without_waiting_for_ready_requests_queue_until_the_sink_is_made(tmp_path: Path):
    log = tmp_path / "log.jsonl"
    gate_r, gate_w = os.pipe()

    def make():
        os.read(gate_r, 1)  # a slow set-up: numba's import, the kernels
        return _LogSink(log)

    sink = ForkedSink(make, wait_ready=False)
    sink.event(1, "flight.segment", "segment 1 started")
    sink.block(np.array([0]), np.ones((1, 6)), [])
    os.write(gate_w, b"x")
    assert sink.close() == log
    assert [item[0] for item in _lines(log)] == ["event", "block", "close"]


def test_the_ready_reply_arriving_amid_requests_is_taken_as_ready(tmp_path: Path):
    """Requests sent back to back while the child becomes ready: whenever its answer
    lands between two of them, it is the ready reply, not a failure."""
    for i in range(20):
        log = tmp_path / f"log{i}.jsonl"
        sink = ForkedSink(lambda log=log: _LogSink(log), wait_ready=False)
        for k in range(200):
            sink.event(k, "k", "d")
        assert sink.close() == log
        assert len(_lines(log)) == 201


def test_an_abort_before_the_child_is_ready_drops_its_files(tmp_path: Path):
    log = tmp_path / "log.jsonl"
    sink = ForkedSink(lambda: _LogSink(log), wait_ready=False)
    sink.abort()  # the flight could not be set up (JSBSim failed to trim)
    assert _lines(log) == [["abort"]]
    assert sink._pid == 0  # reaped


def test_a_failure_in_the_child_drops_its_files_and_reaches_the_parent(tmp_path: Path):
    log = tmp_path / "log.jsonl"
    sink = ForkedSink(lambda: _LogSink(log, fail_on="block"))
    sink.block(np.array([0]), np.zeros((1, 6)), [])
    with pytest.raises(RuntimeError, match="No space left on device"):
        sink.close()  # waits for the child's answer: the failure
    assert _lines(log) == [["abort"]]
    sink.abort()  # nothing left to abort: no error, no hang


def test_a_reported_failure_stops_the_next_request(tmp_path: Path):
    log = tmp_path / "log.jsonl"
    sink = ForkedSink(lambda: _LogSink(log, fail_on="event"))
    sink.event(0, "x", "y")
    assert sink._conn.poll(30)  # the child has reported (it only speaks to report)
    with pytest.raises(RuntimeError, match="No space left on device"):
        sink.block(np.array([0]), np.zeros((1, 6)), [])
    assert _lines(log) == [["abort"]]


def test_abort_asks_the_child_to_drop_its_files(tmp_path: Path):
    log = tmp_path / "log.jsonl"
    sink = ForkedSink(lambda: _LogSink(log))
    sink.abort()
    assert _lines(log) == [["abort"]]


def test_one_process_when_asked_when_a_viewer_is_attached_or_with_threads(monkeypatch):
    monkeypatch.setenv("WASHOUT_SIM_FORK", "0")
    assert not can_fork("off")
    monkeypatch.delenv("WASHOUT_SIM_FORK")
    assert not can_fork("serve") and not can_fork("spawn")
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not can_fork("off")
    finally:
        stop.set()
        t.join()


class _McapSink:
    """Records each block's times as ``/events`` in a real MCAP file (flushed every 0.5 s)."""

    metrics = None

    def __init__(self, path: Path) -> None:
        self.rec = McapRecorder(path, metadata={"run": {"k": "v"}})

    def block(self, t_ns, rows, events):
        for t in t_ns.tolist():
            self.rec.event(t, "step", "")

    def event(self, t_ns, kind, detail):
        self.rec.event(t_ns, kind, detail)

    def close(self, *, keep_serving=False):
        return self.rec.close()

    def abort(self):
        self.rec.abort()


class _FailingSink(_LogSink):
    def block(self, t_ns, rows, events):
        raise RunFailed("disk full: the partial is kept", file="x.mcap")


def _wait_until(cond, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline
        time.sleep(0.01)


def test_a_killed_child_is_recovered_into_the_final_name_and_said_so(tmp_path: Path):
    out = tmp_path / "run.mcap"
    sink = ForkedSink(lambda: _McapSink(out), final_path=out)
    t_ns = np.arange(0, 2_000_000_000, 100_000_000)  # 2 s of steps: several chunks flushed
    sink.block(t_ns, np.zeros((t_ns.size, 6)), [])
    _wait_until(lambda: partial_path_for(out).exists() and partial_path_for(out).stat().st_size)
    sink.event(2_000_000_000, "x", "the child has written the block when it reads this")
    time.sleep(0.2)
    os.kill(sink._pid, signal.SIGKILL)
    _wait_until(lambda: sink._conn.poll())
    with pytest.raises(RunFailed) as exc:
        sink.block(t_ns + 2_000_000_000, np.zeros((t_ns.size, 6)), [])
    msg = str(exc.value)
    assert msg.startswith(f"{out}: the motion process was killed by SIGKILL: recovered"), msg
    assert not partial_path_for(out).exists()
    times = [e["t_s"] for e in read_recording(out).events]
    assert times and times == sorted(times) and times[-1] >= 1.0
    sink.abort()  # the child is gone: nothing to do, no hang


def test_a_child_that_dies_before_writing_anything_says_so(tmp_path: Path):
    out = tmp_path / "never.mcap"
    sink = ForkedSink(lambda: _LogSink(tmp_path / "log.jsonl"), final_path=out)
    os.kill(sink._pid, signal.SIGKILL)
    _wait_until(lambda: sink._conn.poll())
    with pytest.raises(RunFailed, match="killed by SIGKILL before it wrote anything"):
        sink.event(0, "x", "y")
    assert not out.exists()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["TERM", "HUP"])
def test_sigterm_or_sighup_to_the_child_is_passed_on_to_the_parent(tmp_path: Path, sig):
    got: list[int] = []
    old = signal.signal(sig, lambda s, f: got.append(s))
    try:
        log = tmp_path / "log.jsonl"
        sink = ForkedSink(lambda: _LogSink(log))
        os.kill(sink._pid, sig)
        os.kill(sink._pid, sig)  # passed on once
        _wait_until(lambda: got)
        time.sleep(0.2)
        assert got == [sig]
        sink.event(0, "x", "y")  # the child lives on, until the parent says stop
        assert sink.close() == log
        assert _lines(log) == [["event", 0, "x", "y"], ["close"]]
    finally:
        signal.signal(sig, old)


def test_a_run_failure_in_the_child_reaches_the_parent_as_such(tmp_path: Path):
    sink = ForkedSink(lambda: _FailingSink(tmp_path / "log.jsonl"))
    sink.block(np.array([0]), np.zeros((1, 6)), [])
    with pytest.raises(RunFailed) as exc:
        sink.close()
    assert str(exc.value) == "x.mcap: disk full: the partial is kept"
