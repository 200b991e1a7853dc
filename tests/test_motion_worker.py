"""The forked motion process: requests reach it in order, its failures reach the parent.

The sinks here are stand-ins that log what they are asked to a file (the child's memory is
its own); the real sink is exercised end to end by tests/test_e2e.py (both ways, compared
message for message) and tests/test_record_kill.py (signals).
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import numpy as np
import pytest

from washout_sim.config_error import ConfigError
from washout_sim.motion_worker import ForkedSink, can_fork

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


class _LogSink:
    """Writes one JSON line per request; fails on request."""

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


def test_a_config_error_opening_the_recording_is_raised_in_the_parent(tmp_path: Path):
    def make():
        raise ConfigError("cannot write: Permission denied", file=str(tmp_path / "x.mcap"))

    with pytest.raises(ConfigError) as exc:
        ForkedSink(make)
    assert exc.value.reason == "cannot write: Permission denied"
    assert exc.value.file == str(tmp_path / "x.mcap")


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
