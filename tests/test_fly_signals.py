"""``fly`` stopped from outside, with its motion side in a forked process (the default on two
cores) and in one process: Ctrl-C and SIGTERM leave a complete recording that says so;
SIGKILL leaves the ``.partial`` file for ``recover`` and no process behind.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT
from washout_sim.flight.scenario import find_scenario
from washout_sim.record import partial_path_for, read_recording, recover

pytestmark = pytest.mark.slow


def _long_scenario(tmp_path: Path) -> Path:
    """turbulence-cruise for 20 minutes: several seconds of work, to be stopped midway."""
    text = find_scenario("turbulence-cruise").read_text("utf-8")
    text, n = re.subn(r"(?m)^duration_s\s*=.*$", "duration_s = 1200.0", text)
    assert n == 1
    path = tmp_path / "long-cruise.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _fly_and_signal(tmp_path: Path, sig: int, fork: str) -> tuple[Path, int, str]:
    out = tmp_path / "stopped.mcap"
    env = dict(os.environ, WASHOUT_SIM_FORK=fork)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "washout_sim", "fly", str(_long_scenario(tmp_path)),
         "-o", str(out), "--rerun", "off", "-q"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120.0
        while not partial_path_for(out).exists():  # recording has started
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(1.0)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return out, proc.returncode, err


def _processes_writing(path: Path) -> list[int]:
    """Pids of live processes whose command line names ``path``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
            state = (d / "stat").read_text().split()[2]
        except OSError:
            continue
        if str(path).encode() in cmd and state != "Z":
            out.append(int(d.name))
    return out


@pytest.mark.parametrize("fork", ["1", "0"], ids=["two-processes", "one-process"])
@pytest.mark.parametrize(("sig", "codes"), [(signal.SIGINT, (130, -2)), (signal.SIGTERM, (143,))])
def test_a_stopped_fly_leaves_a_complete_recording(tmp_path: Path, sig, codes, fork):
    out, rc, err = _fly_and_signal(tmp_path, sig, fork)
    assert rc in codes, err
    assert out.exists() and not partial_path_for(out).exists()
    rec = read_recording(out)
    kinds = [e["kind"] for e in rec.events]
    assert kinds[-1] == "run.interrupted"
    t = rec.log_time_ns["/aircraft/cues"]
    assert t.size >= 60  # at least a block (the first may wait for the kernels to compile)
    # every signal topic has the same steps: no block half written
    for topic in ("/washout/command", "/platform/actuators", "/platform/pose", "/platform/cues"):
        assert (rec.log_time_ns[topic] == t).all(), topic


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_fly_leaves_a_partial_file_and_no_process(tmp_path: Path):
    out, rc, _ = _fly_and_signal(tmp_path, signal.SIGKILL, "1")
    assert rc == -signal.SIGKILL
    assert partial_path_for(out).exists() and not out.exists()
    deadline = time.monotonic() + 10.0
    while _processes_writing(out) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_writing(out) == []  # the motion process died with the flight
    fixed = tmp_path / "recovered.mcap"
    recover(partial_path_for(out), fixed)
    assert read_recording(fixed).log_time_ns["/aircraft/cues"].size > 0
