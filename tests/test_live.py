"""``washout-sim live`` end to end over 127.0.0.1: a real JSBSim process streaming to it, a
sender that stops and comes back, hostile packets, Ctrl-C. Counts and order are asserted,
never speed: every child process is bounded by a timeout and killed if it outlives it."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from tests.conftest import ROOT, UdpChild, heard_until_quiet
from tests.test_platform_safety import limit_violations as _limit_violations
from washout_sim.platform import load_platform
from washout_sim.realtime.packets import FT_M
from washout_sim.record.reader import read_run

GEOM = load_platform("default")
RATE_HZ = 120.0
DT = 1.0 / RATE_HZ
TOPICS = ("/aircraft/cues", "/platform/actuators", "/platform/pose", "/live/input")


class Live(UdpChild):
    """``washout-sim live`` in a child process, on a free port of 127.0.0.1."""

    def __init__(
        self, out: Path, fmt: str, duration_s: float | None, *extra: str,
        listen: str = "udp://127.0.0.1:0",
    ) -> None:  # fmt: skip
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        dur = [] if duration_s is None else ["--duration", str(duration_s)]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "washout_sim", "live", "--listen", listen,
             "--input", fmt, "-o", str(out), "--rerun", "off", "-q", *dur, *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT,
        )  # fmt: skip
        line = ""
        while "listening" not in line:  # the compile note may come first
            line = self.proc.stderr.readline()
            assert line, self.finish(10)
        self.port = int(re.search(r"\(port (\d+)\)", line).group(1))
        self.listening = line
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)


def csv_line(t: float, f=(0.0, 0.0, -9.80665), w=(0.0, 0.0, 0.0)) -> bytes:
    return (",".join(repr(float(v)) for v in (t, *f, *w)) + "\n").encode()


def send_for(live: Live, t0: float, seconds: float, rate_hz: float = 100.0, fx=1.5) -> float:
    """Stream a surge cue (a steady 1.5 m/s^2 push) for ``seconds``; returns the next t."""
    n = round(seconds * rate_hz)
    start = time.monotonic()
    for k in range(n):
        while time.monotonic() < start + k / rate_hz:
            time.sleep(0.001)
        live.send(csv_line(t0 + k / rate_hz, f=(fx, 0.0, -9.80665), w=(0.0, 0.02, 0.0)))
    return t0 + n / rate_hz


def limit_violations(c: np.ndarray) -> dict:
    """The guard's contract on commanded lengths ``c`` (live starts at rest at neutral)."""
    return _limit_violations(GEOM, c, DT)


def kinds(rec) -> list[tuple[float, str]]:
    return [(e["t_s"], e["kind"]) for e in rec.events]


def first(rec, kind: str, after: float = -1.0) -> float:
    return next(t for t, k in kinds(rec) if k == kind and t > after)


def test_sender_that_stops_parks_within_limits_and_resumes_with_fade_in(tmp_path):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", 7.0)
    try:
        t = send_for(live, 0.0, 2.5)
        time.sleep(1.5)  # silence: far beyond stale_timeout_s (0.1 s) and the park
        send_for(live, t, 2.5)
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    rec = read_run(out, TOPICS)
    ev = kinds(rec)
    # the silence: the last resume, and the stale-input park before it (a loaded machine
    # may add others; counts and order are asserted, not timing)
    resume = [t for t, k in ev if k == "live.resume"][-1]
    stale = [t for t, k in ev if k == "fault_stale" and t < resume][-1]
    ended = [
        e["t_s"] for e in rec.events if e["kind"] == "park" and e["detail"].startswith("ended")
    ]
    assert first(rec, "live.start") < stale < [t for t in ended if t > stale][0] < resume
    c = rec.signals["/platform/actuators"]["commanded_length"]
    assert limit_violations(c) == {}  # at every step, the park and the resume included
    t_s = rec.log_time_ns["/platform/actuators"] / 1e9
    x = rec.signals["/platform/pose"]["limited_position"][:, 0]
    parked = rec.signals["/platform/pose"]["parked"].astype(bool)
    # the surge push moved the platform forward before the stop, parked at neutral after
    k_stale, k_res = np.searchsorted(t_s, stale), np.searchsorted(t_s, resume)
    # the second stop (the sender done, or --duration) parks it again
    after = [t for t, k in kinds(rec) if k in ("fault_stale", "live.stop") and t > resume]
    k_stop = np.searchsorted(t_s, min(after))
    assert x[:k_stale].max() > 0.01
    assert parked[k_stale:k_res].all() and not parked[k_res:k_stop].any()
    L_res = c[k_res - 1]
    np.testing.assert_allclose(L_res, GEOM.neutral_lengths_m, atol=1e-9)
    # fade-in: the resumed motion starts at neutral and grows smoothly, no jump
    fade = x[k_res : k_res + round(0.5 / DT)]
    assert abs(fade[0]) < 1e-5 and fade.max() > abs(fade[0])
    assert x[k_res : k_res + round(2.0 / DT)].max() > 0.01
    assert "1 resumes after a park" in stdout


def test_garbage_truncated_reordered_and_duplicated_packets(tmp_path):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", 4.0)
    garbage = [b"", b"\x00\xff" * 40, b"hello", b"1,2,3", b"1e999,0,0,0,0,0,0", b"x" * 65000]
    n_good = n_ignored = 0
    try:
        live.send(b"before any sample")  # its event is recorded all the same
        time.sleep(0.2)
        t = 0.0
        for k in range(200):
            live.send(csv_line(t, f=(0.5, 0.0, -9.80665)))
            n_good += 1
            if k % 20 == 5:
                live.send(garbage[(k // 20) % len(garbage)])
            if k % 25 == 7:
                live.send(csv_line(t))  # duplicate time stamp
                live.send(csv_line(t - 0.05))  # out of order
                n_ignored += 2
            if k % 50 == 11:
                live.send(csv_line(t)[:-9])  # truncated: too few columns
            t += 0.01
            time.sleep(0.01)
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    rec = read_run(out, TOPICS)
    n_garbage = len([k for k in range(200) if k % 20 == 5])
    n_trunc = len([k for k in range(200) if k % 50 == 11])
    last = rec.signals["/live/input"]
    assert int(last["ignored"][-1]) == n_ignored
    assert int(last["malformed"][-1]) == 1 + n_garbage + n_trunc
    assert int(last["packets"].sum()) == n_good
    samples = last["sample_time_s"]
    assert np.all(np.diff(samples) > 0)  # what was taken is in time order
    assert limit_violations(rec.signals["/platform/actuators"]["commanded_length"]) == {}
    ev = [e for e in rec.events if e["kind"] == "live.malformed"]
    assert len(ev) == 1 and "before any sample" in ev[0]["detail"]


def test_ctrl_c_parks_before_closing(tmp_path):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", None)
    try:
        send_for(live, 0.0, 2.0, fx=2.0)
        live.proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
        live.proc.send_signal(signal.SIGINT)  # an impatient second Ctrl-C changes nothing
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    assert "stopped: stopped by the user" in stdout
    rec = read_run(out, TOPICS)
    stop = first(rec, "live.stop")
    assert (
        stop < first(rec, "fault_stale", after=stop) < rec.log_time_ns["/platform/pose"][-1] / 1e9
    )
    c = rec.signals["/platform/actuators"]["commanded_length"]
    assert limit_violations(c) == {}
    # commands kept flowing until the platform was at neutral, at rest
    np.testing.assert_allclose(c[-2:], np.tile(GEOM.neutral_lengths_m, (2, 1)), atol=1e-9)
    assert bool(rec.signals["/platform/pose"]["parked"][-1])


def test_a_real_jsbsim_process_streams_to_live(tmp_path):
    out, own = tmp_path / "live.mcap", tmp_path / "jsbsim.csv"
    live = Live(out, "jsbsim", 6.0)
    feeder = subprocess.Popen(
        [sys.executable, str(ROOT / "tests" / "jsbsim_feeder.py"), str(live.port), "4.0",
         str(own)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        _, ferr = feeder.communicate(timeout=120)
        assert feeder.returncode == 0, ferr
    finally:
        if feeder.poll() is None:
            feeder.kill()
            feeder.wait()
        code, stdout, err = live.finish()
    assert code == 0, err
    assert "0 malformed" in stdout and "1 headers" in stdout
    ref = np.genfromtxt(own, delimiter=",", names=True)
    rec = read_run(out, TOPICS)
    inp = rec.signals["/live/input"]
    t_in = rec.log_time_ns["/live/input"]
    t_cue = rec.log_time_ns["/aircraft/cues"]
    assert inp["sample_time_s"].size > 100
    k_ref = np.searchsorted(ref["simulationsimtimesec"], inp["sample_time_s"] - 1e-6)
    np.testing.assert_allclose(ref["simulationsimtimesec"][k_ref], inp["sample_time_s"],
                               atol=1e-6)  # fmt: skip
    k_cue = np.searchsorted(t_cue, t_in)
    assert np.array_equal(t_cue[k_cue], t_in)
    cues = rec.signals["/aircraft/cues"]
    f_own = np.column_stack([ref[f"accelerationsapilot{a}ft_sec2"][k_ref] * FT_M for a in "xyz"])
    w_own = np.column_stack([ref[f"velocities{a}rad_sec"][k_ref] for a in "pqr"])
    att_own = np.column_stack([ref[f"attitude{a}rad"][k_ref] for a in ("phi", "theta", "psi")])
    # JSBSim's socket output has 7 significant digits
    np.testing.assert_allclose(cues["specific_force"][k_cue], f_own, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(cues["angular_velocity"][k_cue], w_own, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(cues["attitude"][k_cue], att_own, rtol=1e-6, atol=1e-9)
    # level flight reads f_z near -g, and the platform moved with the pitch-up
    assert np.median(cues["specific_force"][k_cue, 2]) < -7.0
    pose = rec.signals["/platform/pose"]
    assert np.ptp(pose["limited_attitude"][:, 1]) > 1e-3
    assert limit_violations(rec.signals["/platform/actuators"]["commanded_length"]) == {}


def test_bad_options_are_one_line_and_exit_2(tmp_path):
    from tests.conftest import run_cli

    for args, key in (
        (["--listen", "tcp://127.0.0.1:1", "--input", "csv"], "--listen"),
        (["--listen", "udp://127.0.0.1:0", "--input", "csv", "--rate-hz", "5"], "--rate-hz"),
        (["--listen", "udp://127.0.0.1:0", "--input", "csv", "--duration", "-1"], "--duration"),
        (["--listen", "udp://8.8.8.8:5000", "--input", "csv"], "--listen"),
    ):
        res = run_cli("live", *args, "-o", str(tmp_path / "x.mcap"), timeout=120)
        assert res.returncode == 2, (args, res.stderr)
        lines = [ln for ln in res.stderr.splitlines() if not ln.startswith("compiling")]
        assert len(lines) == 1 and key in lines[0], res.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_live_sends_every_step_in_order_with_the_recorded_lengths_and_flags(tmp_path):
    out = tmp_path / "live.mcap"
    rig = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rig.bind(("127.0.0.1", 0))
    rig.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    heard = []
    try:
        url = f"udp://127.0.0.1:{rig.getsockname()[1]}"
        live = Live(out, "csv", 3.0, "--send", url)
        try:
            send_for(live, 0.0, 1.5, fx=2.0)
        finally:
            code, stdout, err = live.finish()
        assert code == 0, err
        heard += heard_until_quiet(rig)
    finally:
        rig.close()
    rec = read_run(out, TOPICS)
    c = rec.signals["/platform/actuators"]["commanded_length"]
    parked = rec.signals["/platform/pose"]["parked"].astype(bool)
    assert len(heard) == c.shape[0]  # one command per recorded step
    d = [_decode(h) for h in heard]
    assert [x["seq"] for x in d] == list(range(len(d)))
    np.testing.assert_array_equal(np.array([x["lengths"] for x in d]), c)
    np.testing.assert_allclose([x["t"] for x in d], rec.log_time_ns["/platform/pose"] / 1e9,
                               atol=1e-9)  # fmt: skip
    assert [bool(x["flags"] & 1) for x in d] == parked.tolist()
    assert parked[-1] and not parked[: round(1.0 / DT)].any()


def _decode(data: bytes) -> dict:
    """The README's packet layout, read field by field (independent of the package)."""
    import struct

    assert len(data) == 116 and data[0:4] == b"WSIM"
    assert struct.unpack_from("<H", data, 4)[0] == 1
    return {
        "flags": struct.unpack_from("<H", data, 6)[0],
        "seq": struct.unpack_from("<I", data, 8)[0],
        "t": struct.unpack_from("<d", data, 12)[0],
        "lengths": struct.unpack_from("<6d", data, 20),
    }


def test_listen_bad_input_is_one_line_and_exit_2(tmp_path):
    from tests.conftest import run_cli

    for args, key in (
        (["tcp://127.0.0.1:1"], "address"),
        (["udp://127.0.0.1:0", "-o", str(tmp_path / "heard.txt")], "heard.txt"),
    ):
        res = run_cli("listen", *args, "--idle-timeout", "1", timeout=60)
        assert res.returncode == 2, (args, res.stderr)
        lines = res.stderr.splitlines()
        assert len(lines) == 1 and key in lines[0] and "Traceback" not in res.stderr
    assert not (tmp_path / "heard.txt").exists()
