"""``washout-sim omct``: Objective Motion Cueing Test: frequency response of the whole
chain, Bode plots.

Drive the motion-cueing input with sines (ICAO 9625 OMCT: ten tests, 12 frequencies from 0.1
to 15.85 rad/s) through washout, limiter, kinematics, servo and cab cues; print gain, phase
and fit residual per test and write Bode PNGs. Exit 1 when a point lies outside its
--boundaries region.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--washout", default="paper", metavar="PRESET|FILE.toml")
    c.add_platform_option(p)
    p.add_argument("--tests", default="1,2,3,4,5,6,7,8,9,10", help="e.g. 1,4,9 (default all)")
    p.add_argument("--amplitudes", type=Path, metavar="A.toml", help="drive amplitudes per test")
    p.add_argument("--boundaries", type=Path, metavar="B.toml", help="criterion regions")
    p.add_argument(
        "-o", "--out-dir", type=Path, default=Path("runs/omct"), help="PNGs (default runs/omct)"
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of the tables")
    p.add_argument("--ideal-platform", action="store_true", help="take the servo model out")
    p.add_argument("--rate-hz", type=float, default=120.0, help="loop rate (default 120)")


def run(args: argparse.Namespace) -> int:
    """The handler: :func:`washout_sim.omct.command.run_omct_command`."""
    from washout_sim.omct.command import run_omct_command

    c.note_compiling()
    return run_omct_command(
        washout=args.washout, platform=args.platform, tests=args.tests,
        amplitudes=args.amplitudes, boundaries=args.boundaries, out_dir=args.out_dir,
        as_json=args.json, ideal_platform=args.ideal_platform, rate_hz=args.rate_hz,
    )  # fmt: skip
