"""``washout-sim compare``: compare candidate metrics against a baseline (CI gate).

Compare two metrics JSON files (from 'washout-sim metrics --json'). The verdict comes first:
the cue-fidelity score and its change, then the key metrics (score, perceived errors, false-
cue time, limit use, interventions) that worsened beyond their tolerance. Exit 0 when none
did, 1 when one did, 2 for bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("baseline", type=Path, help="BASELINE.json")
    p.add_argument("candidate", type=Path, help="CANDIDATE.json")
    p.add_argument(
        "--allow-different-scenarios",
        action="store_true",
        help="compare metrics of different scenarios (refused by default: bad input)",
    )
    p.add_argument("--tolerance", type=Path, metavar="FILE.toml", help="tolerances per metric")
    p.add_argument(
        "--all", action="store_true", help="list the diagnostic metrics too (they never regress)"
    )


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.metrics import (
        compare,
        default_tolerances,
        format_comparison,
        load_metrics_json,
        load_tolerances,
    )
    from washout_sim.metrics.compare import check_same_scenario

    base = load_metrics_json(args.baseline)
    cand = load_metrics_json(args.candidate)
    if not args.allow_different_scenarios:
        check_same_scenario(base, cand, file=str(args.candidate))
    tol = load_tolerances(args.tolerance) if args.tolerance else default_tolerances()
    result = compare(base, cand, tol)
    print(format_comparison(result, diagnostics=args.all))
    if result.regressions:
        names = ", ".join(result.regressions)
        print(f"REGRESSED: {names}", file=sys.stderr)
        return c.EXIT_FAIL
    return c.EXIT_OK
