"""Simulator inputs of ``live``: X-Plane's UDP data output and FlightGear's generic protocol.

Packets are built here from the public descriptions (REFERENCE.md, "Rig and simulator wire
formats"): X-Plane's ``DATA`` records by ``struct``, FlightGear's lines by printf-style
formatting of the shipped protocol's chunks. The signs on level flight, a coordinated turn
and a pitch-up, unit by unit and end to end through ``live``; hostile bytes into both
parsers; packets of one simulator into another's input, named in one line.
"""

from __future__ import annotations

import math
import re
import struct
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT
from washout_sim.realtime.live import PARSERS
from washout_sim.realtime.names import INPUT_FORMATS
from washout_sim.realtime.packets import PacketError
from washout_sim.realtime.sim.flightgear import CHUNKS, parse_flightgear_packet
from washout_sim.realtime.sim.xplane import parse_xplane_packet
from washout_sim.record.reader import read_run

G = 9.80665
D = math.pi / 180.0
V = 60.0  # true airspeed of the turn, m/s
PHI = 30.0 * D  # bank of the coordinated turn
OMEGA = G * math.tan(PHI) / V  # its turn rate, rad/s (level turn: tan(phi) = V omega / g)


def test_the_cli_lists_exactly_the_registered_inputs():
    assert tuple(INPUT_FORMATS) == tuple(PARSERS)


# -- the three manoeuvres, as each simulator reports them ---------------------------------
# (name, body specific force f in m/s^2, body rates p, q, r in rad/s, roll, pitch, yaw rad)
CASES = {
    "level": ((0.0, 0.0, -G), (0.0, 0.0, 0.0), (0.0, 0.05, 1.0)),
    # steady coordinated turn to the right: load factor 1 / cos(phi) along -z, no side
    # force; body rates q = omega sin(phi), r = omega cos(phi) (level attitude otherwise)
    "turn": (
        (0.0, 0.0, -G / math.cos(PHI)),
        (0.0, OMEGA * math.sin(PHI), OMEGA * math.cos(PHI)),
        (PHI, 0.0, 2.0),
    ),  # fmt: skip
    # pull-up through level: 1.5 g, nose rising at 0.1 rad/s
    "pitch-up": ((0.0, 0.0, -1.5 * G), (0.0, 0.1, 0.0), (0.0, 0.0, 0.5)),
    # take-off roll: pushed back into the seat, f_x > 0 (a = 3 m/s^2 forward)
    "take-off roll": ((3.0, 0.0, -G), (0.0, 0.0, 0.0), (0.0, 0.0, 0.5)),
}


def xplane_data(f, w, att) -> bytes:
    """``DATA`` + one byte, then records ``<i8f``: 4 (g normal at 4, axial 5, side 6),
    16 (Q, P, R rad/s), 17 (pitch, roll, heading deg); -999 for the unused slots."""
    u = -999.0
    # X-Plane's loads in g: normal +1 level, axial + aft, side + right (xplane.py's note)
    g_n, g_a, g_s = -f[2] / G, -f[0] / G, f[1] / G
    recs = [
        struct.pack("<i8f", 4, 0.2, u, 0.0, u, g_n, g_a, g_s, u),
        struct.pack("<i8f", 16, w[1], w[0], w[2], u, u, u, u, u),
        struct.pack("<i8f", 17, att[1] / D, att[0] / D, att[2] / D, att[2] / D, u, u, u, u),
    ]
    return b"DATA*" + b"".join(recs)


def fg_line(t, f, w, att) -> bytes:
    """A line as FlightGear's generic protocol writes the shipped file's chunks: printf
    formats, ',' between, a newline at the end; the rates are its Euler angle rates."""
    phi, theta, _ = att
    p, q, r = w
    # body rates -> Euler rates (the inverse of the kinematic relation)
    dphi = p + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(theta)
    dtheta = q * math.cos(phi) - r * math.sin(phi)
    dpsi = (q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta)
    ft = [v / 0.3048 for v in f]
    vals = [t, *ft, dphi / D, dtheta / D, dpsi / D, *(a / D for a in att)]
    fmts = _protocol_formats()
    return (",".join(fm % v for fm, v in zip(fmts, vals, strict=True)) + "\n").encode("ascii")


def _protocol_formats() -> list[str]:
    root = ET.parse(ROOT / "aircraft_scenarios" / "washout-sim-flightgear.xml").getroot()
    out = root.find("generic/output")
    assert out.findtext("line_separator") == "newline" and out.findtext("var_separator") == ","
    chunks = out.findall("chunk")
    assert tuple(c.findtext("node").strip() for c in chunks) == CHUNKS
    return [c.findtext("format") for c in chunks]


@pytest.mark.parametrize("case", list(CASES))
def test_xplane_signs(case):
    f, w, att = CASES[case]
    s = parse_xplane_packet(xplane_data(f, w, att))
    np.testing.assert_allclose(s.f_A, f, atol=1e-5 * G)
    np.testing.assert_allclose(s.w_A, w, atol=1e-6)
    np.testing.assert_allclose(s.attitude, att, atol=1e-6)


@pytest.mark.parametrize("case", list(CASES))
def test_flightgear_signs(case):
    f, w, att = CASES[case]
    s = parse_flightgear_packet(fg_line(12.5, f, w, att))
    assert s.t_s == 12.5
    np.testing.assert_allclose(s.f_A, f, atol=1e-4)  # %.5f of ft/s^2
    np.testing.assert_allclose(s.w_A, w, atol=1e-6)
    np.testing.assert_allclose(s.attitude, att, atol=1e-6)


def test_flightgear_converts_euler_rates_to_body_rates_when_pitched_and_banked():
    att = (20 * D, 10 * D, 0.0)
    w = (0.05, -0.02, 0.08)
    s = parse_flightgear_packet(fg_line(1.0, (0.0, 0.0, -G), w, att))
    np.testing.assert_allclose(s.w_A, w, atol=2e-6)  # %.5f deg/s


@pytest.mark.parametrize(
    ("data", "why"),
    [
        (b"DATA*" + struct.pack("<i8f", 4, *[0.0] * 8), "no data set 16"),
        (b"DATA*" + bytes(35), r"5 \+ 36 n"),
        (b"DATA*", r"5 \+ 36 n"),
        (b"RREF," + bytes(8), "not an X-Plane DATA packet"),
        (b"DATA*" + struct.pack("<i8f", 4, *[0.0] * 8) * 2, "data set 4 twice"),
    ],
)
def test_bad_xplane_packets_say_why(data, why):
    with pytest.raises(PacketError, match=why):
        parse_xplane_packet(data)


def test_an_unused_value_where_one_is_read_is_refused():
    f, w, att = CASES["level"]
    data = bytearray(xplane_data(f, w, att))
    struct.pack_into("<f", data, 5 + 4 + 4 * 4, -999.0)  # g normal of data set 4
    with pytest.raises(PacketError, match="-999"):
        parse_xplane_packet(bytes(data))


@pytest.mark.parametrize(
    "line",
    [b"1_0,0,0,-32,0,0,0,0,0,0\n", b"nan,0,0,-32,0,0,0,0,0,0\n", b"inf,0,0,-32,0,0,0,0,0,0",
     b"1,0,0,-32,0,0,0,0,0\n", b"1,0x10,0,-32,0,0,0,0,0,0\n", b"1, 2,0,-32,0,0,0,0,0,0\n",
     "1,0,0,-32,0,0,0,0,0,\u0660".encode()],
)  # fmt: skip
def test_bad_flightgear_lines_are_packet_errors(line):
    with pytest.raises(PacketError):
        parse_flightgear_packet(line)


@settings(max_examples=400, deadline=None)
@given(st.one_of(st.binary(max_size=200),
                 st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32),
                          min_size=9, max_size=9).map(lambda v: b"DATA@" + b"".join(
                              struct.pack("<i8f", i, *v[:8]) for i in (4, 16, 17)))))  # fmt: skip
def test_hostile_bytes_into_xplane_only_packet_errors_and_finite_times(data):
    try:
        s = parse_xplane_packet(data)
    except PacketError:
        return
    assert math.isfinite(s.t_s) and s.f_A.shape == (3,) and s.w_A.shape == (3,)


@settings(max_examples=400, deadline=None)
@given(st.one_of(
    st.binary(max_size=200),
    st.lists(st.one_of(st.floats(), st.text(max_size=6)), min_size=10, max_size=10).map(
        lambda v: ",".join(map(str, v)).encode("utf-8")),
))  # fmt: skip
def test_hostile_bytes_into_flightgear_only_packet_errors_and_finite_times(data):
    try:
        s = parse_flightgear_packet(data)
    except PacketError:
        return
    assert math.isfinite(s.t_s)


# -- end to end through live -----------------------------------------------------------------
def _fly_cases(live, packet, rate_hz: float = 100.0, each_s: float = 1.0) -> None:
    k = 0
    start = time.monotonic()
    for case in CASES:
        f, w, att = CASES[case]
        for _ in range(round(each_s * rate_hz)):
            while time.monotonic() < start + k / rate_hz:
                time.sleep(0.001)
            live.send(packet(k / rate_hz, f, w, att))
            k += 1


@pytest.mark.parametrize("sim", ["xplane", "flightgear"])
def test_live_takes_each_simulator_with_the_signs_right(tmp_path, sim):
    from tests.test_live import Live

    out = tmp_path / f"{sim}.mcap"
    live = Live(out, sim, len(CASES) + 0.5)
    try:
        if sim == "xplane":
            _fly_cases(live, lambda t, f, w, a: xplane_data(f, w, a))
        else:
            _fly_cases(live, fg_line)
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    n = 100 * len(CASES)
    assert re.search(rf"input: {n} packets, {n} accepted, 0 malformed", stdout), stdout
    rec = read_run(out, ("/aircraft/cues",))
    cues = rec.signals["/aircraft/cues"]
    t = rec.log_time_ns["/aircraft/cues"] / 1e9
    for i, case in enumerate(CASES):  # the middle of each second
        f, w, _ = CASES[case]
        k = int(np.searchsorted(t, i + 0.5))
        np.testing.assert_allclose(cues["specific_force"][k], f, atol=1e-3, err_msg=case)
        np.testing.assert_allclose(cues["angular_velocity"][k], w, atol=1e-5, err_msg=case)


def test_xplane_packets_into_csv_say_how_many_arrived_and_why_refused(tmp_path):
    from tests.test_live import Live

    live = Live(tmp_path / "x.mcap", "csv", 1.5)
    try:
        f, w, att = CASES["level"]
        for _ in range(120):
            live.send(xplane_data(f, w, att))
            time.sleep(0.002)
    finally:
        code, _, err = live.finish()
    assert code == 1
    last = err.strip().splitlines()[-1]
    assert "120 packets arrived, none accepted as --input csv (120 malformed; the first: " in last
    assert "it looks like --input xplane" in last and last.endswith("nothing recorded")
    assert not (tmp_path / "x.mcap").exists()


# -- X-Plane's dataref subscription (RREF) ----------------------------------------------------
#: what X-Plane would answer for each dataref path, a coordinated turn (REFERENCE.md names)
def _rref_values(t: float, case: str) -> dict[str, float]:
    f, w, att = CASES[case]
    return {
        "sim/time/total_running_time_sec": t,
        "sim/flightmodel/forces/g_axil": -f[0] / G,
        "sim/flightmodel/forces/g_side": f[1] / G,
        "sim/flightmodel/forces/g_nrml": -f[2] / G,
        "sim/flightmodel/position/Prad": w[0],
        "sim/flightmodel/position/Qrad": w[1],
        "sim/flightmodel/position/Rrad": w[2],
        "sim/flightmodel/position/phi": att[0] / D,
        "sim/flightmodel/position/theta": att[1] / D,
        "sim/flightmodel/position/psi": att[2] / D,
    }


def rref_answer(subs: dict[int, str], t: float, case: str) -> bytes:
    """``RREF`` + one byte, then (int32 index, float32 value) pairs, little-endian."""
    vals = _rref_values(t, case)
    return b"RREF," + b"".join(struct.pack("<if", i, vals[p]) for i, p in subs.items())


@pytest.mark.parametrize("case", list(CASES))
def test_rref_answers_signs(case):
    from washout_sim.realtime.sim.xplane import parse_xplane
    from washout_sim.realtime.sim.xplane_rref import DATAREFS

    subs = dict(enumerate(DATAREFS))
    s = parse_xplane(rref_answer(subs, 3.25, case))
    f, w, att = CASES[case]
    assert s.t_s == 3.25
    np.testing.assert_allclose(s.f_A, f, atol=1e-5 * G)
    np.testing.assert_allclose(s.w_A, w, atol=1e-6)
    np.testing.assert_allclose(s.attitude, att, atol=1e-6)


@settings(max_examples=400, deadline=None)
@given(st.one_of(
    st.binary(max_size=200).map(lambda b: b"RREF" + b),
    st.lists(st.tuples(st.integers(-3, 12), st.floats(width=32)), max_size=14).map(
        lambda pairs: b"RREF," + b"".join(struct.pack("<if", i, v) for i, v in pairs)),
))  # fmt: skip
def test_hostile_rref_answers_only_packet_errors_and_finite_times(data):
    from washout_sim.realtime.sim.xplane import parse_xplane

    try:
        s = parse_xplane(data)
    except PacketError:
        return
    assert math.isfinite(s.t_s)


class XPlaneStandIn:
    """X-Plane on 127.0.0.1: takes ``RREF`` requests (``<4sxii400s``: frequency, index, a
    null-terminated dataref path) and answers each subscribed index to the requester."""

    def __init__(self) -> None:
        import socket

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.requests: list[tuple[int, int, str]] = []
        self.peer = None

    def take_requests(self, n: int, timeout: float = 30.0) -> dict[int, str]:
        self.sock.settimeout(timeout)
        while len(self.requests) < n:
            data, self.peer = self.sock.recvfrom(2048)
            assert len(data) == 413 and data[:5] == b"RREF\0"
            freq, idx = struct.unpack_from("<ii", data, 5)
            path = data[13:].split(b"\0", 1)[0].decode("ascii")
            self.requests.append((freq, idx, path))
        return {i: p for f, i, p in self.requests[-n:] if f > 0}


def test_live_subscribes_to_x_plane_and_takes_its_answers(tmp_path):
    import subprocess
    import sys

    xp = XPlaneStandIn()
    rig = tmp_path / "rig.toml"
    rig.write_text(f'[input]\nformat = "xplane"\nlisten = "udp://127.0.0.1:0"\n'
                   f'subscribe = "udp://127.0.0.1:{xp.port}"\n')  # fmt: skip
    out = tmp_path / "x.mcap"
    env = dict(__import__("os").environ)
    env["PYTHONPATH"] = str(ROOT) + ":" + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "washout_sim", "live", "--rig", str(rig), "--duration", "2.5",
         "-o", str(out), "--rerun", "off", "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT,
    )  # fmt: skip
    try:
        subs = xp.take_requests(10)
        assert sorted(subs.values()) == sorted(_rref_values(0.0, "turn"))
        assert {f for f, _, _ in xp.requests} == {120}  # at the loop's rate
        t0 = time.monotonic()
        for k in range(200):
            while time.monotonic() < t0 + k / 100:
                time.sleep(0.001)
            xp.sock.sendto(rref_answer(subs, 10.0 + k / 100, "turn"), xp.peer)
        xp.take_requests(20)  # the end: every index again, at frequency 0
        assert [(f, i) for f, i, _ in xp.requests[10:]] == [(0, i) for i in range(10)]
        stdout, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        xp.sock.close()
    assert proc.returncode == 0, err
    assert "input: 200 packets, 200 accepted, 0 malformed" in stdout
    cues = read_run(out, ("/aircraft/cues",)).signals["/aircraft/cues"]
    f, w, _ = CASES["turn"]
    np.testing.assert_allclose(cues["specific_force"][100], f, atol=1e-4)
    np.testing.assert_allclose(cues["angular_velocity"][100], w, atol=1e-6)


def test_live_summary_counts_and_names_the_packets_it_refused(tmp_path):
    from tests.test_live import Live

    live = Live(tmp_path / "m.mcap", "flightgear", 1.5)
    try:
        f, w, att = CASES["level"]
        for k in range(60):
            live.send(fg_line(k / 100, f, w, att))
            if k % 6 == 0:
                live.send(xplane_data(f, w, att))
            time.sleep(0.01)
    finally:
        code, stdout, err = live.finish()
    assert code == 0, err
    assert "input: 70 packets, 60 accepted, 10 malformed (dropped)" in stdout, stdout
    assert (
        "the first malformed packet: 1 values, the protocol washout-sim-flightgear.xml sends 10"
        in stdout
    )
