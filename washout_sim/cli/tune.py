"""``washout-sim tune``: optimise washout parameters over the scenario library (Optuna;
local or Dask).

Fly each scenario once, then search the parameters of SPACE.toml with Optuna's TPE sampler,
replaying the kept aircraft cues in memory for every trial; the objective is the library
fidelity score. The study is kept in --study DIR (running again resumes it), with best.toml,
trials.csv and PNG figures.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("space", type=Path, metavar="SPACE.toml", help="start, parameters, ranges")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="default: all bundled ones")
    p.add_argument("--trials", type=int, default=100, help="trials in the study (default 100)")
    p.add_argument("--workers", type=int, help="local processes (default: usable cores)")
    p.add_argument(
        "--force-workers", action="store_true",
        help="allow --workers above the usable cores (refused otherwise)",
    )  # fmt: skip
    p.add_argument("--dask", metavar="ADDRESS|local", help="a Dask scheduler, or a LocalCluster")
    p.add_argument("--study", type=Path, metavar="DIR", help="default runs/tune-<SPACE>")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    p.add_argument("--batch", type=int, default=8, help="trials per batch (default 8)")
    c.add_platform_option(p)
    p.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, only the summary")


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.tune.command import run_tune

    c.note_compiling()
    return run_tune(
        c.check_input(args.space), scenarios=args.scenarios, trials=args.trials,
        workers=args.workers, dask=args.dask, study_dir=args.study, seed=args.seed,
        batch=args.batch, platform=args.platform, quiet=args.quiet,
        figures=not args.no_figures, force_workers=args.force_workers,
    )  # fmt: skip
