"""``washout-sim tune``: the command, from its arguments to the summary on stdout."""

from __future__ import annotations

import sys
from pathlib import Path

from washout_sim.config_error import ConfigError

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
    out=None,
) -> int:
    """Run (or resume) a study and print the best parameters and the table; returns 0.

    ``batch`` trials are asked, run and told together: a fixed number, not the worker
    count, so the same seed gives the same trials on any executor.

    Raises
    ------
    ConfigError
        Bad SPACE.toml, scenario, option or study directory.
    """
    from washout_sim.flight.scenario import list_scenarios
    from washout_sim.platform import load_platform
    from washout_sim.tune.executors import Context, executor, usable_cores
    from washout_sim.tune.library import Library, check_scenario, fly_library, prepare_library
    from washout_sim.tune.results import write_best, write_figures, write_trials_csv
    from washout_sim.tune.space import load_space
    from washout_sim.tune.study import Progress, StudySettings, open_study, run_study

    out = out or sys.stdout
    if trials < 1:
        raise ConfigError(f"must be >= 1, got {trials}", key="--trials")
    if batch < 1:
        raise ConfigError(f"must be >= 1, got {batch}", key="--batch")
    if workers is not None and workers < 1:
        raise ConfigError(f"must be >= 1, got {workers}", key="--workers")
    if not 0 <= seed < 2**32:
        raise ConfigError(f"must be in 0..2^32-1, got {seed}", key="--seed")
    names = list(scenarios) if scenarios else [p.stem for p in list_scenarios()]
    for name in names:  # every input checked before the study directory is made
        check_scenario(name)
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
    study = open_study(study_dir, space, settings)

    def note(msg: str) -> None:
        if not quiet:
            print(f"tune: {msg}", file=sys.stderr, flush=True)

    flown = fly_library(names, progress=note)
    lib = Library(tuple(flown), geom, tuple(space.weight(s.name) for s in flown))
    lib = prepare_library(lib, space.start)  # the aircraft's side of the metrics, once
    ctx = Context(lib, space.start, space.constraints)
    ex = executor(ctx, workers=workers or usable_cores(), dask=dask)
    try:
        note(f"{trials} trials in batches of {batch} on {ex.label}; study in {study_dir}")
        best = run_study(study, space, settings, ex, Progress(trials, quiet=quiet))
    finally:
        ex.close()
    all_trials = study.get_trials(deepcopy=False)
    write_trials_csv(study_dir, space, [s.name for s in flown], all_trials)
    if best is None:
        print("tune: no trial finished (every objective was undefined)", file=out)
        return 0
    best_path = write_best(study_dir, space, best)
    if figures:
        for path in write_figures(study_dir, space, all_trials, best.number):
            note(f"figure: {path}")
    _summary(out, space, lib, best, best_path)
    return 0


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
    from washout_sim.washout import washout_to_dict

    def walk(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from walk(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}", v

    return walk(washout_to_dict(params))
