"""``washout-sim table``: several runs side by side, score first.

One column per run (a recording or its metrics JSON): the cue-fidelity score, per-axis
perceived RMS error, false-cue time, peak stroke / velocity / acceleration use, limiter
interventions; then the library scores of each tuning: the geometric mean of its score's
ratio to paper's on each scenario (1.0 = paper), under the design and the measured
thresholds, and the mean score.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", type=Path, nargs="+", metavar="RUN", help="REC.mcap or METRICS.json")
    p.add_argument("--bounds", type=Path, metavar="BOUNDS.json",
                   help="the ideal drive's bounds per scenario (aircraft_scenarios/baselines/"
                   "bounds.json): also each scenario's share of paper's distance to it "
                   "closed")  # fmt: skip
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--markdown", action="store_true", help="print a Markdown table")
    fmt.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.metrics import format_runs_table, load_metrics_json, runs_table
    from washout_sim.metrics.recording import recording_metrics

    docs = [
        load_metrics_json(p) if p.suffix.lower() == ".json" else recording_metrics(p)[1]
        for p in args.runs
    ]
    from washout_sim.metrics.table import load_bounds

    bounds = load_bounds(args.bounds) if args.bounds is not None else None
    table = runs_table(docs, bounds)
    if args.json:
        print(json.dumps(table, indent=2))
    else:
        print(format_runs_table(table, markdown=args.markdown))
    return c.EXIT_OK
