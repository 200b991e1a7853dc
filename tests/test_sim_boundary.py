"""The live boundary (issue 26) over the simulator inputs of issue 29: X-Plane's data output,
its ``RREF`` answers and FlightGear's generic protocol pass the same intake as JSBSim and
csv: the sender gate, strict numbers, the time-stamp checks.

Through the CLI (a forger beside an X-Plane or FlightGear stream is refused and never moves
the platform) and hypothesis over the intake with each new parser (a forger beside the
stream, forgeries on the simulator's own address, any time stamp a packet may carry).
Counts and order are asserted, never speed."""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.test_live import TOPICS, Live, limit_violations
from tests.test_live_boundary import bound_socket, events_of, last_counts
from tests.test_sim_inputs import CASES, fg_line, rref_answer, xplane_data
from washout_sim.platform import load_platform
from washout_sim.realtime.intake import SENDER_SILENCE_S, AllowedSender, Intake, SenderGate
from washout_sim.realtime.live import MAX_BACK_STALE, PARSERS
from washout_sim.realtime.packets import MAX_NUMBER_CHARS, MAX_TIME_S, PacketError
from washout_sim.realtime.sim.flightgear import parse_flightgear_packet
from washout_sim.realtime.sim.xplane import parse_xplane
from washout_sim.realtime.sim.xplane_rref import DATAREFS
from washout_sim.record.reader import read_run

G = 9.80665
STALE_S = load_platform("default").stale_timeout_s
SUBS = dict(enumerate(DATAREFS))  # every dataref subscribed, index = position
#: What the forger wants moved: 49 ft/s^2 (14.9 m/s^2) of surge, far beyond any case here.
SURGE = (49 * 0.3048, 0.0, -G)
R, F = ("127.0.0.1", 40000), ("127.0.0.1", 40001)
STEP_NS = 10_000_000  # the real stream: 100 Hz


def packet(sim: str, t: float, f=CASES["level"][0], w=(0.0, 0.0, 0.0), att=(0.0, 0.0, 0.0)):
    """One datagram of ``sim`` stamped ``t`` (X-Plane's data output carries no time)."""
    if sim == "flightgear":
        return fg_line(t, f, w, att)
    if sim == "xplane-rref":
        return _rref(t, f, w, att)
    return xplane_data(f, w, att)


def _rref(t: float, f, w, att) -> bytes:
    """An ``RREF`` answer of any float32 time (``rref_answer`` takes a named case)."""
    vals = (t, -f[0] / G, f[1] / G, -f[2] / G, *w, *(a * 180 / math.pi for a in att))
    return b"RREF," + b"".join(struct.pack("<if", i, v) for i, v in enumerate(vals))


def parser(sim: str):
    return PARSERS["flightgear" if sim == "flightgear" else "xplane"]


# -- the parsers refuse what csv refuses ------------------------------------------------------
@pytest.mark.parametrize("t", [2e9, -2e9, 1e10, math.nan, math.inf])
def test_a_flightgear_time_that_is_absurd_is_malformed(t):
    with pytest.raises(PacketError, match="time"):
        parse_flightgear_packet(fg_line(t, *CASES["level"]))


def test_a_flightgear_number_longer_than_csvs_is_malformed():
    line = b"1," + b"1" * (MAX_NUMBER_CHARS + 1) + b",0,-32,0,0,0,0,0,0\n"
    with pytest.raises(PacketError, match=f"more than {MAX_NUMBER_CHARS}"):
        parse_flightgear_packet(line)
    assert parse_flightgear_packet(b"1," + b"1" * MAX_NUMBER_CHARS + b",0,-32,0,0,0,0,0,0\n")


@pytest.mark.parametrize("t", [2e9, -2e9, 3e38, math.nan, math.inf])
def test_an_rref_time_that_is_absurd_is_malformed(t):
    with pytest.raises(PacketError, match="time"):
        parse_xplane(_rref(t, *CASES["level"]))
    assert parse_xplane(rref_answer(SUBS, 1e8, "level")).t_s == 1e8  # float32 exact


# -- through the CLI ----------------------------------------------------------------------------
@pytest.mark.parametrize("sim", ["xplane", "flightgear"])
def test_a_forger_beside_a_simulator_stream_is_refused_and_the_stream_goes_on(tmp_path, sim):
    out = tmp_path / f"{sim}.mcap"
    live = Live(out, sim, 2.5)
    forger = bound_socket("127.0.0.1")
    forger_port = forger.getsockname()[1]
    kind = "flightgear" if sim == "flightgear" else "xplane-rref"
    # the simulator's own format (any time stamp: plausible, far, absurd) and others'
    forged = [packet(sim, 0.5 + k / 100, f=SURGE) for k in range(20)]
    forged += [packet(kind, t, f=SURGE) for t in (1e5, 1e9, 2e9, math.nan)]
    forged += [b"1e300,49,0,-9.80665,0,0,0", b"garbage", xplane_data(SURGE, (0, 0, 0), (0, 0, 0))]
    n_real = 150
    try:
        start = time.monotonic()
        for k in range(n_real):
            while time.monotonic() < start + k / 100:
                time.sleep(0.001)
            live.send(packet(sim, k / 100))
            if k >= 50 and (k - 50) < len(forged):  # the simulator is the active sender
                forger.sendto(forged[k - 50], ("127.0.0.1", live.port))
    finally:
        forger.close()
        code, stdout, err = live.finish()
    assert code == 0, err
    assert f"input: {n_real + len(forged)} packets, {n_real} accepted, 0 malformed" in stdout
    assert f"{len(forged)} refused (not the pinned or active sender)" in stdout, stdout
    rec = read_run(out, TOPICS)
    n = last_counts(rec)
    assert n["refused"] == len(forged) and n["accepted"] == n_real and n["restarts"] == 0
    (ev,) = events_of(rec, "live.refused")
    assert f"127.0.0.1:{forger_port}" in ev["detail"] and "another sender is active" in ev["detail"]
    f_x = rec.signals["/aircraft/cues"]["specific_force"][:, 0]
    assert np.nanmax(np.abs(f_x)) < 1e-3  # level flight only: the forged surge never got in
    assert limit_violations(rec.signals["/platform/actuators"]["commanded_length"]) == {}


# -- hypothesis over the intake with each new parser ------------------------------------------
def _intake(sim: str, allowed=()) -> Intake:
    gate = SenderGate(allowed, False, round(SENDER_SILENCE_S * 1e9))
    return Intake(parser(sim), gate, MAX_BACK_STALE * STALE_S, notify=lambda line: None)


def _forgery(sim: str, k: int):
    """A hostile datagram after real sample k: bytes, or a packet of this input (or another
    one) with any time stamp, moving the platform the forger's way."""
    t_real = 100.0 + k / 100
    near = st.floats(t_real - 3.0, t_real + 3.0)
    far = st.sampled_from([0.0, -5000.0, 1e5, 1e9, -1e9, 2e9, 1e300, math.nan, math.inf])
    kinds = st.sampled_from(["flightgear", "xplane-rref", "xplane-data"])
    pkt = st.tuples(kinds, st.one_of(near, far)).map(
        lambda v: packet(v[0], v[1] if v[0] == "flightgear" else _f32(v[1]), f=SURGE)
    )
    return st.one_of(pkt, st.binary(max_size=64))


def _f32(t: float) -> float:
    """``t`` as a float32 carries it (beyond its range: infinite)."""
    try:
        return struct.unpack("<f", struct.pack("<f", t))[0]
    except OverflowError:
        return math.copysign(math.inf, t)


def _run(sim: str, intake: Intake, n_real: int, forged: dict) -> list[int]:
    """The real stream from R (sample k at k * 10 ms), ``forged[k]`` datagrams after sample k;
    returns the k of the real samples taken. Nothing taken is the forger's surge or has a
    non-finite or absurd time."""
    taken = []
    for k in range(n_real):
        arrivals: list = []
        if intake.take([(packet(sim, 100.0 + k / 100), k * STEP_NS, R)], k, [], arrivals):
            taken.append(k)
        for j, (data, src) in enumerate(forged.get(k, ())):
            a: list = []
            intake.take([(data, k * STEP_NS + j + 1, src)], k, [], a)
            assert all(abs(t) <= MAX_TIME_S for t, _ in a)
        assert intake.sample is None or abs(intake.sample.t_s) <= MAX_TIME_S
    return taken


SIMS = ["flightgear", "xplane-rref", "xplane-data"]


@pytest.mark.parametrize("sim", SIMS)
@pytest.mark.parametrize("pinned", [True, False])
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_a_forger_beside_a_simulator_stream_is_refused_whatever_it_sends(sim, pinned, data):
    n = 120
    ks = data.draw(st.lists(st.integers(0, n - 1), max_size=30))
    forged = {k: [(data.draw(_forgery(sim, k)), F)] * data.draw(st.integers(1, 3)) for k in ks}
    intake = _intake(sim, allowed=(AllowedSender(*R),) if pinned else ())
    taken = _run(sim, intake, n, forged)
    # every real sample and nothing else: pinned, or the simulator active (never silent)
    assert taken == list(range(n))
    assert intake.refused == sum(len(v) for v in forged.values())
    assert intake.accepted == n and intake.gate.active == R
    assert abs(intake.sample.f_A[0]) < 1e-3


@pytest.mark.parametrize("sim", ["flightgear", "xplane-rref"])
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_forgeries_on_a_simulators_own_address_never_lock_it_out(sim, data):
    n = 200
    max_back = MAX_BACK_STALE * STALE_S
    gap = math.ceil(max_back * 100) + 4  # forgeries further apart than their reach
    ks = sorted(data.draw(st.lists(st.integers(0, n - 1), max_size=8, unique=True)))
    ks = [k for i, k in enumerate(ks) if i == 0 or k - ks[i - 1] >= gap]
    kinds = st.sampled_from(["flightgear", "xplane-rref"])
    forged = {}
    for k in ks:  # this input's own packets: the data output has no time stamp to judge
        far = st.sampled_from([1e5, 2e9, 1e300, math.nan, -math.inf])
        t = data.draw(st.one_of(st.floats(100.0 + k / 100 - 3, 100.0 + k / 100 + 3), far))
        kind = data.draw(kinds)
        forged[k] = [(packet(kind, t if kind == "flightgear" else _f32(t), f=SURGE), R)]
    taken = _run(sim, _intake(sim), n, forged)
    assert taken[0] == 0 and taken[-1] == n - 1
    held = max(np.diff(taken), default=1) * 0.01
    assert held <= max_back + 0.03 + 1e-9 and held < STALE_S


@pytest.mark.parametrize("sim", ["flightgear", "xplane-rref"])
@settings(max_examples=60, deadline=None)
@given(times=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=40))
def test_the_intake_never_takes_a_non_finite_or_absurd_time_from_a_simulator(sim, times):
    intake = _intake(sim)
    arrivals: list = []
    for k, t in enumerate(times):
        data = packet(sim, t if sim == "flightgear" else _f32(t))
        intake.take([(data, k * STEP_NS, R)], k, [], arrivals)
    assert all(abs(t) <= MAX_TIME_S for t, _ in arrivals)
    assert intake.accepted == len(arrivals) and intake.received == len(times)
    assert intake.accepted + intake.malformed + intake.ignored == len(times)
    if intake.malformed:  # the first one's reason and bytes, for the error of a run
        reason, head = intake.first_malformed
        assert head and ("time" in reason or f"more than {MAX_NUMBER_CHARS}" in reason)
