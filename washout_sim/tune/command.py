"""``washout-sim tune``: the command, from its arguments to the summary on stdout."""

from __future__ import annotations

import sys
from pathlib import Path

from washout_sim.infra.config_error import ConfigError

__all__ = ["run_tune"]


def run_tune(
    space_path: Path,
    *,
    scenarios: list[str] | None,
    trials: int,
    workers: int | None,
    dask: str | None,
    study_dir: Path | None,
    seed: int,
    batch: int = 8,
    platform: str = "default",
    quiet: bool = False,
    figures: bool = True,
    force_workers: bool = False,
    out=None,
) -> int:
    """Run (or resume) a study and print the best parameters and the table; returns 0.

    ``batch`` trials are asked, run and told together: a fixed number, not the worker
    count, so the same seed gives the same trials on any executor. Every input is checked,
    and a Dask scheduler reached, before the study directory is made. SIGINT and SIGTERM
    stop the study cleanly: ``trials.csv`` is written with the trials finished so far, and
    the same command resumes it.

    Raises
    ------
    ConfigError
        Bad SPACE.toml, scenario, option or study directory; a study another ``tune``
        holds; an unreachable scheduler; more workers than usable cores without
        ``force_workers``.
    RunFailed
        A full disk, a worker process lost: the study is kept, ``trials.csv`` written if
        it can be.
    KeyboardInterrupt, SystemExit
        SIGINT (Ctrl-C), SIGTERM (exit code 143), after ``trials.csv`` is written.
    """
    from washout_sim.flight.scenario import list_scenarios
    from washout_sim.platform import load_platform
    from washout_sim.tune.executors import DaskExecutor, check_workers, usable_cores
    from washout_sim.tune.library import check_scenario
    from washout_sim.tune.space import load_space
    from washout_sim.tune.study import StudySettings

    out = out or sys.stdout
    if trials < 1:
        raise ConfigError(f"must be >= 1, got {trials}", key="--trials")
    if batch < 1:
        raise ConfigError(f"must be >= 1, got {batch}", key="--batch")
    remote = dask not in (None, "local")
    if workers is not None and not remote:  # local processes: a pool or a LocalCluster
        check_workers(workers, force=force_workers)
    elif workers is not None and workers < 1:
        raise ConfigError(f"must be >= 1, got {workers}", key="--workers")
    if not 0 <= seed < 2**32:
        raise ConfigError(f"must be in 0..2^32-1, got {seed}", key="--seed")
    names = list(scenarios) if scenarios else [p.stem for p in list_scenarios()]
    # every input checked before the study directory is made; the names trials.csv gives
    # the scenarios are theirs (a path names its file's scenario)
    columns = [check_scenario(name).name for name in names]
    space = load_space(space_path)
    for name, _ in space.weights:
        if name not in names:
            raise ConfigError(
                f"weight of a scenario that is not tuned over ({', '.join(names)})",
                file=str(space.path),
                key=f"objective.weights.{name}",
            )
    try:
        geom = load_platform(platform)  # last: its checks load the compiled kinematics
    except ConfigError as exc:
        raise exc if exc.file else ConfigError(exc.reason, key="--platform") from None
    study_dir = study_dir or Path("runs") / f"tune-{space.path.stem}"
    settings = StudySettings(tuple(names), trials, batch, seed)
    run = _Run(space, geom, study_dir, settings, columns, quiet, out)
    # a scheduler is reached first: an address nothing answers on leaves no file
    ex = DaskExecutor(None, dask, 1) if remote else None
    try:
        return run.study(ex, workers or usable_cores(), dask, figures)
    finally:
        if ex is not None:
            ex.close()


class _Run:
    """One run of the command once its inputs are checked: the study, held for its length."""

    def __init__(self, space, geom, study_dir: Path, settings, columns, quiet: bool, out):
        from washout_sim.platform.geometry import platform_to_dict
        from washout_sim.platform.identity import platform_hash

        self.space, self.geom, self.study_dir = space, geom, study_dir
        #: The platform the trials run on: a study keeps it, best.toml names it.
        self.platform = {"name": geom.name, "hash": platform_hash(platform_to_dict(geom))}
        self.settings, self.columns, self.quiet, self.out = settings, columns, quiet, out

    def note(self, msg: str) -> None:
        if not self.quiet:
            print(f"tune: {msg}", file=sys.stderr, flush=True)

    @staticmethod
    def warn(msg: str) -> None:
        print(f"tune: warning: {msg}", file=sys.stderr, flush=True)

    def study(self, remote, workers: int, dask: str | None, figures: bool) -> int:
        from washout_sim.infra.process_signals import deferred_signals, install_signal_handlers
        from washout_sim.infra.run_failed import RunFailed
        from washout_sim.tune.journal import hold_study
        from washout_sim.tune.study import JOURNAL, open_study

        settings = self.settings
        with hold_study(self.study_dir, JOURNAL) as journal, install_signal_handlers():
            study = open_study(self.study_dir, self.space, settings, warn=self.warn,
                               platform=self.platform)  # fmt: skip
            try:
                return self._run(study, settings, journal, remote, workers, dask, figures)
            except (KeyboardInterrupt, SystemExit, RunFailed):
                with deferred_signals():  # a SIGTERM after a failure: once this is written
                    self._keep_trials(study)
                raise

    def _run(self, study, settings, journal, remote, workers, dask, figures) -> int:
        from washout_sim.tune.executors import Context, executor
        from washout_sim.tune.library import Library, fly_library, prepare_library
        from washout_sim.tune.results import write_best, write_figures, write_trials_csv
        from washout_sim.tune.study import Progress, run_study

        space, trials = self.space, settings.trials
        flown = fly_library(list(settings.scenarios), progress=self.note)
        lib = Library(tuple(flown), self.geom, tuple(space.weight(s.name) for s in flown))
        lib = prepare_library(lib, space.start)  # the aircraft's side of the metrics, once
        ctx = Context(lib, space.start, space.constraints)
        if remote is not None:
            ex = remote
            ex.send(ctx)
        else:
            ex = executor(ctx, workers=workers, dask=dask)
        try:
            self.note(
                f"{trials} trials in batches of {settings.batch} on {ex.label}; "
                f"study in {self.study_dir}"
            )
            progress = Progress(trials, quiet=self.quiet)
            best = run_study(study, space, settings, ex, progress, journal)
        finally:
            if ex is not remote:
                ex.close()
        all_trials = study.get_trials(deepcopy=False)
        write_trials_csv(self.study_dir, space, self.columns, all_trials)
        if best is None:
            print("tune: no trial finished (every objective was undefined)", file=self.out)
            return 0
        best_path = write_best(self.study_dir, space, best, platform=self.platform)
        if figures:
            for path in write_figures(self.study_dir, space, all_trials, best.number):
                self.note(f"figure: {path}")
        _summary(self.out, space, lib, best, best_path)
        return 0

    def _keep_trials(self, study) -> None:
        """``trials.csv`` of the trials finished so far, when the study stops early."""
        from optuna.trial import TrialState

        from washout_sim.infra.run_failed import RunFailed
        from washout_sim.tune.results import write_trials_csv

        done = sum(1 for t in study.get_trials(deepcopy=False) if t.state != TrialState.RUNNING)
        try:
            path = write_trials_csv(self.study_dir, self.space, self.columns, study.get_trials())
        except RunFailed as exc:  # a full disk again: the study's own error says more
            self.warn(f"trials.csv not written: {exc}")
            return
        print(
            f"tune: stopped: {done} finished trial(s) in {path}; "
            "the same command resumes the study",
            file=sys.stderr,
            flush=True,
        )


def _summary(out, space, lib, best, best_path: Path) -> None:
    from washout_sim.metrics import format_runs_table, runs_table
    from washout_sim.tune.library import score_docs
    from washout_sim.tune.results import best_params

    feas = "" if best.user_attrs.get("feasible", False) else " (breaks a constraint: none met all)"
    print(f"best trial {best.number}: objective {best.value:.6g}{feas}", file=out)
    width = max(len(p.name) for p in space.parameters)
    start = dict(_flat(space.start))
    for p in space.parameters:
        print(f"  {p.name:<{width}} = {best.params[p.name]:.6g}   (start {start[p.name]:g})",
              file=out)  # fmt: skip
    print(f"washout file: {best_path}", file=out)
    docs = score_docs(lib, space.start, space.washout_spec) + score_docs(
        lib, best_params(space, best), "tuned"
    )
    print(file=out)
    print(format_runs_table(runs_table(docs)), file=out)


def _flat(params):
    from washout_sim.cueing.loader import cueing_to_dict

    def walk(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from walk(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}", v

    return walk(cueing_to_dict(params))
