"""``washout-sim tune`` refuses, before any file is made: more workers than usable cores
(unless forced), and a Dask scheduler nothing answers on (after a connect timeout). No
JSBSim: both are refused before the library is flown."""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

import pytest

from tests.conftest import run_cli
from washout_sim.cli import main
from washout_sim.tune.executors import CONNECT_TIMEOUT_S, usable_cores

SPACE = """\
washout = "paper"

[parameters."tilt.gain"]
low = 0.3
high = 1.2
"""


@pytest.fixture
def space(tmp_path) -> Path:
    p = tmp_path / "space.toml"
    p.write_text(SPACE)
    return p


def test_more_workers_than_usable_cores_is_refused_in_one_line(space, tmp_path, capsys):
    cores = len(os.sched_getaffinity(0))
    assert usable_cores() == cores
    study = tmp_path / "study"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["tune", str(space), "--scenarios", "level-to-climb", "--trials", "4",
                   "--workers", str(cores + 1), "--study", str(study)])  # fmt: skip
    assert rc == 2 and out.getvalue() == ""
    err = capsys.readouterr().err
    assert err == (
        f"washout-sim: error: --workers: {cores + 1} is more than the {cores} usable core(s) "
        "(os.sched_getaffinity): the trials would share them and run no faster; "
        "--force-workers to start them anyway\n"
    )
    assert not study.exists()


def test_an_unreachable_scheduler_fails_after_the_connect_timeout_and_leaves_no_file(tmp_path):
    pytest.importorskip("dask.distributed")
    space = tmp_path / "space.toml"
    space.write_text(SPACE)
    # the default study directory (runs/tune-space) would be made here
    res = run_cli("tune", "space.toml", "--scenarios", "level-to-climb", "--trials", "4",
                  "--dask", "tcp://127.0.0.1:1", cwd=tmp_path, timeout=60)  # fmt: skip
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert lines[-1].startswith("washout-sim: error: --dask: cannot reach the scheduler: ")
    # Dask's own words name the timeout it was given: the bound, not a measured time
    assert f"after {CONNECT_TIMEOUT_S:g} s" in lines[-1]
    assert "Traceback" not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["space.toml"]
