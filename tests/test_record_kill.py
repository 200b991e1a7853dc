"""A recording survives the ways a run ends: SIGKILL (recoverable), SIGINT and SIGTERM (clean).

Each test runs a writer in a subprocess at the 120 Hz loop rate (ARCHITECTURE sec. 1), sleeping
a little per step so the signal lands mid-run, and reads the result with the plain mcap reader.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.reader import make_reader

import washout_sim
from washout_sim.record import partial_path_for, read_recording, recover

DT_NS = 8_333_333
N_SIGNALS = 6
MSGS_PER_STEP = N_SIGNALS + 3  # + pose, tf, legs

CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from washout_sim.infra.process_signals import install_signal_handlers
    from washout_sim.record import McapRecorder

    final, sleep_s = sys.argv[1], float(sys.argv[2])
    rng = np.random.default_rng(0)
    base, top = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    with install_signal_handlers(), McapRecorder(final, metadata={"run": {"k": "v"}}) as rec:
        chans = [rec.add_signal(f"/s{i}", [("a", 3), ("b", 3), ("c", 1)]) for i in range(6)]
        pose = ([[0.0, 0.0, -1.0]], [[0.0, 0.0, 0.0, 1.0]], base, top[None], np.zeros((1, 6)))
        k = 0
        while True:
            t = [k * 8_333_333]
            rec.write_steps(t, [(ch, rng.normal(size=(1, 7))) for ch in chans], pose)
            print(k, flush=True)
            k += 1
            time.sleep(sleep_s)
    """
)


def _run_until(tmp_path: Path, steps: int, sig: int) -> tuple[Path, int, int]:
    """Start the writer, signal it after ``steps`` steps; return (final, last step seen, rc)."""
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    final = tmp_path / "run.mcap"
    root = str(Path(washout_sim.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, str(script), str(final), "0.002"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    last = -1
    try:
        for line in proc.stdout:
            last = int(line)
            if last >= steps:
                if sig == signal.SIGKILL:
                    # nothing may be renamed while the run is going
                    assert not final.exists() and partial_path_for(final).exists()
                proc.send_signal(sig)
                break
        for line in proc.stdout:  # steps finished between the signal and its delivery
            last = int(line)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert last >= steps, proc.stderr.read()
    return final, last, rc


def test_sigkill_leaves_partial_that_recovers(tmp_path):
    final, last, rc = _run_until(tmp_path, steps=360, sig=signal.SIGKILL)
    assert rc == -signal.SIGKILL
    part = partial_path_for(final)
    assert not final.exists(), "a killed run must not leave a file under the final name"
    assert part.exists()
    out = tmp_path / "recovered.mcap"
    rep = recover(part, out)
    assert not rep.complete
    # at most about one second (the flush interval plus the open chunk) is lost
    assert rep.last_time_ns >= last * DT_NS - 1_000_000_000
    steps_kept = last + 1 - 120
    assert rep.messages_kept >= MSGS_PER_STEP * steps_kept
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count == rep.messages_kept
    rec = read_recording(out)
    assert rec.metadata == {"run": {"k": "v"}}
    t = rec.log_time_ns["/s0"]
    assert (t == [k * DT_NS for k in range(t.size)]).all()


@pytest.mark.parametrize(("sig", "expect_rc"), [(signal.SIGINT, None), (signal.SIGTERM, 143)])
def test_clean_stop_leaves_complete_file(tmp_path, sig, expect_rc):
    final, last, rc = _run_until(tmp_path, steps=240, sig=sig)
    if expect_rc is not None:
        assert rc == expect_rc
    else:  # uncaught KeyboardInterrupt: Python exits by SIGINT (or 130/1 on some builds)
        assert rc in (-signal.SIGINT, 130, 1)
    assert final.exists() and not partial_path_for(final).exists()
    with open(final, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = {
            summary.channels[c].topic: n
            for c, n in summary.statistics.channel_message_counts.items()
        }
        assert sum(1 for _ in reader.iter_messages()) == summary.statistics.message_count
    # every completed step is in the file; the interrupted step may be partly there
    for i in range(N_SIGNALS):
        assert last + 1 <= counts[f"/s{i}"] <= last + 2
    assert counts["/platform/pose/foxglove"] >= last + 1
    assert read_recording(final).signals["/s0"]["a"].shape[1] == 3
