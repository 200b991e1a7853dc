"""``washout-sim listen``: print and record the commands a rig would receive (bench test).

Bind a UDP port and print each command packet that arrives (binary: decoded; text: as
received), optionally recording them to a CSV file. Ctrl-C, SIGTERM and SIGHUP end it as
--count does: the file keeps what was received; a listen that received nothing writes no
file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("address", metavar="udp://HOST:PORT")
    p.add_argument(
        "--format", default="binary", metavar="NAME[:key=value,...]",
        help="binary, text, or a rig format with its --send-format options: flypt, moog",
    )  # fmt: skip
    p.add_argument("-o", "--output", type=Path, metavar="OUT.csv", help="record to this file")
    p.add_argument(
        "--count", type=int, default=None, metavar="N", help="stop after N packets (N >= 1)"
    )
    p.add_argument(
        "--idle-timeout", type=float, default=None, metavar="S",
        help="stop when nothing more arrived for S seconds (S > 0, counted from the first "
        "packet)",
    )  # fmt: skip
    p.add_argument("-q", "--quiet", action="store_true", help="do not print each packet")


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.realtime.listen import listen

    res = listen(
        args.address,
        fmt=args.format,
        output=args.output,
        count=args.count,
        idle_timeout_s=args.idle_timeout,
        quiet=args.quiet,
    )
    print(f"{res.received} packets received ({res.stop})", file=sys.stderr)
    if res.output is not None:
        print(f"recorded in {res.output}", file=sys.stderr)
    elif args.output is not None:
        was = " (the existing file is left as it was)" if args.output.exists() else ""
        print(f"nothing received: {args.output} not written{was}", file=sys.stderr)
    return c.EXIT_OK
