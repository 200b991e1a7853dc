"""``washout-sim tune`` end to end on a real JSBSim flight (``level-to-climb``).

A 2-parameter space, 8 trials in batches of 4, a fixed seed: the process pool, a real
Dask ``LocalCluster`` (two worker processes on the loopback interface) and runs that were
interrupted and resumed give the same trials, hence the same best parameters and
objective. A trial's score is the one ``fly``/``replay`` with ``best.toml`` record.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from washout_sim.cli import main
from washout_sim.cueing.loader import load_cueing
from washout_sim.platform import load_platform
from washout_sim.tune.executors import usable_cores
from washout_sim.tune.library import Library, fly_library, prepare_library
from washout_sim.tune.study import Progress

pytestmark = pytest.mark.slow

SPACE = """\
washout = "paper"

[parameters."translational.x.omega_hp"]
low = 0.8
high = 4.0
scale = "log"

[parameters."tilt.gain"]
low = 0.3
high = 1.2

[constraints]
max_stroke_use_pct = 100.0
"""

ARGS = ["--scenarios", "level-to-climb", "--trials", "8", "--batch", "4", "--seed", "11"]


def _tune(space: Path, study: Path, *extra: str) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["tune", str(space), *ARGS, "--study", str(study), "-q", *extra])
    return rc, out.getvalue()


def _rows(study: Path) -> list[dict[str, str]]:
    with (study / "trials.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def space(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("tune") / "space.toml"
    p.write_text(SPACE)
    return p


@pytest.fixture(scope="module")
def pool_study(space) -> tuple[Path, str]:
    study = space.parent / "pool"
    rc, out = _tune(space, study, "--workers", "2", "--force-workers")
    assert rc == 0
    return study, out


def test_pool_study_writes_its_results(pool_study):
    study, out = pool_study
    lib = Library(tuple(fly_library(["level-to-climb"])), load_platform("default"), (1.0,))
    (paper_score,) = prepare_library(lib, load_cueing("paper")).paper_scores
    rows = _rows(study)
    assert [int(r["trial"]) for r in rows] == list(range(8))
    assert all(r["state"] == "COMPLETE" for r in rows)
    for r in rows:  # every sampled value inside its range
        assert 0.8 <= float(r["translational.x.omega_hp"]) <= 4.0
        assert 0.3 <= float(r["tilt.gain"]) <= 1.2
        # one scenario: the library score is the score over paper's on that flight
        ratio = float(r["score.level-to-climb"]) / paper_score
        assert float(r["objective"]) == pytest.approx(ratio, rel=1e-12) and ratio > 0.0
    assert len({r["tilt.gain"] for r in rows}) == 8  # eight different trials
    for name in ("best.toml", "objective.png", "param-tilt.gain.png"):
        assert (study / name).stat().st_size > 0
    assert (study / "param-translational.x.omega_hp.png").is_file()
    best = min((r for r in rows if r["feasible"] == "True"), key=lambda r: float(r["objective"]))
    assert f"best trial {best['trial']}: objective" in out
    # the table of start vs best over the library ends the output
    assert "library paper (" in out and "library tuned (" in out and "ratio to paper" in out


def test_dask_cluster_gives_the_same_trials(space, pool_study):
    from dask.distributed import LocalCluster

    study = space.parent / "dask"
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:  # fmt: skip
        rc, out = _tune(space, study, "--dask", cluster.scheduler_address)
    assert rc == 0
    assert _rows(study) == _rows(pool_study[0])
    assert (study / "best.toml").read_text() == (pool_study[0] / "best.toml").read_text()


def test_resumed_study_gives_the_same_trials(space, pool_study):
    study = space.parent / "resumed"
    rc, _ = _tune(space, study, "--workers", "1", "--trials", "4")
    assert rc == 0 and len(_rows(study)) == 4
    rc, _ = _tune(space, study, "--workers", "2", "--force-workers")  # --trials 8: resumes
    assert rc == 0
    assert _rows(study) == _rows(pool_study[0])


def test_interrupted_batch_is_run_again_on_resume(space, pool_study, monkeypatch):
    from washout_sim.tune import executors

    study = space.parent / "interrupted"
    real_map, calls = executors.LocalExecutor.map, []

    def map_then_stop(self, batch):
        calls.append(len(batch))
        if len(calls) == 2:  # the second batch was asked, Ctrl-C while it runs
            raise KeyboardInterrupt
        return real_map(self, batch)

    monkeypatch.setattr(executors.LocalExecutor, "map", map_then_stop)
    rc, _ = _tune(space, study, "--workers", "1")
    assert rc == 130 and calls == [4, 4]
    monkeypatch.setattr(executors.LocalExecutor, "map", real_map)
    rc, _ = _tune(space, study, "--workers", "1")
    assert rc == 0
    assert _rows(study) == _rows(pool_study[0])


def test_a_changed_space_is_not_resumed_into_the_old_study(space, pool_study, capsys):
    other = space.parent / "other.toml"
    other.write_text(SPACE.replace("high = 1.2", "high = 1.1"))
    rc, _ = _tune(other, pool_study[0])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"washout-sim: error: {pool_study[0]}: --study: holds a study")


def _cli(*argv: str, cwd: Path) -> str:
    res = subprocess.run(
        [sys.executable, "-m", "washout_sim", *argv], cwd=cwd, capture_output=True,
        text=True, timeout=600, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_trial_score_is_the_score_of_fly_and_replay_with_best_toml(pool_study, tmp_path):
    study, _ = pool_study
    best = Path(study / "best.toml")
    head = best.read_text().splitlines()[0]
    number = int(head.split("trial ")[1].split(" ")[0])
    row = _rows(study)[number]
    want = float(row["score.level-to-climb"])
    # fly accepts best.toml; its motion side is the replay's, block by block, recorded
    _cli("fly", "level-to-climb", "--washout", str(best), "-o", "f.mcap", "--rerun", "off",
         "-q", cwd=tmp_path)  # fmt: skip
    flown = json.loads(_cli("metrics", "f.mcap", "--json", cwd=tmp_path))
    assert flown["metrics"]["score"]["value"] == want
    # replay of that flight's cues with best.toml, read back through `table --json`
    _cli("replay", "f.mcap", "--washout", str(best), "-o", "r.mcap", "--rerun", "off", "-q",
         cwd=tmp_path)  # fmt: skip
    table = json.loads(_cli("table", "r.mcap", "--json", cwd=tmp_path))
    assert table["library_scores"][0]["score"] == want


def test_ctrl_c_stops_cleanly_and_the_study_resumes(space, pool_study, tmp_path):
    study = tmp_path / "sigint"
    argv = [sys.executable, "-m", "washout_sim", "tune", str(space), *ARGS, "--trials", "400",
            "--workers", "2", "--force-workers", "--study", str(study), "--no-figures"]  # fmt: skip

    def as_from_a_shell() -> None:
        # A command started at a terminal has SIGINT unblocked and at its default; pytest
        # run as a background job of a non-interactive shell has it ignored, and a child
        # inherits that across exec: the harness must not decide what this test sees.
        signal.pthread_sigmask(signal.SIG_SETMASK, [])
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    inherited = (signal.getsignal(signal.SIGINT), signal.pthread_sigmask(signal.SIG_BLOCK, []))
    p = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=as_from_a_shell,
    )  # fmt: skip
    try:
        seen = ""
        while "8/400 trials" not in seen:
            line = p.stderr.readline()
            assert line, f"tune ended before its second batch: {seen}"
            seen += line
        os.killpg(p.pid, signal.SIGINT)  # Ctrl-C at a terminal reaches the whole group
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, (inherited, err)
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "washout-sim: interrupted"
    _assert_kept_so_far(study, err, pool_study)
    rc, _ = _tune(space, study, "--workers", "1", "--trials", "12")
    assert rc == 0
    rows = _rows(study)
    assert len(rows) >= 12 and all(r["state"] == "COMPLETE" for r in rows)
    assert rows[:8] == _rows(pool_study[0])


def _assert_kept_so_far(study: Path, err: str, pool_study, at_least: int = 8) -> None:
    """trials.csv of a stopped study: the trials finished before the stop, said on stderr."""
    rows = _rows(study)
    assert len(rows) >= at_least and all(r["state"] == "COMPLETE" for r in rows)
    whole = _rows(pool_study[0])
    assert rows[: len(whole)] == whole[: len(rows)]  # the same trials as the whole study's
    assert f"tune: stopped: {len(rows)} finished trial(s) in {study / 'trials.csv'}" in err


def _assert_resumed(study: Path, rc: int, pool_study) -> None:
    """A stopped study resumed to ``--trials 8``: the whole study's trials, in order. A
    loaded or a fast machine may have finished more than 8 before the stop: those stay, and
    the first 8 are still the whole study's (same seed, same trials)."""
    rows, whole = _rows(study), _rows(pool_study[0])
    assert rc == 0 and len(rows) >= len(whole) and rows[: len(whole)] == whole
    assert all(r["state"] == "COMPLETE" for r in rows)


def _tune_process(space: Path, study: Path, *extra: str, preexec_fn=None) -> subprocess.Popen:
    argv = [sys.executable, "-m", "washout_sim", "tune", str(space), *ARGS, "--trials", "400",
            "--study", str(study), "--no-figures", *extra]  # fmt: skip
    return subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=preexec_fn,
    )  # fmt: skip


def _wait_for(p: subprocess.Popen, progress: str) -> str:
    seen = ""
    while progress not in seen:
        line = p.stderr.readline()
        assert line, f"tune ended before {progress!r}: {seen}"
        seen += line
    return seen


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc: no psutil)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # ended meanwhile
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    """Running (a zombie has ended: only its parent, init here, has not reaped it yet)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigterm_writes_the_trials_so_far_and_the_study_resumes(space, pool_study, tmp_path):
    study = tmp_path / "sigterm"
    p = _tune_process(space, study, "--workers", "2", "--force-workers")
    try:
        _wait_for(p, "8/400 trials")
        workers = _children(p.pid)
        p.send_signal(signal.SIGTERM)  # to tune alone: a service manager's stop
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + signal.SIGTERM and "Traceback" not in err, err
    _assert_kept_so_far(study, err, pool_study)
    assert len(workers) == 2 and not any(_alive(w) for w in workers)
    rc, _ = _tune(space, study, "--workers", "1", "--trials", "12")
    assert rc == 0 and len(_rows(study)) >= 12


def test_sigkill_leaves_no_worker_and_a_second_tune_is_refused_meanwhile(
    space, pool_study, tmp_path
):
    study = tmp_path / "sigkill"
    n = usable_cores() + 1  # more than the cores, forced: what a test machine can start
    p = _tune_process(space, study, "--workers", str(n), "--force-workers")
    try:
        _wait_for(p, "4/400 trials")
        workers = _children(p.pid)
        assert len(workers) == n
        # a second tune on the same study: refused at once, the first one untouched
        second = subprocess.run(
            [sys.executable, "-m", "washout_sim", "tune", str(space), *ARGS, "--study",
             str(study), "--workers", "1"],
            capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        assert second.returncode == 2 and "Traceback" not in second.stderr
        assert second.stderr.strip().splitlines()[-1] == (
            f"washout-sim: error: {study}: --study: in use by another washout-sim tune: "
            "wait for it to end, or give another --study directory"
        )
        assert p.poll() is None
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    deadline = time.monotonic() + 10.0  # a bound for a loaded machine, not a measurement
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    survivors = [w for w in workers if _alive(w)]
    for w in survivors:  # not left behind by a failing test
        os.kill(w, signal.SIGKILL)
    assert not survivors, "pool workers outlived tune"
    # the killed study resumes (a record torn by the kill dropped, its batch run again)
    rc, _ = _tune(space, study, "--workers", "1")
    _assert_resumed(study, rc, pool_study)


def test_a_killed_worker_is_one_line_and_the_study_resumes(space, pool_study, tmp_path):
    study = tmp_path / "worker-killed"
    p = _tune_process(space, study, "--workers", "2", "--force-workers")
    try:
        _wait_for(p, "4/400 trials")
        workers = _children(p.pid)
        os.kill(workers[0], signal.SIGKILL)  # the OOM killer's way
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 1 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == (
        "washout-sim: error: a worker process of the pool ended (killed?); the study is kept "
        "up to the last batch told: run the same command again to resume"
    )
    _assert_kept_so_far(study, err, pool_study, at_least=4)
    assert not any(_alive(w) for w in workers)
    rc, _ = _tune(space, study, "--workers", "1")
    _assert_resumed(study, rc, pool_study)


def _limit_after_batch_one(pool_journal: Path, where: str) -> int:
    """Bytes the resumed run of a 4-trial study may write before the disk is full: to the
    middle of a record of the second batch, read off the whole study's journal (its
    records, their order and lengths are those of the resumed run's)."""
    lines = pool_journal.read_bytes().splitlines(keepends=True)
    created = [i for i, line in enumerate(lines) if json.loads(line)["op_code"] == 4]
    first = created[4]  # batch two starts with asking trial 4
    # asking: trial 5's first parameter; telling: the first record told of trial 4
    target = created[5] + 1 if where == "asking" else created[7] + 3
    assert json.loads(lines[target])["op_code"] == (5 if where == "asking" else 8)
    return sum(map(len, lines[first:target])) + len(lines[target]) // 2


@pytest.mark.parametrize("where", ["asking", "telling"])
def test_a_full_disk_is_one_line_and_the_study_resumes_past_the_torn_record(
    space, pool_study, tmp_path, capsys, where
):
    study = tmp_path / "full"
    rc, _ = _tune(space, study, "--workers", "1", "--trials", "4")
    assert rc == 0
    journal = study / "journal.log"
    limit = journal.stat().st_size + _limit_after_batch_one(pool_study[0] / "journal.log", where)

    def disk_full_at_limit() -> None:  # what ulimit -f does, without root or a small disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG, not a core dump
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    p = _tune_process(space, study, "--trials", "8", "--workers", "2", "--force-workers",
                      preexec_fn=disk_full_at_limit)  # fmt: skip
    _, err = p.communicate(timeout=120)
    assert p.returncode == 1 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == (
        f"washout-sim: error: {journal}: disk full (File too large): the study is kept up "
        "to its last whole record; run the same command again to resume"
    )
    assert journal.stat().st_size == limit and not journal.read_bytes().endswith(b"\n")
    assert _rows(study) == _rows(pool_study[0])[:4]  # trials.csv: what the study holds
    capsys.readouterr()
    rc, _ = _tune(space, study, "--workers", "1", "--trials", "8")
    assert rc == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert warned[0].startswith(f"tune: warning: {journal}: its last record was cut short")
    if where == "asking":  # trial 5 had been created, its parameters not all written
        assert warned[1] == (
            f"tune: warning: {journal}: trial 5 was cut short while it was asked: dropped, "
            "it is asked again"
        )
    assert len(warned) == (2 if where == "asking" else 1)
    assert _rows(study) == _rows(pool_study[0])


def test_dask_local_starts_its_own_cluster(space, pool_study):
    study = space.parent / "dask-local"
    rc, _ = _tune(space, study, "--dask", "local", "--workers", "2", "--force-workers",
                  "--trials", "4")  # fmt: skip
    assert rc == 0
    assert _rows(study) == _rows(pool_study[0])[:4]


def test_progress_never_shows_more_trials_done_than_in_all():
    """A resumed study can hold more trials than this run asks for (an interrupted batch
    of a longer run): the count's end grows with it, never "41/40"."""
    out = io.StringIO()
    p = Progress(40, stream=out)
    p.batch(32, 8, 1.5)
    p.batch(41, 9, 1.25)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("tune: 32/40 trials, best 1.5")
    assert lines[1].startswith("tune: 41/41 trials, best 1.25")
