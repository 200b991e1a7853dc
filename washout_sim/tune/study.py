"""The driver of ``washout-sim tune``: Optuna's TPE by ask/tell, trials in fixed batches.

Trial ``n`` belongs to batch ``n // batch``. A batch is asked in full, run by the executor,
and told in trial order before the next is asked; each trial is sampled by a TPE sampler
seeded with ``(seed, n)``. So a trial depends on the seed, its number and the trials of the
batches before it only: the same seed and batch size give the same trials on one process,
a pool or a Dask cluster. The study lives in Optuna's journal file in the study directory;
running the command again resumes it: the trials of a batch that was interrupted (asked,
never told) are run again from their stored values, then the search goes on. One
``tune`` holds a study at a time, and the journal is repaired before it is read
(:mod:`washout_sim.tune.journal`).
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.process_signals import deferred_signals
from washout_sim.tune.library import TrialResult
from washout_sim.tune.space import Space

__all__ = ["StudySettings", "open_study", "run_study", "trial_seed", "best_trial", "JOURNAL"]

JOURNAL = "journal.log"
STUDY_NAME = "washout-sim-tune"


@dataclass(frozen=True)
class StudySettings:
    """What the command line fixes for a study (resuming needs the same)."""

    scenarios: tuple[str, ...]
    trials: int
    batch: int
    seed: int


def trial_seed(seed: int, number: int) -> int:
    """The sampler seed of trial ``number``: a function of the study seed and the number."""
    return (seed * 1_000_003 + number * 7919 + 1) % 2**32


def _constraints(trial) -> list[float]:
    return list(trial.user_attrs.get("violations", [1.0]))


def _fingerprint(space: Space, settings: StudySettings) -> str:
    from washout_sim.cueing.loader import cueing_to_dict

    return json.dumps(
        {
            "start": cueing_to_dict(space.start),
            "parameters": [[p.name, p.low, p.high, p.log] for p in space.parameters],
            "weights": list(space.weights),
            "constraints": list(space.constraints.bounds),
            "scenarios": list(settings.scenarios),
            "batch": settings.batch,
            "seed": settings.seed,
        },
        sort_keys=True,
    )


def open_study(study_dir: Path, space: Space, settings: StudySettings, *, warn=None,
               platform: dict | None = None):  # fmt: skip
    """Load the study of ``study_dir`` (same space, settings and platform, else an error),
    or create it. ``platform``: ``{"name", "hash"}`` of the platform the trials run on
    (:mod:`washout_sim.platform.identity`); a study made before it was kept takes it on.

    Call it while :func:`~washout_sim.tune.journal.hold_study` holds the directory: the
    journal is repaired first (a torn last record, a trial whose asking was cut short, a
    lock left by a killed run), each repair told through ``warn(message)``.

    Raises
    ------
    ConfigError
        An unreadable journal, or one of another space, scenario list, batch, seed or
        platform.
    RunFailed
        The journal cannot be written (a full disk).
    """
    from washout_sim.tune.journal import (
        drop_stale_lock,
        drop_torn_tail,
        drop_unfinished_ask,
        journal_writes,
    )

    warn = warn or (lambda msg: None)
    path = study_dir / JOURNAL
    with journal_writes(path):
        if drop_stale_lock(path):
            warn(f"{path}: removed the append lock a killed run left")
        if n := drop_torn_tail(path):
            warn(
                f"{path}: its last record was cut short (a full disk or a kill while writing "
                f"it): dropped its {n} byte(s), the study resumes from the record before"
            )
        study = _load(path)
        fp = _fingerprint(space, settings)
        have = study.user_attrs.get("washout_sim.fingerprint")
        if have is None:
            study.set_user_attr("washout_sim.fingerprint", fp)
            study.set_user_attr("washout_sim.parameters", [p.name for p in space.parameters])
        elif have != fp:
            raise ConfigError(
                "holds a study of another space, scenario list, batch size or seed: "
                "give another --study directory",
                file=str(study_dir),
                key="--study",
            )
        if platform is not None:
            made_on = study.user_attrs.get("washout_sim.platform")
            if made_on is None:
                study.set_user_attr("washout_sim.platform", dict(platform))
            elif made_on.get("hash") != platform["hash"]:
                raise ConfigError(
                    f"holds a study made on platform {made_on.get('name')!r} (hash "
                    f"{made_on.get('hash')}), not {platform['name']!r} ({platform['hash']}): "
                    "give its --platform, or another --study directory",
                    file=str(study_dir),
                    key="--study",
                )
        if drop_unfinished_ask(path, len(space.parameters)):
            number = len(study.trials) - 1
            warn(
                f"{path}: trial {number} was cut short while it was asked: "
                "dropped, it is asked again"
            )
            study = _load(path)
    return study


def _load(path: Path):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        storage = JournalStorage(JournalFileBackend(str(path)))
        if any(s.study_name == STUDY_NAME for s in storage.get_all_studies()):
            # not create_study(load_if_exists=True): it appends a record at every load
            return optuna.load_study(study_name=STUDY_NAME, storage=storage)
        return optuna.create_study(study_name=STUDY_NAME, storage=storage, direction="minimize")
    except (ValueError, KeyError, TypeError) as exc:  # a record not JSON, or not Optuna's
        raise ConfigError(
            f"not a readable Optuna journal ({exc}): move it away, or give another "
            "--study directory",
            file=str(path),
        ) from None


def _named_constraints() -> bool:
    """Whether this Optuna takes constraints per trial (``Trial.set_constraint``, 5.0 on)."""
    import optuna

    return hasattr(optuna.trial.Trial, "set_constraint")


def _sampler(space: Space, seed: int):
    import optuna

    func = None
    if space.constraints.bounds and not _named_constraints():
        func = _constraints  # Optuna 4: the sampler asks for them after each trial
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(seed=seed, constraints_func=func)


def _distributions(space: Space) -> dict:
    from optuna.distributions import FloatDistribution

    return {p.name: FloatDistribution(p.low, p.high, log=p.log) for p in space.parameters}


def _next_batch(study, space: Space, settings: StudySettings) -> list[tuple[int, dict]]:
    """The trials to run next, ``(number, values)``: an interrupted batch first."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    running = [t for t in trials if t.state == TrialState.RUNNING]
    if running:
        b = running[0].number // settings.batch
    elif len(trials) >= settings.trials:
        return []
    else:
        b = len(trials) // settings.batch
    end = min((b + 1) * settings.batch, max(settings.trials, len(trials)))
    batch = [(t.number, dict(t.params)) for t in running]
    dists = _distributions(space)
    while len(trials) < end:
        study.sampler = _sampler(space, trial_seed(settings.seed, len(trials)))
        with deferred_signals():  # a trial is asked whole: a Ctrl-C here left it without
            t = study.ask(dists)  # some parameters, which the resumed run then lacked
        batch.append((t.number, dict(t.params)))
        trials = study.get_trials(deepcopy=False)
    return batch


def _tell(study, space: Space, number: int, res: TrialResult) -> None:
    with deferred_signals():  # told whole, or not at all (then the resumed run re-runs it)
        _tell_whole(study, space, number, res)


def _tell_whole(study, space: Space, number: int, res: TrialResult) -> None:
    import optuna
    from optuna.trial import TrialState

    frozen = study.get_trials(deepcopy=False)[number]
    trial = optuna.trial.Trial(study, frozen._trial_id)
    trial.set_user_attr("violations", list(res.violations))
    trial.set_user_attr("feasible", res.feasible)
    trial.set_user_attr("scores", list(res.scores))
    trial.set_user_attr("values", dict(res.values))
    if _named_constraints():
        with warnings.catch_warnings():
            # a trial run again after a stop between its constraints and its state: Optuna
            # keeps the first value (the same: a trial's result is a function of its values)
            warnings.filterwarnings("ignore", "The constraint value is ignored", UserWarning)
            for (key, _), v in zip(space.constraints.bounds, res.violations, strict=True):
                trial.set_constraint(key, v)
    if math.isfinite(res.objective):
        study.tell(number, res.objective)
    else:
        study.tell(number, state=TrialState.FAIL)


def best_trial(study):
    """The best finished trial: the lowest objective among the feasible ones, else the
    one that breaks its constraints least; ``None`` before any finished trial."""
    from optuna.trial import TrialState

    done = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if not done:
        return None
    feasible = [t for t in done if t.user_attrs.get("feasible", False)]
    if feasible:
        return min(feasible, key=lambda t: (t.value, t.number))

    def breach(t) -> float:
        return sum(max(0.0, v) for v in t.user_attrs.get("violations", []))

    return min(done, key=lambda t: (breach(t), t.value, t.number))


class Progress:
    """A progress bar on a terminal; a plain line per batch otherwise."""

    def __init__(self, total: int, *, stream=None, quiet: bool = False) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.total, self.quiet = total, quiet
        self.t0 = time.perf_counter()
        self.ran = 0

    def batch(self, done: int, ran: int, best: float | None) -> None:
        """After a batch: ``done`` trials finished in all, ``ran`` by this run."""
        if self.quiet:
            return
        # a resumed study may hold more trials than this run asks for (an interrupted
        # batch of a longer run): the bar's end is what the study will hold
        self.total = max(self.total, done)
        self.ran += ran
        rate = self.ran / max(time.perf_counter() - self.t0, 1e-9)
        best_s = "-" if best is None else f"{best:.4g}"
        if self.tty:
            width = 30
            fill = round(width * done / self.total) if self.total else width
            bar = "#" * fill + "-" * (width - fill)
            msg = f"\r  [{bar}] {done}/{self.total} trials  best {best_s}  {rate:.2f} trials/s"
            print(msg, end="", file=self.stream, flush=True)
        else:
            print(
                f"tune: {done}/{self.total} trials, best {best_s}, {rate:.2f} trials/s",
                file=self.stream,
                flush=True,
            )

    def done(self) -> None:
        """End the bar's line."""
        if self.tty and not self.quiet:
            print(file=self.stream, flush=True)


def run_study(
    study, space: Space, settings: StudySettings, executor, progress: Progress, journal: Path
):
    """Run batches until the study holds ``settings.trials`` finished trials.

    Raises
    ------
    RunFailed
        The journal (``journal``) cannot be written: a full disk. What it holds is whole
        records (a torn last one is dropped when the study is opened again).
    """
    from optuna.trial import TrialState

    from washout_sim.tune.journal import journal_writes

    while True:
        with journal_writes(journal):
            batch = _next_batch(study, space, settings)
        if not batch:
            break
        results = executor.map([values for _, values in batch])
        with journal_writes(journal):
            for (number, _), res in zip(batch, results, strict=True):
                _tell(study, space, number, res)
        done = sum(1 for t in study.get_trials(deepcopy=False) if t.state != TrialState.RUNNING)
        best = best_trial(study)
        progress.batch(done, len(batch), None if best is None else best.value)
    progress.done()
    return best_trial(study)
