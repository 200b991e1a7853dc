"""``washout-sim view``: open a recording in Rerun.

Open a recording (.mcap or .rrd) in Rerun with the prepared layout: the native viewer where
there is a display, otherwise the web viewer on 127.0.0.1.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from washout_sim.cli import common as c
from washout_sim.infra.config_error import ConfigError

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", type=Path, help="RECORDING.mcap or RECORDING.rrd")
    p.add_argument("--save", type=Path, metavar="OUT.rrd", help="convert to .rrd, headless")


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.infra.output_path import check_output_file
    from washout_sim.record import view

    c.check_input(args.recording)
    if args.recording.suffix not in (".mcap", ".rrd"):
        raise ConfigError("expected a .mcap or .rrd file", file=str(args.recording))
    if args.save is not None:
        with c.option_named("--save"):
            check_output_file(args.save, suffix=".rrd")
    view(args.recording, save=args.save)  # prints the web viewer's URL itself
    if args.save is not None:
        print(f"saved {args.save}")
    return c.EXIT_OK
