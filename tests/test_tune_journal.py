"""The study's journal (no JSBSim): one ``tune`` holds it at a time, a journal cut at any byte
opens as the study of its whole records and goes on, a failed write is one line.

The journals are real: Optuna's, written through :func:`open_study` and the driver's own
ask and tell (:func:`_next_batch`, :func:`_tell`).
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.test_tune_study import SPACE  # the same space as the CLI's study tests
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.run_failed import RunFailed
from washout_sim.tune.journal import (
    drop_torn_tail,
    drop_unfinished_ask,
    hold_study,
    journal_writes,
)
from washout_sim.tune.library import TrialResult
from washout_sim.tune.space import load_space
from washout_sim.tune.study import JOURNAL, StudySettings, _next_batch, _tell, open_study

SETTINGS = StudySettings(("level-to-climb",), trials=4, batch=2, seed=5)


def _result(values: dict[str, float]) -> TrialResult:
    """A made-up result, a function of the trial's values (what the library would give)."""
    obj = values["tilt.gain"] + 0.1 * values["translational.x.omega_hp"]
    return TrialResult(obj, (obj,), (obj - 1.0,), (("stroke.peak_use_pct", 50.0),))


def _run(study_dir: Path, space, trials: int) -> list:
    """Batches as ``run_study`` runs them, up to ``trials``; the study's trials."""
    settings = StudySettings(SETTINGS.scenarios, trials, SETTINGS.batch, SETTINGS.seed)
    with hold_study(study_dir, JOURNAL):
        study = open_study(study_dir, space, settings)
        while batch := _next_batch(study, space, settings):
            for number, values in batch:
                _tell(study, space, number, _result(values))
        return study.get_trials()


@pytest.fixture(scope="module")
def space(tmp_path_factory):
    p = tmp_path_factory.mktemp("journal") / "space.toml"
    p.write_text(SPACE)
    return load_space(p)


@pytest.fixture(scope="module")
def whole(space, tmp_path_factory) -> tuple[Path, list]:
    """A study of 4 trials in batches of 2; its journal and trials."""
    d = tmp_path_factory.mktemp("whole")
    return d / JOURNAL, _run(d, space, 4)


def _summary(trials) -> list[tuple]:
    return [(t.number, t.state.name, t.value, t.params) for t in trials]


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cut=st.floats(0.0, 1.0))
def test_a_journal_cut_at_any_byte_resumes_into_the_same_study(space, whole, tmp_path, cut):
    journal, trials = whole
    data = journal.read_bytes()
    n = int(cut * len(data))
    d = tmp_path / f"cut{n}"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir()
    (d / JOURNAL).write_bytes(data[:n])
    warnings: list[str] = []
    with hold_study(d, JOURNAL):
        study = open_study(d, space, SETTINGS, warn=warnings.append)
        kept = study.get_trials()
    after = (d / JOURNAL).read_bytes()  # whole records only (and the study's own, if cut)
    assert after == b"" or after.endswith(b"\n")
    assert all(isinstance(json.loads(line), dict) for line in after.splitlines())
    torn = n > 0 and data[n - 1] != ord("\n")
    assert any("its last record was cut short" in w for w in warnings) == torn
    assert all("\n" not in w for w in warnings)
    # what was kept are the first trials, every one asked in full (no missing value)
    assert all(set(t.params) == {p.name for p in space.parameters} for t in kept)
    assert [(t.number, t.params) for t in kept] == [(t.number, t.params) for t in trials][
        : len(kept)
    ]
    # and the study goes on to the very trials the whole run made
    assert _summary(_run(d, space, 4)) == _summary(trials)


def test_only_a_torn_last_record_is_dropped(tmp_path):
    p = tmp_path / JOURNAL
    p.write_bytes(b'{"op_code":0}\n{"op_code":4}\n')
    assert drop_torn_tail(p) == 0 and p.read_bytes() == b'{"op_code":0}\n{"op_code":4}\n'
    p.write_bytes(b'{"op_code":0}\n{"op_co')
    assert drop_torn_tail(p) == 7 and p.read_bytes() == b'{"op_code":0}\n'
    p.write_bytes(b"x" * 100_000)  # no whole record at all
    assert drop_torn_tail(p) == 100_000 and p.read_bytes() == b""


def test_only_a_trial_asked_in_part_is_dropped(tmp_path):
    p = tmp_path / JOURNAL
    asked = b'{"op_code":0}\n{"op_code":4}\n{"op_code":5}\n{"op_code":5}\n'
    p.write_bytes(asked)
    assert drop_unfinished_ask(p, 2) is None and p.read_bytes() == asked
    p.write_bytes(asked + b'{"op_code":4}\n{"op_code":5}\n')
    assert drop_unfinished_ask(p, 2) == 2 and p.read_bytes() == asked
    told = asked + b'{"op_code":6}\n'
    p.write_bytes(told)
    assert drop_unfinished_ask(p, 2) is None and p.read_bytes() == told


def test_a_journal_that_is_not_optunas_is_one_line(space, tmp_path):
    (tmp_path / JOURNAL).write_text('{"op_code":0}\nnot json\n{"op_code":0}\n')
    with hold_study(tmp_path, JOURNAL), pytest.raises(ConfigError) as exc:
        open_study(tmp_path, space, SETTINGS)
    msg = str(exc.value)
    assert (
        msg.startswith(f"{tmp_path / JOURNAL}: not a readable Optuna journal") and "\n" not in msg
    )


def test_a_study_is_held_by_one_process_and_not_by_its_forked_workers(tmp_path):
    with hold_study(tmp_path, JOURNAL), pytest.raises(ConfigError) as exc:
        with hold_study(tmp_path, JOURNAL):
            pass
    assert str(exc.value).startswith(f"{tmp_path}: --study: in use by another washout-sim tune")
    r, w = os.pipe()
    ready_r, ready_w = os.pipe()
    with hold_study(tmp_path, JOURNAL):
        child = os.fork()
        if child == 0:  # a pool worker: alive after the driver let go of the study
            os.write(ready_w, b"1")  # its fork handlers have run
            os.read(r, 1)
            os._exit(0)
        os.read(ready_r, 1)
    try:
        with hold_study(tmp_path, JOURNAL):  # free again, though the child still runs
            pass
    finally:
        os.write(w, b"1")
        os.waitpid(child, 0)
        for fd in (r, w, ready_r, ready_w):
            os.close(fd)


def test_a_kill_during_an_append_leaves_no_lock_to_wait_for(space, tmp_path):
    _run(tmp_path, space, 2)
    (tmp_path / f"{JOURNAL}.lock").symlink_to(tmp_path / JOURNAL)  # Optuna's, left behind
    warnings: list[str] = []
    with hold_study(tmp_path, JOURNAL):
        open_study(tmp_path, space, SETTINGS, warn=warnings.append)
    assert not os.path.lexists(tmp_path / f"{JOURNAL}.lock")
    assert warnings == [f"{tmp_path / JOURNAL}: removed the append lock a killed run left"]


@pytest.mark.parametrize("code", [errno.EFBIG, errno.ENOSPC])
def test_a_failed_journal_write_is_one_line_saying_the_study_is_kept(tmp_path, code):
    with pytest.raises(RunFailed) as exc, journal_writes(tmp_path / JOURNAL):
        raise OSError(code, os.strerror(code))
    msg = str(exc.value)
    assert msg.startswith(f"{tmp_path / JOURNAL}: disk full (") and "\n" not in msg
    assert "run the same command again to resume" in msg
