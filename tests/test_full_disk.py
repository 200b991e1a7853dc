"""A full disk ends a run with one clear line and exit code 1, never a hang or a traceback;
the partial file is kept and named, and an existing file of the same name is untouched.

The disk is a 2 MiB tmpfs mounted for the test (needs root and ``mount``; skipped otherwise).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from tests.test_record_rerun import GEOMETRY, _steps, _write_view_mcap
from washout_sim.flight.scenario import find_scenario
from washout_sim.infra.run_failed import RunFailed
from washout_sim.record import McapRecorder, RerunLogger, partial_path_for, read_recording, recover

OLD = b"an earlier recording that must survive\n"


@pytest.fixture
def small_disk(tmp_path: Path):
    """A directory on a 2 MiB tmpfs, unmounted afterwards."""
    if not sys.platform.startswith("linux") or os.geteuid() != 0 or not shutil.which("mount"):
        pytest.skip("mounting a small tmpfs needs Linux and root")
    d = tmp_path / "small"
    d.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(d)], capture_output=True, text=True
    )
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield d
    finally:
        subprocess.run(["umount", "-l", str(d)], check=False)


def test_mcap_recorder_on_a_full_disk_keeps_the_partial_and_names_it(small_disk: Path, tmp_path):
    final = small_disk / "run.mcap"
    final.write_bytes(OLD)
    rng = np.random.default_rng(1)
    rec = McapRecorder(final, metadata={"run": {"k": "v"}}, compression="none")
    ch = rec.add_signal("/s", [("a", 3), ("b", 64)])
    with pytest.raises(RunFailed) as exc:
        for k in range(0, 10**6, 60):  # far more than 2 MiB, in blocks of 60 steps
            t = (k + np.arange(60)) * 8_333_333
            rec.write_steps(t, [(ch, rng.normal(size=(60, 67)))])
    msg = str(exc.value)
    assert msg.startswith(f"{final}: disk full"), msg
    assert str(partial_path_for(final)) in msg and "\n" not in msg
    rec.abort()  # what a failed run does: the partial stays, it is all there is
    assert final.read_bytes() == OLD
    assert partial_path_for(final).exists()
    with pytest.raises(RunFailed):  # and closing cannot pretend it finished
        rec.close()
    fixed = tmp_path / "fixed.mcap"
    rep = recover(partial_path_for(final), fixed)
    assert rep.messages_kept > 0
    assert read_recording(fixed).signals["/s"]["a"].shape[1] == 3


@pytest.mark.parametrize("free_kib", [64, 1100], ids=["full-at-start", "fills-during-run"])
def test_rerun_file_on_a_full_disk_is_an_error_not_a_hang(small_disk: Path, free_kib):
    rrd = small_disk / "run.rrd"
    rrd.write_bytes(OLD)
    small_disk.joinpath("filler").write_bytes(b"\0" * (2048 - free_kib) * 1024)
    t, d = _steps(6000, seed=3)
    with pytest.raises(RunFailed, match="Rerun file could not be written") as exc:
        lg = RerunLogger("save", rrd_path=rrd, geometry=GEOMETRY)
        lg.log_batch(t, **{k: v for k, v in d.items() if k != "legs_top_B"})
        lg.close()
    assert str(exc.value).startswith(f"{rrd}: ")
    assert rrd.read_bytes() == OLD
    assert not partial_path_for(rrd).exists()


def test_view_save_onto_a_full_disk_is_one_line_and_exit_1(small_disk: Path, tmp_path: Path):
    mcap = tmp_path / "run.mcap"
    _write_view_mcap(mcap, 3000)
    small_disk.joinpath("filler").write_bytes(b"\0" * (2 * 1024 * 1024 - 32 * 1024))
    out = small_disk / "run.rrd"
    out.write_bytes(OLD)
    r = run_cli("view", str(mcap), "--save", str(out), timeout=120)
    assert r.returncode == 1, r.stderr
    ours = _stderr_lines(r.stderr)  # only ours: no Rerun log line before it (issue 26, I)
    assert ours == [f"washout-sim: error: {out}: {ours[0].split(': ', 3)[-1]}"], r.stderr
    assert "Rerun file could not be written" in ours[0]
    assert "Traceback" not in r.stderr
    assert out.read_bytes() == OLD and not partial_path_for(out).exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("rerun", "fork"), [("save", "1"), ("off", "0")], ids=["save-two-processes", "off-one-process"]
)
def test_fly_onto_a_full_disk(small_disk: Path, tmp_path: Path, rerun, fork):
    text = find_scenario("level-to-climb").read_text("utf-8")
    text = re.sub(r"(?m)^name\s*=.*$", 'name = "climb"', text)
    scenario = tmp_path / "climb.toml"
    scenario.write_text(text, encoding="utf-8")
    out = small_disk / "climb.mcap"
    out.write_bytes(OLD)
    r = run_cli(
        "fly", str(scenario), "-o", str(out), "--rerun", rerun, "-q",
        timeout=300, env_extra={"WASHOUT_SIM_FORK": fork},
    )  # fmt: skip
    assert r.returncode == 1, r.stderr
    ours = _stderr_lines(r.stderr)  # only ours: no Rerun log line before it (issue 26, I)
    assert len(ours) == 1, r.stderr
    assert ours[0].startswith(f"washout-sim: error: {out}: disk full"), r.stderr
    assert str(partial_path_for(out)) in ours[0]
    assert "Traceback" not in r.stderr
    assert out.read_bytes() == OLD
    assert partial_path_for(out).exists()
    assert not (small_disk / "climb.rrd").exists()


def _stderr_lines(stderr: str) -> list[str]:
    """The lines of a run's stderr but the cold-cache compile notice (a first run's)."""
    return [ln for ln in stderr.splitlines() if not ln.startswith("compiling the loop's")]


def _fill(disk: Path, free_kib: int) -> None:
    """Leave about ``free_kib`` KiB free on ``disk``."""
    st = os.statvfs(disk)
    disk.joinpath("filler").write_bytes(b"\0" * max(0, st.f_bavail * st.f_frsize - free_kib * 1024))


def test_recover_onto_a_full_disk_is_one_line_and_exit_1(small_disk: Path, tmp_path: Path):
    src = tmp_path / "run.mcap"
    _write_view_mcap(src, 3000)
    _fill(small_disk, 32)
    out = small_disk / "fixed.mcap"
    r = run_cli("recover", str(src), "-o", str(out), timeout=120)
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"washout-sim: error: {out}: disk full " + (r.stderr.strip().split("disk full ", 1)[-1])
    ], r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists() and not list(small_disk.glob(".fixed.mcap*"))


def test_figures_onto_a_full_disk_is_one_line_and_keeps_earlier_figures(
    small_disk: Path, tmp_path: Path
):
    rec = tmp_path / "cues.mcap"
    csv = find_scenario("level-to-climb").parent / "example-cues.csv"
    r = run_cli("replay", str(csv), "-o", str(rec), "--rerun", "off", "-q", timeout=300)
    assert r.returncode == 0, r.stderr
    out = small_disk / "figs"
    out.mkdir()
    r = run_cli("figures", str(rec), "-o", str(out), timeout=300)
    assert r.returncode == 0, r.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert before
    _fill(small_disk, 8)  # not even one more figure fits
    r = run_cli("figures", str(rec), "-o", str(out), timeout=300)
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "disk full" in lines[0], r.stderr
    assert lines[0].startswith(f"washout-sim: error: {out}/"), r.stderr
    assert "Traceback" not in r.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no half-written PNG
