"""``washout-sim recover``: rewrite what a killed run left into a valid MCAP file.

Read a partial recording (what a killed run left, *.partial) and write every complete
message into a valid MCAP file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from washout_sim.cli import common as c
from washout_sim.infra.config_error import ConfigError

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("broken", type=Path, help="BROKEN.mcap (or .partial)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FIXED.mcap")


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.infra.output_path import check_output_file
    from washout_sim.record import recover
    from washout_sim.record.recover import find_broken

    if args.output.exists():
        raise ConfigError("exists; not overwritten (choose another name)", file=str(args.output))
    broken = c.check_input(find_broken(args.broken))
    check_output_file(args.output, suffix=".mcap")
    if broken.resolve() == args.output.resolve():
        raise ConfigError("output would overwrite the input", file=str(args.output))
    if broken != args.broken:
        print(f"reading {broken} (what the run writing {args.broken} left)", file=sys.stderr)
    rep = recover(broken, args.output)
    upto = (
        "no messages" if rep.last_time_ns is None else f"up to t = {rep.last_time_ns / 1e9:.3f} s"
    )
    print(
        f"recovered {rep.messages_kept} messages on {rep.channels} channels ({upto}) "
        f"into {args.output}"
    )
    return c.EXIT_OK
