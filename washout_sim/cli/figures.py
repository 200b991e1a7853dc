"""``washout-sim figures``: plot recordings as PNG figures (several runs of one input overlaid).

Plot aircraft vs cab cues (raw and perceived) per axis and the tilt coordination from a
recording; the seed paper's Figures 4-6 for its level-to-climb case and 7-8 for its yaw-rate
ramp (aircraft_scenarios/paper-*.csv). Several recordings of the same input are overlaid;
recordings of different inputs are refused.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("recordings", type=Path, nargs="+", metavar="RECORDING", help="RUN.mcap ...")
    p.add_argument(
        "-o", "--out-dir", type=Path, help="directory for the PNGs (default RUN-figures/)"
    )


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.infra.output_path import check_output_dir
    from washout_sim.metrics.figures import recording_figures

    if args.out_dir is not None:
        check_output_dir(args.out_dir)
    for p in recording_figures(args.recordings, args.out_dir):
        print(p)
    return c.EXIT_OK
