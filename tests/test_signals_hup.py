"""SIGHUP (the terminal closed) is a stop like SIGTERM: ``live`` and ``fly --realtime --send``
park the rig, then finish the recording; read back, each recording is complete and ends
parked at neutral, and what the rig heard is every recorded step.

Two ways in: the signal sent to the command (``kill -HUP``, with its output on pipes), and
a real hang-up: the command runs on a pseudo-terminal as its controlling terminal, with its
progress line on it, and the terminal is closed, as a terminal window or an ssh session is
(the kernel hangs it up, every later write to it fails, and SIGHUP is sent). Counts and
order are asserted, never speed; every child process is bounded by a timeout.
"""

from __future__ import annotations

import fcntl
import os
import re
import select
import signal
import socket
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT
from tests.test_listen import Listen, rows
from tests.test_live import TOPICS, Live, csv_line, first, kinds, limit_violations, send_for
from washout_sim.infra.output_path import partial_path_for
from washout_sim.infra.process_signals import (
    deferred_signals,
    install_signal_handlers,
    leave_hung_up_terminal,
    stop_signals,
)
from washout_sim.platform import load_platform
from washout_sim.record.reader import read_run

GEOM = load_platform("default")
FLY_TOPICS = ("/platform/actuators", "/platform/pose")


# -- the policies, in this process ---------------------------------------------------------
def test_sighup_stops_as_sigterm_does_with_its_own_exit_code():
    before = signal.getsignal(signal.SIGHUP)
    done = []
    with pytest.raises(SystemExit) as ei:
        with install_signal_handlers():
            with deferred_signals():  # held for the block, then delivered
                signal.raise_signal(signal.SIGHUP)
                signal.raise_signal(signal.SIGTERM)  # a second stop changes nothing
                done.append("rest of the block")
    assert ei.value.code == 128 + signal.SIGHUP == 129 and done == ["rest of the block"]
    assert signal.getsignal(signal.SIGHUP) is before


def test_a_sighup_ignored_from_the_start_stays_ignored():
    """``nohup``: the command was started to outlive its terminal."""
    before = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        assert signal.SIGHUP not in stop_signals()
        with install_signal_handlers():
            signal.raise_signal(signal.SIGHUP)  # nothing happens
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, before)
    assert signal.SIGHUP in stop_signals()


def test_listen_under_nohup_outlives_the_sighup(tmp_path):
    from tests.test_listen import packet

    heard = tmp_path / "heard.csv"
    lis = Listen("-o", str(heard), preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    try:
        lis.send(packet(0))
        lis.heard(1)
        lis.proc.send_signal(signal.SIGHUP)
        lis.send(packet(1))
        assert lis.heard(1)[0].startswith("seq 1 ")  # still listening
        lis.proc.send_signal(signal.SIGINT)
    finally:
        code, _, err = lis.finish()
    assert code == 0 and "2 packets received (stopped by the user)" in err, err
    assert [int(r["seq"]) for r in rows(heard)] == [0, 1]


def test_leaving_the_terminal_leaves_pipes_and_live_terminals_alone():
    r, w = os.pipe()
    master, slave = os.openpty()
    saved = [os.dup(fd) for fd in (0, 1, 2)]
    try:
        os.dup2(r, 0)
        os.dup2(w, 1)
        os.dup2(slave, 2)  # a terminal that is still there (SIGHUP from `kill`)
        leave_hung_up_terminal()
        assert os.fstat(0).st_ino == os.fstat(r).st_ino
        assert os.fstat(1).st_ino == os.fstat(w).st_ino
        assert os.isatty(2)
    finally:
        for fd, s in zip((0, 1, 2), saved, strict=True):
            os.dup2(s, fd)
            os.close(s)
        for fd in (r, w, master, slave):
            os.close(fd)


# -- a terminal that can be closed ---------------------------------------------------------
def _take_terminal() -> None:
    """In the child (a new session): its stdin, the pseudo-terminal, becomes its
    controlling terminal, as a login shell's is."""
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class Terminal:
    """A pseudo-terminal for one command: what it prints is read all along (it never
    blocks on a full terminal); :meth:`close` hangs it up, as closing the window does."""

    def __init__(self, argv: list[str]) -> None:
        self.master, slave = os.openpty()
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.proc = subprocess.Popen(
            argv, stdin=slave, stdout=slave, stderr=slave, env=env, cwd=ROOT,
            start_new_session=True, preexec_fn=_take_terminal,
        )  # fmt: skip
        os.close(slave)
        self.text = ""
        self._lock = threading.Lock()
        self._stop = False
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while not self._stop:
            r, _, _ = select.select([self.master], [], [], 0.05)
            if not r:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:  # EIO: the command has closed its side
                return
            if not data:
                return
            with self._lock:
                self.text += data.decode("utf-8", "replace")

    def wait_for(self, pattern: str, timeout: float = 120.0) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                m = re.search(pattern, self.text)
            if m:
                return m
            assert self.proc.poll() is None, self.text
            time.sleep(0.02)
        raise AssertionError(f"{pattern!r} not printed: {self.text!r}")

    def close(self) -> None:
        """Close the terminal: the kernel hangs it up and sends SIGHUP to the command."""
        self._stop = True
        self._reader.join(5)
        os.close(self.master)

    def wait(self, timeout: float = 120.0) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()


# -- live ------------------------------------------------------------------------------------
def _assert_live_parked(out: Path, why: str) -> None:
    """A finished live recording that stopped for ``why``, parked at neutral at the end."""
    assert out.exists() and not partial_path_for(out).exists()
    rec = read_run(out, TOPICS)
    stop = [e for e in rec.events if e["kind"] == "live.stop"]
    assert len(stop) == 1 and stop[0]["detail"].startswith(why), stop
    t_stop = stop[0]["t_s"]
    assert t_stop < first(rec, "fault_stale", after=t_stop) < rec.log_time_ns[TOPICS[2]][-1] / 1e9
    ended = [t for t, k in kinds(rec) if k == "park" and t > t_stop]
    assert ended, kinds(rec)
    c = rec.signals["/platform/actuators"]["commanded_length"]
    assert limit_violations(c) == {}
    x = rec.signals["/platform/pose"]["limited_position"][:, 0]
    assert x.max() > 0.01  # the push moved it before the stop
    np.testing.assert_allclose(c[-2:], np.tile(GEOM.neutral_lengths_m, (2, 1)), atol=1e-9)
    assert bool(rec.signals["/platform/pose"]["parked"][-1])


@pytest.mark.parametrize(
    ("sig", "why"),
    [(signal.SIGTERM, "stopped by SIGTERM"), (signal.SIGHUP, "stopped by SIGHUP")],
    ids=["TERM", "HUP"],
)  # SIGINT: tests/test_live.py::test_ctrl_c_parks_before_closing
def test_live_stopped_by_a_signal_parks_then_finishes_the_recording(tmp_path, sig, why):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", None)
    try:
        send_for(live, 0.0, 2.0, fx=2.0)
        live.proc.send_signal(sig)
        time.sleep(0.05)
        live.proc.send_signal(sig)  # twice: a group signal may arrive more than once
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    assert f"stopped: {why}" in stdout and "Traceback" not in err
    _assert_live_parked(out, why)


def test_live_on_a_terminal_that_closes_parks_then_finishes_the_recording(tmp_path):
    out = tmp_path / "live.mcap"
    term = Terminal(
        [sys.executable, "-m", "washout_sim", "live", "--listen", "udp://127.0.0.1:0",
         "--input", "csv", "-o", str(out), "--rerun", "off"]  # no -q: a progress line
    )  # fmt: skip
    try:
        port = int(term.wait_for(r"\(port (\d+)\)").group(1))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for k in range(200):  # 2 s of a surge push at 100 Hz
                sock.sendto(csv_line(k / 100.0, f=(2.0, 0.0, -9.80665)), ("127.0.0.1", port))
                time.sleep(0.01)
        term.wait_for(r"t = +\d+\.\d s")  # its progress line is on the terminal
        term.close()
    finally:
        code = term.wait()
    assert code == 0, term.text
    _assert_live_parked(out, "stopped by SIGHUP")


# -- fly --realtime --send ---------------------------------------------------------------------
@pytest.fixture
def flight(tmp_path) -> Path:
    """level-to-climb for 4 s at 120 Hz: long enough to be stopped midway."""
    src = (ROOT / "aircraft_scenarios" / "level-to-climb.toml").read_text()
    text = re.sub(r"(?m)^duration_s = .*$", "duration_s = 4.0", src)
    path = tmp_path / "four.toml"
    path.write_text(text)
    return path


def _fly_argv(scenario: Path, out: Path, url: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "washout_sim", "fly", str(scenario), "--realtime", "--send",
            url, "-o", str(out), "--rerun", "off", *extra]  # fmt: skip


def _assert_fly_parked(out: Path, heard: Path) -> None:
    """A finished, stopped flight whose last steps parked the rig; the rig heard them all."""
    assert out.exists() and not partial_path_for(out).exists()
    rec = read_run(out, FLY_TOPICS)
    ev = [e["kind"] for e in rec.events]
    assert "realtime.park" in ev and "run.interrupted" in ev, ev
    L = rec.signals["/platform/actuators"]["commanded_length"]
    t = rec.log_time_ns["/platform/actuators"]
    assert (rec.log_time_ns["/platform/pose"] == t).all()  # no step half written
    assert L.shape[0] < round(4.0 * 120)  # stopped before the flight's end ...
    parked = rec.signals["/platform/pose"]["parked"].astype(bool)
    assert parked[-1] and not parked[:30].any()  # ... and parked after the stop
    np.testing.assert_allclose(L[-2:], np.tile(GEOM.neutral_lengths_m, (2, 1)), atol=1e-9)
    got = rows(heard)
    assert [int(r["seq"]) for r in got] == list(range(L.shape[0]))  # every step, in order
    np.testing.assert_array_equal([[float(r[f"l{i}"]) for i in range(1, 7)] for r in got], L)
    assert int(got[-1]["flags"]) & 1  # the rig was told it is parked


@pytest.mark.parametrize(
    ("sig", "code"),
    [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)],
    ids=["INT", "TERM", "HUP"],
)
def test_fly_realtime_stopped_by_a_signal_parks_the_rig_then_finishes(flight, tmp_path, sig, code):
    out, heard = tmp_path / "rt.mcap", tmp_path / "heard.csv"
    lis = Listen("-o", str(heard), "--idle-timeout", "1")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        _fly_argv(flight, out, f"udp://127.0.0.1:{lis.port}", "-q"), env=env, cwd=ROOT,
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        lis.heard(60)  # half a second of the flight has reached the rig
        proc.send_signal(sig)
        stdout, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        lcode, _, lerr = lis.finish()
    assert proc.returncode == code, err
    assert lcode == 0, lerr
    assert "the recording up to there is kept in" in err and "Traceback" not in err
    _assert_fly_parked(out, heard)


def test_fly_realtime_on_a_terminal_that_closes_parks_the_rig_then_finishes(flight, tmp_path):
    out, heard = tmp_path / "rt.mcap", tmp_path / "heard.csv"
    lis = Listen("-o", str(heard), "--idle-timeout", "1")
    term = Terminal(_fly_argv(flight, out, f"udp://127.0.0.1:{lis.port}"))  # progress on
    try:
        lis.heard(60)
        term.close()
    finally:
        code = term.wait()
        lcode, _, lerr = lis.finish()
    assert code == 129, term.text
    assert lcode == 0, lerr
    _assert_fly_parked(out, heard)


# -- listen ------------------------------------------------------------------------------------
def test_listen_on_a_terminal_that_closes_keeps_what_it_heard(tmp_path):
    from tests.test_listen import packet

    heard = tmp_path / "heard.csv"
    term = Terminal([sys.executable, "-m", "washout_sim", "listen", "udp://127.0.0.1:0", "-o",
                     str(heard)])  # fmt: skip  # each packet printed on the terminal
    try:
        port = int(term.wait_for(r"listening on udp://127\.0\.0\.1:(\d+)").group(1))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for k in range(40):
                sock.sendto(packet(k), ("127.0.0.1", port))
            term.wait_for(r"seq 39 ")
            term.close()
            for k in range(40, 400):  # printing them now fails: the terminal is gone
                sock.sendto(packet(k), ("127.0.0.1", port))
    finally:
        code = term.wait()
    assert code == 0, term.text
    seqs = [int(r["seq"]) for r in rows(heard)]
    # the 40 it printed, then those it took until the stop (a burst may lose some on the way)
    assert seqs[:40] == list(range(40)) and seqs == sorted(set(seqs))
    assert not partial_path_for(heard).exists()
