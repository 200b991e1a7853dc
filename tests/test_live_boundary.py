"""The live boundary (issue 26): who may send to ``live``, what a time stamp may be, numbers
parsed strictly, a faulty host parks the platform once.

Through the CLI as a user would (a real JSBSim process streaming with a forger beside it, a
forger on the simulator's own address, a sender restart, a pinned host), and hypothesis
over datagrams into the parsers and the intake. Counts and order are asserted, never
speed; every child process is bounded by a timeout (``tests.test_live.Live``)."""

from __future__ import annotations

import math
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT, run_cli
from tests.test_live import DT, TOPICS, Live, csv_line, kinds, limit_violations
from washout_sim.config_error import ConfigError
from washout_sim.platform import load_platform
from washout_sim.platform.events import HOLD_S
from washout_sim.platform.stage import PlatformStage
from washout_sim.realtime.intake import (
    AHEAD,
    BACK_JUMP,
    BEHIND,
    MAX_AHEAD_S,
    RESTART,
    SENDER_SILENCE_S,
    TAKE,
    AllowedSender,
    Intake,
    SampleClock,
    SenderGate,
    parse_allow_from,
)
from washout_sim.realtime.live import MAX_BACK_STALE, RESUME_HOLD_S
from washout_sim.realtime.packets import (
    MAX_NUMBER_CHARS,
    MAX_TIME_S,
    CueSample,
    PacketError,
    parse_csv_packet,
    parse_jsbsim_packet,
)
from washout_sim.realtime.udp import parse_udp_url
from washout_sim.record.reader import read_run

G = 9.80665
STALE_S = load_platform("default").stale_timeout_s
#: What a forger sends in the issue: a time far ahead, 1e300, a 301-digit integer, ``1_0``.
FORGED_TIMES = (b"100000", b"1e300", b"1" * 301, b"1_0")


def stream(live: Live, t0: float, seconds: float, f=(0.5, 0.0, -G), w=(0.0, 0.0, 0.0),
           sock=None, every=None) -> float:  # fmt: skip
    """CSV samples at 100 Hz from ``t0`` (``every(k, t)`` may send more); returns the next t."""
    sock = sock or live.sock
    n, start = round(seconds * 100), time.monotonic()
    for k in range(n):
        while time.monotonic() < start + k / 100:
            time.sleep(0.001)
        t = t0 + k / 100
        sock.sendto(csv_line(t, f=f, w=w), ("127.0.0.1", live.port))
        if every is not None:
            every(k, t)
    return t0 + n / 100


def last_counts(rec) -> dict:
    inp = rec.signals["/live/input"]
    keys = ("received", "malformed", "ignored", "refused", "restarts")
    return {k: int(inp[k][-1]) for k in keys} | {"accepted": int(inp["packets"].sum())}


def events_of(rec, kind: str) -> list:
    return [e for e in rec.events if e["kind"] == kind]


def bound_socket(host: str) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    return s


# -- through the CLI --------------------------------------------------------------------
def test_a_forger_beside_a_real_jsbsim_stream_is_refused_and_the_stream_goes_on(tmp_path):
    out, own = tmp_path / "live.mcap", tmp_path / "jsbsim.csv"
    live = Live(out, "jsbsim", 8.0)
    feeder = subprocess.Popen(
        [sys.executable, str(ROOT / "tests" / "jsbsim_feeder.py"), str(live.port), "4.0",
         str(own)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    forger = bound_socket("127.0.0.1")
    forger_port = forger.getsockname()[1]
    rest = ",49,0,-9.80665,0,0,0,0,0,0"  # 49 ft/s^2 surge: what the forger wants moved
    forged = [t + rest.encode() for t in FORGED_TIMES]
    forged += [b"<LABELS>,forged", b"garbage", b"0.5,nan,0,0,0,0,0,0,0,0"]
    forged += [f"{2.0 + k / 100!r}{rest}".encode() for k in range(30)]  # a plausible clock
    try:
        for line in feeder.stdout:  # after JSBSim's banner
            if line.strip() == "streaming":
                break
        else:
            raise AssertionError(feeder.stderr.read())
        time.sleep(0.5)  # JSBSim is the active sender now
        for data in forged:
            forger.sendto(data, ("127.0.0.1", live.port))
            time.sleep(0.02)
        _, ferr = feeder.communicate(timeout=120)
        assert feeder.returncode == 0, ferr
    finally:
        forger.close()
        if feeder.poll() is None:
            feeder.kill()
            feeder.wait()
        code, stdout, err = live.finish()
    assert code == 0, err
    rec = read_run(out, TOPICS)
    n = last_counts(rec)
    assert n["refused"] == len(forged) and n["malformed"] == 0 and n["restarts"] == 0
    assert f"{len(forged)} refused" in stdout and "1 headers" in stdout  # JSBSim's own only
    (ev,) = events_of(rec, "live.refused")
    assert f"127.0.0.1:{forger_port}" in ev["detail"]
    assert "another sender is active" in ev["detail"]
    # every sample taken is JSBSim's own, up to its last one: never locked out
    ref = np.genfromtxt(own, delimiter=",", names=True)["simulationsimtimesec"]
    taken = rec.signals["/live/input"]["sample_time_s"]
    k = np.searchsorted(ref, taken - 1e-6)
    np.testing.assert_allclose(ref[k], taken, atol=1e-6)
    assert np.all(np.diff(taken) > 0) and taken[-1] >= ref[-1] - 2.5 / 120
    f_x = rec.signals["/aircraft/cues"]["specific_force"][:, 0]
    assert np.nanmax(np.abs(f_x)) < 49 * 0.3048 / 2  # the forged surge never got in
    assert limit_violations(rec.signals["/platform/actuators"]["commanded_length"]) == {}


def test_a_forger_on_the_simulators_own_address_never_locks_it_out(tmp_path):
    """The forgeries come from the sender's own socket (as a spoofer would): the time
    stamps are what stops them. Counts are exact: they depend on datagram order only."""
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", 4.5)
    rest = b",49,0,-9.80665,0,0,0"
    plan = {50 + 20 * i: t + rest for i, t in enumerate(FORGED_TIMES)}
    ahead, behind = 130, 150  # a forged time 0.5 s ahead (taken), one at -5000 s (not)

    def forge(k, t):
        if k in plan:
            live.send(plan[k])
        elif k == ahead:
            live.send(f"{t + 0.5!r}".encode() + rest)
        elif k == behind:
            live.send(b"-5000" + rest)

    try:
        t_end = stream(live, 0.0, 3.0, every=forge)
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    rec = read_run(out, TOPICS)
    n = last_counts(rec)
    n_real = 300
    # 100000 s ahead: malformed; 1e300, 301 digits, 1_0: malformed by the parser; the one
    # 0.5 s ahead is taken, the real sample after it is behind it (ignored), the next one
    # continues its clock: a restart; -5000 s: one sample behind, ignored
    assert n == {"received": n_real + 6, "malformed": 4, "ignored": 2, "refused": 0,
                 "restarts": 1, "accepted": n_real}  # fmt: skip
    (first,) = events_of(rec, "live.malformed")
    assert "100000" in first["detail"] and f"{MAX_AHEAD_S:g} s ahead" in first["detail"]
    (restart,) = events_of(rec, "live.restart")
    assert "from 1.800 s to 1.320 s" in restart["detail"], restart["detail"]
    taken = rec.signals["/live/input"]["sample_time_s"]
    assert taken[-1] == pytest.approx(t_end - 0.01, abs=1e-9)  # the real stream, to its end
    assert not np.isin(taken, [1e5, -5000.0]).any()
    assert limit_violations(rec.signals["/platform/actuators"]["commanded_length"]) == {}


def test_a_sender_restart_and_a_new_sender_are_taken_up(tmp_path):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", 7.0)
    other = bound_socket("127.0.0.1")
    other_port = other.getsockname()[1]
    try:
        stream(live, 0.0, 1.5)
        stream(live, 0.0, 1.5)  # the same sender, its clock back to 0: a reset
        time.sleep(1.3)  # silent beyond SENDER_SILENCE_S: a new process may take over
        stream(live, 0.0, 2.0, sock=other)
    finally:
        other.close()
        code, stdout, err = live.finish()
    assert code == 0, err
    rec = read_run(out, TOPICS)
    n = last_counts(rec)
    # the reset's first sample is behind (ignored), its second confirms the new clock; the
    # new sender's clock is its own (no restart)
    assert n["restarts"] == 1 and n["ignored"] == 1 and n["accepted"] == 150 + 149 + 200
    (restart,) = events_of(rec, "live.restart")
    assert "from 1.490 s to 0.010 s" in restart["detail"]
    (switch,) = events_of(rec, "live.sender")
    assert f"127.0.0.1:{other_port}" in switch["detail"]
    taken = rec.signals["/live/input"]["sample_time_s"]
    drops = np.flatnonzero(np.diff(taken) < 0)
    assert len(drops) == 2 and taken[-1] == pytest.approx(1.99)
    ev = kinds(rec)
    t_switch, t_resume = switch["t_s"], max(t for t, k in ev if k == "live.resume")
    stale = [t for t, k in ev if k == "fault_stale" and restart["t_s"] < t < t_switch]
    assert stale and t_switch <= t_resume  # parked while silent, resumed with a fade-in
    assert limit_violations(rec.signals["/platform/actuators"]["commanded_length"]) == {}


def test_a_non_loopback_listener_pins_the_first_senders_host(tmp_path):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", 3.0, listen="udp://0.0.0.0:0")
    assert "first sender's host will be pinned" in live.listening
    forger = bound_socket("127.0.0.2")  # another host, as far as live can tell

    def forge(k, t):
        if k >= 20 and k % 10 == 0:
            forger.sendto(csv_line(t + 0.001, f=(9.0, 0.0, -G)), ("127.0.0.1", live.port))

    try:
        stream(live, 0.0, 2.0, every=forge)
    finally:
        forger.close()
        code, stdout, err = live.finish()
    assert code == 0, err
    assert "live: pinned the first sender's host 127.0.0.1" in err
    rec = read_run(out, TOPICS)
    n = last_counts(rec)
    assert n["refused"] == 18 and n["accepted"] == 200
    (pin,) = events_of(rec, "live.pinned")
    assert "127.0.0.1" in pin["detail"]
    (ref,) = events_of(rec, "live.refused")
    assert "127.0.0.2" in ref["detail"] and "not the pinned sender (127.0.0.1)" in ref["detail"]


def test_allow_from_takes_only_the_named_senders(tmp_path):
    out = tmp_path / "live.mcap"
    sim, wrong_port, other = (bound_socket(h) for h in ("127.0.0.3", "127.0.0.4", "127.0.0.1"))
    live = Live(out, "csv", 3.0, "--allow-from", "127.0.0.3", "--allow-from", "127.0.0.4:1")

    def forge(k, t):
        if k % 20 == 10:
            for s in (wrong_port, other):
                s.sendto(csv_line(t + 0.001, f=(9.0, 0.0, -G)), ("127.0.0.1", live.port))

    try:
        assert "cues only from 127.0.0.3, 127.0.0.4:1" in live.listening
        stream(live, 0.0, 2.0, sock=sim, every=forge)
    finally:
        for s in (sim, wrong_port, other):
            s.close()
        code, stdout, err = live.finish()
    assert code == 0, err
    rec = read_run(out, TOPICS)
    n = last_counts(rec)
    assert n["refused"] == 20 and n["accepted"] == 200
    refused = events_of(rec, "live.refused")
    assert len(refused) == 2
    assert all("not --allow-from 127.0.0.3, 127.0.0.4:1" in e["detail"] for e in refused)
    assert np.nanmax(rec.signals["/aircraft/cues"]["specific_force"][:, 0]) < 1.0


def test_nan_and_absurd_cues_park_once_and_event_times_after_a_resume_are_loop_times(tmp_path):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", 7.5)
    try:
        t = stream(live, 0.0, 1.0)
        t = stream(live, t, 1.0, f=(math.nan, 0.0, -G))  # one second of NaN cues
        t_back = t
        t = stream(live, t, 1.0)
        t = stream(live, t, 0.5, w=(1e300, 0.0, 0.0))  # absurd body rates
        t = stream(live, t, 1.0)
        t = stream(live, t, 1.5, f=(15.0, 10.0, -G), w=(0.0, 0.5, 0.0))  # the limiter acts
        stream(live, t, 1.0)
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    rec = read_run(out, TOPICS)
    ev = kinds(rec)
    faults = [t for t, k in ev if k == "fault_nonfinite"]
    assert len(faults) == 2  # one per faulty burst, not one per sample (was 117 per second)
    resumes = [t for t, k in ev if k == "live.resume"]
    # the first resume waits for RESUME_HOLD_S of healthy samples after the NaN burst
    inp, t_in = rec.signals["/live/input"], rec.log_time_ns["/live/input"] / 1e9
    back = t_in[np.searchsorted(inp["sample_time_s"], t_back - 1e-9)]
    first = [t for t in resumes if t > faults[0]][0]
    assert first >= back + RESUME_HOLD_S - 1e-9
    assert not any(faults[0] < t < back for t in resumes)
    second = [t for t in resumes if t > faults[1]][0]
    # an intervention ended after a resume says when it was last active on the loop's
    # clock, HOLD_S before the event (the stage's own clock restarted at the resume)
    ended = []
    for e in rec.events:
        m = re.search(r"last active at t = ([0-9.]+) s", e["detail"])
        if m:
            ended.append(e["t_s"])
            assert e["t_s"] - float(m.group(1)) == pytest.approx(HOLD_S, abs=1.5 * DT), e
    assert any(t > second for t in ended)
    assert limit_violations(rec.signals["/platform/actuators"]["commanded_length"]) == {}


@pytest.mark.parametrize(
    ("args", "key"),
    [
        (["live", "--listen", "udp://user:pw@127.0.0.1:0", "--input", "csv"], "--listen"),
        (["live", "--listen", "udp://127.0.0.1:0?x=1", "--input", "csv"], "--listen"),
        (["live", "--listen", "udp://127.0.0.1:0#frag", "--input", "csv"], "--listen"),
        (["live", "--listen", "udp://127.0.0.1:0", "--input", "csv", "--allow-from",
          "127.0.0.1:0"], "--allow-from"),
        (["live", "--listen", "udp://127.0.0.1:0", "--input", "csv", "--allow-from",
          "udp://127.0.0.1:5000"], "--allow-from"),
        (["listen", "udp://u:p@127.0.0.1:0", "--idle-timeout", "1"], "address"),
    ],
)  # fmt: skip
def test_bad_addresses_are_one_line_and_exit_2(tmp_path, args, key):
    res = run_cli(*args, "-o", str(tmp_path / "x.mcap"), timeout=120)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if not ln.startswith("compiling")]
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []


# -- addresses ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "url",
    ["udp://user:pw@127.0.0.1:5000", "udp://user@127.0.0.1:5000", "udp://127.0.0.1:5000?x=1",
     "udp://127.0.0.1:5000#frag", "udp://127.0.0.1:5000/x", "udp://127.0.0.1:50\n00",
     "udp://127.0.0.1: 5000", "udp:// 127.0.0.1:5000", "udp://127.0.0.1:5000 ",
     "udp://127.0.0.1:+5000", "udp://127.0.0.1:65536", "udp://-h:5000", "udp://127.0.0.1"],
)  # fmt: skip
def test_udp_addresses_are_strict(url):
    with pytest.raises(ConfigError, match="--listen"):
        parse_udp_url(url, "--listen")


def test_good_udp_addresses():
    assert parse_udp_url("udp://127.0.0.1:0", "--listen") == ("127.0.0.1", 0)
    assert parse_udp_url("udp://localhost:5139/", "--listen") == ("localhost", 5139)
    assert parse_udp_url("udp://sim-host.lan:65535", "--send") == ("sim-host.lan", 65535)


def test_allow_from_addresses():
    assert parse_allow_from("127.0.0.1") == (AllowedSender("127.0.0.1"),)
    assert parse_allow_from("localhost:5139") == (AllowedSender("127.0.0.1", 5139),)
    for bad in ("127.0.0.1:0", "127.0.0.1:99999", "127.0.0.1:", "bad host", "a@b", ":5",
                "udp://127.0.0.1:5", "127.0.0.1:5:6"):  # fmt: skip
        with pytest.raises(ConfigError, match="--allow-from"):
            parse_allow_from(bad)


# -- numbers -----------------------------------------------------------------------------
def test_numbers_are_parsed_strictly():
    ok = parse_csv_packet(b" 1.5 , .5, -2., 1e-3,+0,  NaN,-inf\r\n")
    assert ok.t_s == 1.5 and ok.f_A.tolist() == [0.5, -2.0, 1e-3]
    assert ok.w_A[0] == 0.0 and math.isnan(ok.w_A[1]) and ok.w_A[2] == -math.inf
    assert parse_csv_packet(b"-1e9,0,0,-9.8,0,0,0").t_s == -MAX_TIME_S
    for t in (*FORGED_TIMES, b"1e9.5", b"2e9", b"nan", b"-inf", b"0x10", b"1.5.2", b"\xef\xbc\x91",
              b"1 0", b"", b"+", b"e5", b"1e", b"1" * (MAX_NUMBER_CHARS + 1)):  # fmt: skip
        if t == b"100000":
            continue  # a well-formed time: the clock, not the parser, refuses it
        with pytest.raises(PacketError):
            parse_csv_packet(t + b",0,0,-9.8,0,0,0")
    with pytest.raises(PacketError, match="value 3"):
        parse_csv_packet(b"1,0,1_0,-9.8,0,0,0")
    with pytest.raises(PacketError, match="characters"):
        parse_jsbsim_packet(b"1,0,0,-32," + b"0" * 40 + b",0,0,0,0,0")


#: An accepted number, independently: at most 32 of these characters, or a NaN / inf word.
_STRICT = re.compile(r"[0-9.eE+-]{1,32}|[+-]?(nan|inf|infinity)", re.IGNORECASE)
_TOKENS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**400), max_value=10**400).map(str),
    st.sampled_from(["1_0", "nan", "-NaN", "Infinity", "inf", "0x1p3", "１", " 1 ", "", "+",
                     "1e999", "1e-999", ".", "-.5", "5.", "1e+5", "\x00", "1,", "٣"]),
    st.text(max_size=8),
)  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(st.lists(_TOKENS, min_size=1, max_size=12), st.sampled_from([",", ", "]))
def test_hostile_numeric_lines_are_malformed_or_a_finite_plausible_time(tokens, sep):
    data = sep.join(tokens).encode("utf-8", "surrogatepass")
    for parse, n in ((parse_csv_packet, (7, 10)), (parse_jsbsim_packet, (10,))):
        try:
            s = parse(data)
        except PacketError:
            continue
        assert isinstance(s, CueSample) and abs(s.t_s) <= MAX_TIME_S
        values = [c.strip(" \t\r\n") for c in data.decode("ascii").split(",")]
        assert len(values) in n and all(_STRICT.fullmatch(c) for c in values), values


@given(st.lists(st.floats(-1e6, 1e6), min_size=7, max_size=7))
def test_well_formed_lines_are_read_exactly(v):
    s = parse_csv_packet(",".join(repr(x) for x in v).encode())
    assert [s.t_s, *s.f_A, *s.w_A] == v


# -- the clock ---------------------------------------------------------------------------
def test_the_clock_takes_a_restart_and_a_jump_confirmed_by_the_next_sample():
    c = SampleClock(max_back_s=0.05)
    assert [c.judge(t) for t in (10.0, 10.01, 10.0, 9.97, 10.02)] == [TAKE, TAKE, BEHIND,
                                                                      BEHIND, TAKE]  # fmt: skip
    assert c.judge(1e5) == AHEAD and c.judge(10.03) == TAKE  # a single one: dropped
    assert c.judge(0.0) == BACK_JUMP and c.judge(10.04) == TAKE
    assert c.judge(0.0) == BACK_JUMP and c.judge(0.01) == RESTART  # a reset
    assert (c.previous, c.last) == (10.04, 0.01)
    assert c.judge(60.0) == AHEAD and c.judge(60.01) == RESTART  # the clock jumped on
    for t in (math.nan, math.inf, 2e9):
        assert c.judge(t) == AHEAD and c.last == 60.01


R, F = ("127.0.0.1", 40000), ("127.0.0.1", 40001)
STEP_NS = 10_000_000  # the real stream: 100 Hz


def _intake(allowed=(), pin_first=False) -> Intake:
    gate = SenderGate(allowed, pin_first, round(SENDER_SILENCE_S * 1e9))
    return Intake(parse_csv_packet, gate, MAX_BACK_STALE * STALE_S, notify=lambda line: None)


def _real(k: int) -> bytes:
    return csv_line(100.0 + k / 100, f=(0.3, 0.0, -G))


def _run(intake: Intake, n_real: int, forged: dict) -> list[tuple[int, float]]:
    """The real stream (index k at k * 10 ms) with ``forged[k]`` datagrams after sample k,
    one step per datagram; returns (k, t) of the real samples taken."""
    taken = []
    for k in range(n_real):
        arrivals = []
        if intake.take([(_real(k), k * STEP_NS, R)], k, [], arrivals):
            taken.append((k, arrivals[-1][0]))
        for j, (data, src) in enumerate(forged.get(k, ())):
            a = []
            intake.take([(data, k * STEP_NS + j + 1, src)], k, [], a)
            assert all(math.isfinite(t) and abs(t) <= MAX_TIME_S for t, _ in a)
        assert intake.sample is None or abs(intake.sample.t_s) <= MAX_TIME_S
    return taken


def _forgery(k: int):
    """A hostile datagram sent after real sample k: bytes, hostile numbers, or a well-formed
    line with any time stamp (near the real clock or far from it)."""
    t_real = 100.0 + k / 100
    near = st.floats(t_real - 3.0, t_real + 3.0)
    far = st.sampled_from([0.0, -5000.0, 1e5, 1e9, -1e9, 1e300, math.nan, math.inf])
    line = st.tuples(st.one_of(near, far), st.floats(allow_nan=True)).map(
        lambda v: csv_line(v[0], f=(v[1], 0.0, -G))
    )
    hostile = st.sampled_from([t + b",49,0,-9.80665,0,0,0" for t in FORGED_TIMES])
    return st.one_of(line, hostile, st.binary(max_size=64))


@st.composite
def _sparse_forgeries(draw, n_real: int, gap: int, src=None):
    ks = draw(st.lists(st.integers(0, n_real - 1), max_size=8, unique=True))
    ks = [k for i, k in enumerate(sorted(ks)) if i == 0 or k - sorted(ks)[i - 1] >= gap]
    return {k: [(draw(_forgery(k)), src or draw(st.sampled_from([R, F])))] for k in ks}


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_a_pinned_sender_is_all_that_is_taken_whatever_the_others_send(data):
    n = 150
    forged = {k: [(data.draw(_forgery(k)), F)] * data.draw(st.integers(0, 3))
              for k in data.draw(st.lists(st.integers(-1, n - 1), max_size=40))}  # fmt: skip
    intake = _intake(allowed=(AllowedSender(*R),))
    early = forged.pop(-1, [])  # before the simulator's first sample too
    for d, src in early:
        intake.take([(d, 0, src)], 0, [], [])
    taken = _run(intake, n, forged)
    assert [k for k, _ in taken] == list(range(n))  # every real sample, nothing else
    assert intake.refused == len(early) + sum(len(v) for v in forged.values())


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_forgeries_on_the_simulators_own_address_never_lock_it_out(data):
    n = 200
    max_back = MAX_BACK_STALE * STALE_S
    gap = math.ceil(max_back * 100) + 4  # forgeries further apart than their reach
    forged = data.draw(_sparse_forgeries(n, gap, src=R))
    taken = _run(_intake(), n, forged)
    ks = [k for k, _ in taken]
    assert ks[0] == 0 and ks[-1] == n - 1
    # a forgery holds the stream back by at most max_back_s and three samples: never long
    # enough to park the platform
    held = max(np.diff(ks), default=1) * 0.01
    assert held <= max_back + 0.03 + 1e-9 and held < STALE_S


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_another_local_sender_holds_the_input_at_most_until_it_is_silent(data):
    n = 400
    early = data.draw(st.lists(_forgery(0), max_size=2))  # before the simulator starts
    forged = {} if early else data.draw(_sparse_forgeries(n, 1, src=F))
    intake = _intake()
    for d in early:
        intake.take([(d, 0, F)], 0, [], [])
    taken = _run(intake, n, forged)
    ks = [k for k, _ in taken]
    # only a forger that got in first holds the input, until silent for SENDER_SILENCE_S
    if not early:
        assert ks == list(range(n)) and intake.refused == len(forged)
    assert ks[-1] == n - 1 and intake.sample.t_s == pytest.approx(100.0 + (n - 1) / 100)
    held = max(np.diff([-1, *ks]))
    assert held * 0.01 <= SENDER_SILENCE_S + 0.02 + 1e-9


# -- the stage's event times after a reset -----------------------------------------------
def test_event_times_after_a_reset_are_on_the_callers_clock():
    g = load_platform("default")
    st_ = PlatformStage(g, DT)
    neutral = [0.0, 0.0, -g.neutral_height_m]
    beyond = [0.3, 0.0, -g.neutral_height_m]  # past the limiter's knee

    def texts():
        out = []
        for k in range(240):
            o = st_.step(beyond if k < 60 else neutral, [0.0, 0.0, 0.0])
            out += [(k, e.detail) for e in o.events if "last active" in e.detail]
        return out

    (k, before), *_ = texts()
    st_.reset()
    st_.time_origin_s = 10.0
    (k2, after), *_ = texts()
    t_before = float(re.search(r"t = ([0-9.]+) s", before).group(1))
    t_after = float(re.search(r"t = ([0-9.]+) s", after).group(1))
    assert k == k2 and t_after == pytest.approx(t_before + 10.0)
    assert t_after == pytest.approx(10.0 + k * DT - HOLD_S, abs=DT)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=60))
def test_the_intake_never_takes_a_non_finite_or_absurd_time_whatever_a_parser_gives(times):
    """Defence in depth: the clock refuses what a (lax) parser would let through."""
    samples = iter(CueSample(t, np.zeros(3), np.zeros(3), np.zeros(3)) for t in times)
    gate = SenderGate((), False, round(SENDER_SILENCE_S * 1e9))
    intake = Intake(lambda data: next(samples), gate, 0.025, notify=lambda line: None)
    arrivals, events = [], []
    for k in range(len(times)):
        intake.take([(b"", k * STEP_NS, R)], k, events, arrivals)
    assert all(abs(t) <= MAX_TIME_S for t, _ in arrivals)
    assert intake.accepted == len(arrivals) and intake.received == len(times)
    assert intake.accepted + intake.malformed + intake.ignored == len(times)


def test_a_stall_of_the_reader_is_not_the_active_senders_silence():
    intake = _intake()
    assert intake.take([(_real(0), 0, R)], 0, [], [])
    late = 3 * round(SENDER_SILENCE_S * 1e9)  # the loop stalled: everything read at once
    batch = [(csv_line(200.0), late, F), (_real(1), late + 1, R), (_real(2), late + 2, R)]
    assert intake.take(batch, 1, [], [])
    assert intake.refused == 1 and intake.sample.t_s == 100.02 and intake.gate.active == R


def test_nothing_admitted_is_a_clear_failure_and_nothing_written(tmp_path):
    out = tmp_path / "live.mcap"
    live = Live(out, "csv", 1.5, "--allow-from", "127.0.0.9")
    try:
        for k in range(20):
            live.send(csv_line(k / 100))
            time.sleep(0.01)
    finally:
        code, stdout, err = live.finish()
    assert code == 1 and "Traceback" not in err  # the run failed (its input was not bad)
    (line,) = [ln for ln in err.splitlines() if "error" in ln]
    assert "no sample arrived" in line and "20 datagrams refused" in line
    assert list(tmp_path.iterdir()) == []
