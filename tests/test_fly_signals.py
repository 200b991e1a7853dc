"""``fly`` stopped from outside, with its motion side in a forked process (the default on two
cores) and in one process: Ctrl-C and SIGTERM, to the command, to its whole process group or
to the motion process alone, leave a complete recording that says so, and a line on stderr
says up to when; SIGKILL leaves the ``.partial`` file for ``recover`` and no process behind;
a killed motion process is recovered into the final name by ``fly`` itself.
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


def _with_duration(tmp_path: Path, scenario: str, duration_s: float, name: str) -> Path:
    """A copy of a bundled scenario that flies for ``duration_s``, as ``tmp_path/name.toml``."""
    text = find_scenario(scenario).read_text("utf-8")
    text, n = re.subn(r"(?m)^duration_s\s*=.*$", f"duration_s = {duration_s!r}", text)
    assert n == 1
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _long_scenario(tmp_path: Path) -> Path:
    """turbulence-cruise for 20 minutes: several seconds of work, to be stopped midway."""
    return _with_duration(tmp_path, "turbulence-cruise", 1200.0, "long-cruise")


def _children(pid: int) -> list[int]:
    """Live descendants of ``pid`` (from /proc)."""
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if fields[0] != "Z":
            kids.setdefault(int(fields[1]), []).append(int(d.name))
    out, todo = [], list(kids.get(pid, []))
    while todo:
        c = todo.pop()
        out.append(c)
        todo += kids.get(c, [])
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _fly_and_signal(
    tmp_path: Path, sig: int, fork: str, target: str = "fly", rerun: str = "off"
) -> tuple[Path, int, str]:
    """Fly a long scenario, send ``sig`` to ``target`` once recording, return (out, rc, err).

    ``target``: ``fly`` (the command), ``group`` (its whole process group, as systemd, CI
    runners and ``timeout`` do) or ``motion`` (the forked motion process alone).
    """
    out = tmp_path / "stopped.mcap"
    env = dict(os.environ, WASHOUT_SIM_FORK=fork)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "washout_sim", "fly", str(_long_scenario(tmp_path)),
         "-o", str(out), "--rerun", rerun, "-q"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120.0
        while not partial_path_for(out).exists():  # recording has started
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(1.0)
        if target == "group":
            os.killpg(proc.pid, sig)
        elif target == "motion":
            (child,) = _children(proc.pid)
            os.kill(child, sig)
        else:
            proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return out, proc.returncode, err


def _assert_complete(out: Path) -> None:
    """A finished recording of a stopped run: every signal topic at the same steps."""
    assert out.exists() and not partial_path_for(out).exists()
    rec = read_recording(out)
    kinds = [e["kind"] for e in rec.events]
    assert kinds[-1] == "run.interrupted"
    t = rec.log_time_ns["/aircraft/cues"]
    assert t.size >= 60  # at least a block (the first may wait for the kernels to compile)
    # every signal topic has the same steps: no block half written
    for topic in ("/washout/command", "/platform/actuators", "/platform/pose", "/platform/cues"):
        assert (rec.log_time_ns[topic] == t).all(), topic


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
@pytest.mark.parametrize(
    ("sig", "codes"),
    [(signal.SIGINT, (130, -2)), (signal.SIGTERM, (143,)), (signal.SIGHUP, (129,))],
)
def test_a_stopped_fly_leaves_a_complete_recording(tmp_path: Path, sig, codes, fork):
    out, rc, err = _fly_and_signal(tmp_path, sig, fork)
    assert rc in codes, err
    _assert_complete(out)
    # it says how far the run got and where the recording is
    m = re.search(
        r"at t = ([0-9.]+) s \(simulated\): the recording up to there is kept in (.+)", err
    )
    assert m, err
    assert Path(m.group(2).strip()) == out
    t_end = read_recording(out).log_time_ns["/aircraft/cues"][-1] / 1e9
    assert abs(float(m.group(1)) - t_end) < 0.05
    assert "Traceback" not in err


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize(
    ("sig", "fork", "target"),
    [
        (signal.SIGTERM, "1", "group"),
        (signal.SIGTERM, "0", "group"),
        (signal.SIGTERM, "1", "motion"),
        # SIGHUP: what a shell sends its jobs' process groups when the terminal closes
        (signal.SIGHUP, "1", "group"),
        (signal.SIGHUP, "1", "motion"),
    ],
    ids=[
        "TERM-group-two-processes",
        "TERM-group-one-process",
        "TERM-motion-process-alone",
        "HUP-group-two-processes",
        "HUP-motion-process-alone",
    ],
)
def test_sigterm_or_sighup_to_the_group_or_the_motion_process_finishes_the_recording(
    tmp_path: Path, sig, fork, target
):
    # The motion process passes a SIGTERM or SIGHUP on to fly, which stops as on Ctrl-C.
    out, rc, err = _fly_and_signal(tmp_path, sig, fork, target)
    assert rc == 128 + sig, err
    _assert_complete(out)
    assert "stopped by a signal" in err and "kept in" in err
    assert "Traceback" not in err
    assert _processes_writing(out) == []


_STOP_IN_SETUP = """
import os, signal, sys, time
from washout_sim.flight import runner
from washout_sim.cli import main
def stopped(self, *args):  # SIGTERM while the flight is still being set up
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(30)
runner.Flight.__init__ = stopped
sys.exit(main(["fly", "level-to-climb", "-o", sys.argv[1], "--rerun", "off", "-q"]))
"""


def test_a_stop_while_the_flight_is_set_up_leaves_nothing_behind(tmp_path: Path):
    """The motion process is forked before the flight's set-up: a SIGTERM then ends the
    command at once (143), drops the motion process's files and leaves no process."""
    out = tmp_path / "f.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("WASHOUT_SIM_FORK", None)
    proc = subprocess.Popen(
        [sys.executable, "-c", _STOP_IN_SETUP, str(out)], cwd=ROOT, env=env,
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert not out.exists() and not partial_path_for(out).exists(), list(tmp_path.iterdir())
    assert _children(proc.pid) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_motion_process_is_recovered_into_the_final_name(tmp_path: Path):
    out, rc, err = _fly_and_signal(tmp_path, signal.SIGKILL, "1", "motion")
    assert rc == 1, err
    assert out.exists() and not partial_path_for(out).exists()
    assert "the motion process was killed by SIGKILL: recovered" in err, err
    assert str(out) in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    rec = read_recording(out)
    assert rec.log_time_ns["/aircraft/cues"].size >= 60
    assert _processes_writing(out) == []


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


def _short_scenario(tmp_path: Path) -> Path:
    """level-to-climb for 3 s: reaches the end, where ``--rerun serve`` keeps serving."""
    return _with_duration(tmp_path, "level-to-climb", 3.0, "short-climb")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize(
    ("when", "sig", "codes"),
    [
        ("serving", signal.SIGTERM, (143,)),
        ("serving", signal.SIGINT, (0,)),
        ("flying", signal.SIGTERM, (143,)),
        ("flying", signal.SIGKILL, (-signal.SIGKILL,)),
    ],
    ids=["sigterm-while-serving", "ctrl-c-while-serving", "sigterm-in-flight", "sigkill-in-flight"],
)
def test_no_rerun_server_outlives_fly_serve(tmp_path: Path, when, sig, codes):
    """The web viewer (a ``rerun`` child on 127.0.0.1) ends with ``fly``, whatever ends it."""
    out = tmp_path / "served.mcap"
    scenario = _short_scenario(tmp_path) if when == "serving" else _long_scenario(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "washout_sim", "fly", str(scenario), "-o", str(out),
         "--rerun", "serve", "-q"],
        cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    lines: list[str] = []
    try:
        want = "web viewer still at" if when == "serving" else "live view:"
        for line in proc.stderr:
            lines.append(line)
            if want in line:
                break
        assert want in "".join(lines), "".join(lines)
        if when == "flying":
            deadline = time.monotonic() + 60.0
            while not partial_path_for(out).exists():
                assert time.monotonic() < deadline
                time.sleep(0.05)
            time.sleep(1.0)
        children = _children(proc.pid)
        assert children, "the web viewer runs as a child process"
        proc.send_signal(sig)
        rc = proc.wait(timeout=60)
        err = "".join(lines) + proc.stderr.read()
        deadline = time.monotonic() + 10.0
        while any(_alive(c) for c in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert [c for c in children if _alive(c)] == [], err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert rc in codes, err
    assert "Traceback" not in err
    if sig != signal.SIGKILL:
        assert out.exists() and read_recording(out).log_time_ns["/aircraft/cues"].size > 0
