"""Rig profiles: ``live --rig RIG.toml`` is the whole command. The shipped examples load
and build their outputs; one runs end to end (FlightGear lines in, the FlyPT string out
over a pseudo-terminal); a bad profile is one line naming file, line and key."""

from __future__ import annotations

import os
import re
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli
from washout_sim.platform import load_platform
from washout_sim.realtime.outputs import FORMATS
from washout_sim.realtime.rig.profile import load_rig_profile
from washout_sim.realtime.rig.spec import parse_format_spec
from washout_sim.record.reader import read_run

RIGS = ROOT / "aircraft_scenarios" / "rigs"
GEOM = load_platform("default")


@pytest.mark.parametrize("name", ["moog-6dof2000e", "hobby-serial"])
def test_the_shipped_profiles_load_and_build_their_formats(name):
    rig = load_rig_profile(RIGS / f"{name}.toml")
    spec = parse_format_spec(rig.send["fmt"], FORMATS)
    enc = FORMATS[spec.name](spec, rig.send["template"], rig.send["scale_range"], GEOM, 60.0)
    assert enc.max_bytes == {"moog-6dof2000e": 32, "hobby-serial": 14}[name]
    assert rig.rate_hz == 120.0 and rig.platform == "default"


def _profile(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "rig.toml"
    p.write_text(text)
    return p


def test_live_rig_runs_the_hobby_profile_end_to_end(tmp_path):
    pytest.importorskip("serial")
    from tests.test_sim_inputs import CASES, fg_line

    master, slave = os.openpty()
    text = (RIGS / "hobby-serial.toml").read_text()
    text = text.replace("serial:///dev/ttyUSB0", f"serial://{os.ttyname(slave)}")
    text = text.replace("udp://127.0.0.1:5139", "udp://127.0.0.1:0")
    rig = _profile(tmp_path, text)
    got = bytearray()
    done = threading.Event()

    def read() -> None:
        while not done.is_set():
            if select.select([master], [], [], 0.1)[0]:
                try:
                    got.extend(os.read(master, 65536))
                except OSError:
                    return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    out = tmp_path / "live.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-m", "washout_sim", "live", "--rig", str(rig), "--duration", "1.5",
         "-o", str(out), "--rerun", "off", "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT,
    )  # fmt: skip
    try:
        first = proc.stderr.readline()
        line = first
        while "listening" not in line:
            line = proc.stderr.readline()
            assert line, proc.communicate(timeout=30)
        port = int(re.search(r"\(port (\d+)\)", line).group(1))
        f, w, att = CASES["pitch-up"]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            t0 = time.monotonic()
            for k in range(200):
                while time.monotonic() < t0 + k / 100:
                    time.sleep(0.001)
                s.sendto(fg_line(k / 100, f, w, att), ("127.0.0.1", port))
        stdout, err = proc.communicate(timeout=120)
        time.sleep(0.3)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        done.set()
        reader.join(5)
        os.close(master)
        os.close(slave)
    assert proc.returncode == 0, err
    assert first.startswith("rig: hobby-serial (")
    L = read_run(out, ("/platform/actuators",)).signals["/platform/actuators"]["commanded_length"]
    assert len(got) == 14 * L.shape[0]  # every step: <255><255> and six 16-bit positions
    pk = np.frombuffer(bytes(got), dtype=np.uint8).reshape(-1, 14)
    lo, hi = GEOM.min_length_m + GEOM.guard_margin_m, GEOM.max_length_m - GEOM.guard_margin_m
    counts = pk[:, 2::2].astype(int) * 256 + pk[:, 3::2]
    np.testing.assert_array_equal(counts, np.round((L - lo) / (hi - lo) * 65535).astype(int))


BASE = """name = "t"
[input]
format = "csv"
listen = "udp://127.0.0.1:0"
[output]
format = "flypt"
address = "udp://127.0.0.1:9"
"""


@pytest.mark.parametrize(
    ("text", "extra", "why"),
    [
        (BASE + "bitz = 16\n", [], r"rig.toml:8: output.bitz: unknown key"),
        (BASE + "bits = 30\n", [], r"rig.toml:5: output: --send-format: flypt: bits: must be "
                                   r"within 8..24, got 30"),
        (BASE.replace('format = "csv"', 'format = "msfs"'), [],
         r"rig.toml:3: input.format: must be one of jsbsim, csv, xplane, flightgear"),
        ('name = "t"\n', [], r"rig.toml: input: required table is missing"),
        (BASE, ["--listen", "udp://127.0.0.1:0"],
         r"--listen: is given by the rig profile .*rig.toml: leave it out"),
        (BASE, ["--send-format", "moog"], r"--send-format: is given by the rig profile"),
    ],
)  # fmt: skip
def test_a_bad_profile_is_one_line_naming_file_line_and_key(tmp_path, text, extra, why):
    rig = _profile(tmp_path, text)
    res = run_cli("live", "--rig", str(rig), "--duration", "1", "-o", str(tmp_path / "x.mcap"),
                  *extra, timeout=60)  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if not ln.startswith("rig: ")]
    assert len(lines) == 1 and re.search(why, lines[0]), res.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_live_without_rig_needs_listen_and_input(tmp_path):
    res = run_cli("live", "--input", "csv", "-o", str(tmp_path / "x.mcap"), timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().endswith("--listen: is required (or give a rig profile, --rig "
                                       "RIG.toml)")  # fmt: skip
