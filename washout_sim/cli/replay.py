"""``washout-sim replay``: re-run the motion side on recorded aircraft cues (MCAP or CSV).

Run washout, limiter, kinematics, servo, perception and metrics on aircraft cues from one of
our recordings (its /aircraft/cues) or a CSV file with columns t, f_x, f_y, f_z, p, q, r [,
roll, pitch, yaw].
"""

from __future__ import annotations

import argparse
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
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
    c.add_motion_options(p)


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.run.runs import replay_cues

    opts = c.motion_options(args)
    res = replay_cues(args.input, rate_hz=args.rate_hz, preview=args.preview, **opts)
    c.summary(res)
    return c.EXIT_OK
