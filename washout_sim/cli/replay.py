"""``washout-sim replay``: re-run the motion side on recorded aircraft cues (MCAP or CSV)."""

from __future__ import annotations

import argparse
from pathlib import Path

from washout_sim.cli.common import (
    EXIT_OK,
    add_motion_options,
    check_rerun_mode,
    note_compiling,
    summary,
)

__all__ = ["add_parser", "run"]


def add_parser(sub, name: str) -> argparse.ArgumentParser:
    """The command's parser, added to ``sub`` as ``name``."""
    p = sub.add_parser(
        name,
        help="re-run the motion side on recorded aircraft cues (MCAP or CSV)",
        description="Run washout, limiter, kinematics, servo, perception and metrics on "
        "aircraft cues from one of our recordings (its /aircraft/cues) or a CSV file with "
        "columns t, f_x, f_y, f_z, p, q, r [, roll, pitch, yaw].",
    )
    p.add_argument("input", type=Path, help="RECORDING.mcap or CUES.csv")
    p.add_argument(
        "--rate-hz",
        type=float,
        default=None,
        help="loop rate; CSV input is resampled to it (default: the recording's, or 120)",
    )
    p.add_argument(
        "--preview",
        action="store_true",
        help="let the MPC know the recorded cues ahead over its horizon (a replay knows "
        "the future; fly does not): mpc only",
    )
    add_motion_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.runs import replay_cues

    check_rerun_mode(args.rerun)
    note_compiling()
    res = replay_cues(
        args.input,
        washout=args.washout,
        platform=args.platform,
        output=args.output,
        rerun=args.rerun,
        rate_hz=args.rate_hz,
        progress=not args.quiet,
        preview=args.preview,
    )
    summary(res)
    return EXIT_OK
