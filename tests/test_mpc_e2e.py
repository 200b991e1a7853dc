"""The MPC through the CLI: ``fly --washout mpc`` on a real flight, and its replay.

The algorithm is stepped in Python by the loop (it has no compiled kernel) with the
compiled platform stage behind it: its fields are recorded, the limits hold, the same
flight gives the same recording, and ``replay --washout mpc`` of the recording
reproduces every motion topic message for message; ``replay --preview`` lets the MPC know
the recorded cues ahead: another plan, as deterministic, inside the same limits.
"""

from __future__ import annotations

from pathlib import Path

from tests.conftest import run_cli
from tests.test_cueing_interface import _assert_within_limits
from tests.test_replay import MOTION_TOPICS, _messages
from washout_sim.platform import load_platform
from washout_sim.record import read_recording


def test_fly_and_replay_with_the_mpc(tmp_path: Path):
    a, b, r = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "replay.mcap"
    for out in (a, b):
        res = run_cli("fly", "pull-up", "--washout", "mpc", "-o", str(out), "--rerun", "off", "-q")
        assert res.returncode == 0, res.stderr
    res = run_cli("replay", str(a), "--washout", "mpc", "-o", str(r), "--rerun", "off", "-q")
    assert res.returncode == 0, res.stderr
    rec = read_recording(a)
    cmd = rec.signals["/washout/command"]
    assert {"position", "attitude", "tilt", "solver_iterations", "solver_failed"} <= set(cmd)
    assert (cmd["solver_failed"] == 0.0).all() and cmd["solver_iterations"].max() > 0
    assert rec.metadata["run"]["washout.algorithm"] == '"mpc"'
    _assert_within_limits(rec, load_platform("default"))
    fa, fb, rr = _messages(a), _messages(b), _messages(r)
    assert fa == fb  # deterministic: the same flight, the same recording
    for topic in MOTION_TOPICS:
        assert rr[topic] == fa[topic], topic
    assert rec.metadata["run"]["preview"] == "false"

    # the known future: recorded as such, deterministic, another plan within the limits
    p1, p2 = tmp_path / "p1.mcap", tmp_path / "p2.mcap"
    for out in (p1, p2):
        res = run_cli("replay", str(a), "--washout", "mpc", "--preview", "-o", str(out),
                      "--rerun", "off", "-q")  # fmt: skip
        assert res.returncode == 0, res.stderr
    rp = read_recording(p1)
    assert rp.metadata["run"]["preview"] == "true"
    _assert_within_limits(rp, load_platform("default"))
    m1, m2 = _messages(p1), _messages(p2)
    assert m1 == m2
    assert m1["/washout/command"] != fa["/washout/command"]
    assert m1["/aircraft/cues"] == rr["/aircraft/cues"]


def test_preview_needs_an_algorithm_that_can_use_it(tmp_path: Path):
    src = tmp_path / "cues.csv"
    src.write_text("t,f_x,f_y,f_z,p,q,r\n" + "".join(
        f"{k / 100},0,0,-9.80665,0,0,0\n" for k in range(200)))  # fmt: skip
    out = tmp_path / "out.mcap"
    res = run_cli("replay", str(src), "--washout", "paper", "--preview", "-o", str(out), "-q")
    assert res.returncode == 2
    assert "--preview" in res.stderr and "mpc" in res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [src]
