"""``fly --realtime`` end to end: paced steps, none skipped, each step's command sent to
``washout-sim listen`` and arriving in order with the recorded lengths."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli
from washout_sim.platform import load_platform
from washout_sim.record.reader import read_run

DURATION_S, RATE_HZ = 1.0, 120


@pytest.fixture
def short_scenario(tmp_path) -> Path:
    src = (ROOT / "aircraft_scenarios" / "level-to-climb.toml").read_text()
    text = re.sub(r"(?m)^duration_s = .*$", f"duration_s = {DURATION_S}", src)
    assert f"rate_hz = {RATE_HZ}" in text
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


class Listener:
    """``washout-sim listen`` on a free port of 127.0.0.1, in a child process."""

    def __init__(self, out: Path, fmt: str) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "washout_sim", "listen", "udp://127.0.0.1:0", "--format",
             fmt, "-o", str(out), "--idle-timeout", "2", "-q"],
            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env, cwd=ROOT,
        )  # fmt: skip
        line = self.proc.stderr.readline()
        m = re.search(r":(\d+)$", line.strip())
        assert m, line
        self.url = f"udp://127.0.0.1:{m.group(1)}"

    def finish(self, timeout: float = 60.0) -> str:
        try:
            _, err = self.proc.communicate(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        assert self.proc.returncode == 0, err
        return err


def _fly(scenario: Path, out: Path, *extra: str):
    return run_cli("fly", str(scenario), "--realtime", "-o", str(out), "--rerun", "off", "-q",
                   *extra, timeout=300)  # fmt: skip


def test_realtime_fly_paces_every_step_and_sends_binary_commands(short_scenario, tmp_path):
    n = round(DURATION_S * RATE_HZ)
    heard = tmp_path / "heard.csv"
    lis = Listener(heard, "binary")
    try:
        res = _fly(short_scenario, tmp_path / "rt.mcap", "--send", lis.url)
    finally:
        lis.finish()
    assert res.returncode == 0, res.stderr
    m = re.search(r"pacing: (\d+) steps, lateness p50 [\d.]+ ms, p99 [\d.]+ ms, max [\d.]+ ms; "
                  r"(\d+) overruns", res.stdout)  # fmt: skip
    assert m, res.stdout
    # the flight's steps = duration * rate, none skipped; then the steps parking the rig
    assert res.stdout.startswith(f"{n} steps in ")
    p = int(re.search(r"the last (\d+) parking the rig", res.stdout).group(1))
    assert 0 < p < 60 * RATE_HZ
    assert int(m.group(1)) == n + p
    assert f"sent: {n + p} commands (0 refused" in res.stdout
    rec = read_run(tmp_path / "rt.mcap", ("/platform/actuators", "/platform/pose"))
    L = rec.signals["/platform/actuators"]["commanded_length"]
    assert L.shape == (n + p, 6)
    rows = list(csv.DictReader(heard.open()))
    assert [int(r["seq"]) for r in rows] == list(range(n + p))  # every step, in order
    got = np.array([[float(r[f"l{i}"]) for i in range(1, 7)] for r in rows])
    np.testing.assert_array_equal(got, L)  # float64 on the wire: exactly the recorded ones
    t = np.array([float(r["t"]) for r in rows])
    np.testing.assert_allclose(t, rec.log_time_ns["/platform/actuators"] / 1e9, atol=1e-9)
    flags = [int(r["flags"]) for r in rows]
    assert flags[:n] == [0] * n  # a calm flight: not parked, not limited, no fault
    assert flags[-1] & 1  # then parked: the rig is left at neutral, at rest
    # a normal end: parked, not limited (nothing to limit while parked), no fault
    assert set(flags[n:]) <= {0, 1} and flags[-1] == 1
    g = load_platform("default")
    # the rig starts where it is, at neutral, and the motion fades in
    np.testing.assert_allclose(got[0], g.neutral_lengths_m, atol=1e-9)
    np.testing.assert_allclose(got[-2:], np.tile(g.neutral_lengths_m, (2, 1)), atol=1e-9)


def test_realtime_fly_sends_the_text_template_scaled(short_scenario, tmp_path):
    n = round(DURATION_S * RATE_HZ)
    heard = tmp_path / "heard.csv"
    lis = Listener(heard, "text")
    tpl = "S{seq};{l1:.3f};{l2:.3f};{l3:.3f};{l4:.3f};{l5:.3f};{l6:.3f}\\n"
    try:
        res = _fly(short_scenario, tmp_path / "rt.mcap", "--send", lis.url, "--send-format",
                   "text", "--template", tpl, "--scale-range", "0", "4095")  # fmt: skip
    finally:
        lis.finish()
    assert res.returncode == 0, res.stderr
    L = read_run(tmp_path / "rt.mcap", ("/platform/actuators",)).signals[
        "/platform/actuators"]["commanded_length"]  # fmt: skip
    g = load_platform("default")
    want = (L - g.min_length_m) / (g.max_length_m - g.min_length_m) * 4095.0
    rows = list(csv.DictReader(heard.open()))
    assert len(rows) == L.shape[0] > n  # the flight, then parking the rig
    for k, r in enumerate(rows):
        head, *vals = r["text"].split(";")
        assert head == f"S{k}"
        np.testing.assert_allclose([float(v) for v in vals], want[k], atol=5e-4)


def test_send_needs_realtime_and_a_udp_address(short_scenario, tmp_path):
    res = run_cli("fly", str(short_scenario), "--send", "udp://127.0.0.1:9", "-o",
                  str(tmp_path / "x.mcap"))  # fmt: skip
    assert res.returncode == 2 and res.stderr.strip().endswith("--send: needs --realtime")
    assert "Traceback" not in res.stderr
    res = run_cli("fly", str(short_scenario), "--realtime", "--send", "tcp://h:1", "-o",
                  str(tmp_path / "x.mcap"))  # fmt: skip
    assert res.returncode == 2 and "--send" in res.stderr and len(res.stderr.splitlines()) == 1
    res = run_cli("fly", str(short_scenario), "--realtime", "--template", "x", "-o",
                  str(tmp_path / "x.mcap"))  # fmt: skip
    assert res.returncode == 2 and "--template: needs --send" in res.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_realtime_fly_without_a_rig_runs_exactly_the_flights_steps(short_scenario, tmp_path):
    n = round(DURATION_S * RATE_HZ)
    res = _fly(short_scenario, tmp_path / "rt.mcap")
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith(f"{n} steps in ")
    assert re.search(rf"pacing: {n} steps, lateness p50 [\d.]+ ms, p99 [\d.]+ ms, max [\d.]+ ms; "
                     r"\d+ overruns", res.stdout), res.stdout  # fmt: skip
    assert "sent:" not in res.stdout
    rec = read_run(tmp_path / "rt.mcap", ("/aircraft/cues", "/platform/actuators"))
    t = rec.log_time_ns["/platform/actuators"]
    np.testing.assert_array_equal(t, np.round(np.arange(n) * 1e9 / RATE_HZ).astype(np.int64))
    # paced step by step, the same recording as the blocks of an unpaced fly
    res = run_cli("fly", str(short_scenario), "-o", str(tmp_path / "fast.mcap"), "--rerun",
                  "off", "-q", timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    topics = ("/aircraft/cues", "/washout/command", "/platform/actuators", "/platform/pose")
    fast = read_run(tmp_path / "fast.mcap", topics)
    paced = read_run(tmp_path / "rt.mcap", topics)
    for topic in topics:
        for field, v in fast.signals[topic].items():
            np.testing.assert_array_equal(paced.signals[topic][field], v, err_msg=field)
    assert paced.events == fast.events
