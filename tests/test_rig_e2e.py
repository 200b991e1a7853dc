"""Rig outputs end to end through the CLI: ``fly --realtime --send`` to a stand-in MOOG
that answers its feedback, FlyPT strings over a serial port (a pseudo-terminal pair), and
``listen --format`` decoding rig packets built here by hand. Every decoder here is written
from the public descriptions (REFERENCE.md, "Rig and simulator wire formats")."""

from __future__ import annotations

import os
import re
import select
import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, heard_until_quiet, run_cli
from washout_sim.platform import load_platform
from washout_sim.record.reader import read_run

DURATION_S, RATE_HZ = 1.0, 120
GEOM = load_platform("default")
DOF_MODE, ENGAGE, NEW_POSITION, PARK, DISABLE = 170, 180, 130, 210, 220


@pytest.fixture
def short_scenario(tmp_path) -> Path:
    src = (ROOT / "aircraft_scenarios" / "level-to-climb.toml").read_text()
    text = re.sub(r"(?m)^duration_s = .*$", f"duration_s = {DURATION_S}", src)
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def _fly(scenario: Path, out: Path, *extra: str):
    return run_cli("fly", str(scenario), "--realtime", "-o", str(out), "--rerun", "off", "-q",
                   *extra, timeout=300)  # fmt: skip


class MoogStandIn(threading.Thread):
    """A rig on 127.0.0.1 that answers each command packet with its machine state (first
    word, low four bits: 1 idle, 3 engaged): engaged from ENGAGE on, idle from PARK on."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.url = f"udp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.packets: list[bytes] = []
        self.state = 1
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            r, _, _ = select.select([self.sock], [], [], 0.1)
            if not r:
                continue
            data, addr = self.sock.recvfrom(2048)
            self.packets.append(data)
            word = int.from_bytes(data[:4], "big")
            if word == ENGAGE:
                self.state = 3
            elif word in (PARK, DISABLE):
                self.state = 1
            self.sock.sendto(self.state.to_bytes(4, "big") + bytes(36), addr)
            if word == DISABLE:
                return


def test_fly_drives_a_moog_through_its_sequence_at_60_hz(short_scenario, tmp_path):
    rig = MoogStandIn()
    rig.start()
    try:
        res = _fly(short_scenario, tmp_path / "m.mcap", "--send", rig.url, "--send-format",
                   "moog")  # fmt: skip
    finally:
        rig.stop.set()
        rig.join(10)
        rig.sock.close()
    assert res.returncode == 0, res.stderr
    assert re.search(r"moog: \d+ feedback packets \(0 malformed\), last state idle", res.stdout)
    assert all(len(p) == 32 for p in rig.packets)
    words = [int.from_bytes(p[:4], "big") for p in rig.packets]
    # DOF mode once, engage until the rig said so, positions, park until idle, disable once
    assert words[0] == DOF_MODE and words[1] == ENGAGE
    k_new = words.index(NEW_POSITION)
    assert set(words[1:k_new]) == {ENGAGE}
    k_park = words.index(PARK)
    assert set(words[k_new:k_park]) == {NEW_POSITION}
    assert set(words[k_park:-1]) == {PARK} and words[-1] == DISABLE
    rec = read_run(tmp_path / "m.mcap", ("/platform/pose",))
    pos = rec.signals["/platform/pose"]["limited_position"]
    att = rec.signals["/platform/pose"]["limited_attitude"]
    n = pos.shape[0]
    # 120 Hz loop, 60 Hz rig: every other step; the first packets are mode and engage
    assert k_park == (n + 1) // 2  # the loop's packets, then the closing ones
    h = GEOM.neutral_height_m
    steps = range(2 * k_new, n, 2)
    want = np.float32([[att[k, 0], att[k, 1], pos[k, 2] + h, pos[k, 0], att[k, 2], pos[k, 1]]
                       for k in steps])  # fmt: skip
    got = np.float32([struct.unpack(">6f", p[4:28]) for p in rig.packets[k_new:k_park]])
    np.testing.assert_array_equal(got, want)  # roll, pitch, heave, surge, yaw, lateral
    assert all(p[28:32] == bytes(4) for p in rig.packets)


def test_fly_sends_a_16_bit_flypt_string_over_a_serial_port(short_scenario, tmp_path):
    pytest.importorskip("serial")
    master, slave = os.openpty()
    name = os.ttyname(slave)
    got = bytearray()
    done = threading.Event()

    def read() -> None:
        while not done.is_set():
            r, _, _ = select.select([master], [], [], 0.1)
            if r:
                try:
                    got.extend(os.read(master, 65536))
                except OSError:
                    return

    t = threading.Thread(target=read, daemon=True)
    t.start()
    try:
        res = _fly(short_scenario, tmp_path / "s.mcap", "--send",
                   f"serial://{name}?baud=115200", "--send-format", "flypt")  # fmt: skip
        time.sleep(0.3)
    finally:
        done.set()
        t.join(5)
        os.close(master)
        os.close(slave)
    assert res.returncode == 0, res.stderr
    L = read_run(tmp_path / "s.mcap", ("/platform/actuators",)).signals["/platform/actuators"][
        "commanded_length"]  # fmt: skip
    # <255><255> then six 16-bit big-endian positions over the guarded stroke
    assert len(got) == 14 * L.shape[0]
    pk = np.frombuffer(bytes(got), dtype=np.uint8).reshape(-1, 14)
    assert (pk[:, :2] == 255).all()
    counts = pk[:, 2::2].astype(int) * 256 + pk[:, 3::2]
    lo, hi = GEOM.min_length_m + GEOM.guard_margin_m, GEOM.max_length_m - GEOM.guard_margin_m
    np.testing.assert_array_equal(counts, np.round((L - lo) / (hi - lo) * 65535).astype(int))
    assert f"sent: {L.shape[0]} commands (0 refused" in res.stdout


def test_a_serial_line_too_slow_for_the_packets_is_refused_before_any_motion(
    short_scenario, tmp_path
):
    pytest.importorskip("serial")
    master, slave = os.openpty()
    try:
        res = _fly(short_scenario, tmp_path / "s.mcap", "--send",
                   f"serial://{os.ttyname(slave)}?baud=9600", "--send-format", "flypt")  # fmt: skip
    finally:
        os.close(master)
        os.close(slave)
    assert res.returncode == 2
    assert res.stderr.strip().endswith(
        "--send: 14-byte packets at 120 Hz need 16800 baud (8N1), more than the line's 9600 "
        "(raise baud=, or lower the rate with --send-format flypt:rate=HZ)"
    ), res.stderr
    assert not (tmp_path / "s.mcap").exists()


@pytest.mark.parametrize(
    ("url", "why"),
    [
        ("serial:///dev/nonexistent-tty?baud=115200", "/dev/nonexistent-tty: cannot open"),
        ("serial:///dev/ttyX?baud=fast", "baud must be one whole number"),
        ("serial:///dev/ttyX?parity=E", "unknown option 'parity'"),
        ("serial://host/dev/ttyX", "expected serial:///DEVICE[?baud=N]"),
    ],
)
def test_bad_serial_addresses_are_one_line(short_scenario, tmp_path, url, why):
    pytest.importorskip("serial")
    res = _fly(short_scenario, tmp_path / "s.mcap", "--send", url, "--send-format", "flypt")
    assert res.returncode == 2 and why in res.stderr and len(res.stderr.splitlines()) == 1
    assert "Traceback" not in res.stderr


def test_listen_decodes_flypt_and_moog_packets(tmp_path):
    import csv
    import subprocess
    import sys

    def listen(fmt: str, packets: list[bytes]) -> list[dict]:
        out = tmp_path / f"{fmt.split(':')[0]}.csv"
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        p = subprocess.Popen(
            [sys.executable, "-m", "washout_sim", "listen", "udp://127.0.0.1:0", "--format", fmt,
             "-o", str(out), "--count", str(len(packets) - 1), "-q"],
            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env, cwd=ROOT,
        )  # fmt: skip
        try:
            port = int(re.search(r":(\d+)$", p.stderr.readline().strip()).group(1))
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                for data in packets:
                    s.sendto(data, ("127.0.0.1", port))
            _, err = p.communicate(timeout=30)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        assert p.returncode == 0, err
        assert "1 malformed packet dropped" in err
        return list(csv.DictReader(out.open()))

    # FlyPT, 12 bits little-endian: <255><255> then six two-byte values, low byte first
    vals = [[0, 4095, 2048, 1, 100, 4000], [7, 8, 9, 10, 11, 12]]
    pk = [b"\xff\xff" + b"".join(v.to_bytes(2, "little") for v in row) for row in vals]
    rows = listen("flypt:bits=12,order=little", [pk[0], b"\xfe\xff" + pk[0][2:], pk[1]])
    assert [[int(r[f"token{i}_axis{i}"]) for i in range(1, 7)] for r in rows] == vals
    # MOOG: word, six float32, spare, big-endian
    m = [struct.pack(">I6fI", 130, 0.1, -0.2, 0.03, 0.04, 0.05, -0.06, 0),
         struct.pack(">I6fI", 999, *[0.0] * 6, 0),  # no command word of the rig's
         struct.pack(">I6fI", 210, *[0.0] * 6, 0)]  # fmt: skip
    rows = listen("moog", m)
    assert [r["command"] for r in rows] == ["NEW_POSITION", "PARK"]
    np.testing.assert_array_equal([float(rows[0][f"v{i}"]) for i in range(1, 7)],
                                  np.float32([0.1, -0.2, 0.03, 0.04, 0.05, -0.06]))  # fmt: skip


def test_live_stopped_normally_parks_without_the_fault_bit(tmp_path):
    from tests.test_live import Live, send_for

    rig = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rig.bind(("127.0.0.1", 0))
    rig.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    heard = []
    try:
        live = Live(tmp_path / "l.mcap", "csv", 1.0, "--send",
                    f"udp://127.0.0.1:{rig.getsockname()[1]}")  # fmt: skip
        try:
            send_for(live, 0.0, 2.0)  # the input goes on past --duration: a normal stop
        finally:
            code, _, err = live.finish()
        assert code == 0, err
        heard += heard_until_quiet(rig)
    finally:
        rig.close()
    flags = [struct.unpack_from("<H", h, 6)[0] for h in heard]  # README: offset 6, uint16
    assert flags[-1] == 1  # parked at the end: not limited, no fault
    assert not any(f & 4 for f in flags)
