"""``washout-sim live``: the motion side in real time on cues from a running simulator (UDP)."""

from __future__ import annotations

import argparse

from washout_sim.cli.common import (
    EXIT_FAIL,
    EXIT_OK,
    add_motion_options,
    add_send_options,
    check_rerun_mode,
    note_compiling,
    rig_failed,
    send_args,
    summary,
)

__all__ = ["add_parser", "run"]


def add_parser(sub, name: str) -> argparse.ArgumentParser:
    """The command's parser, added to ``sub`` as ``name``."""
    p = sub.add_parser(
        name,
        help="the motion side in real time on cues from a running simulator (UDP)",
        description="Receive aircraft cues over UDP (JSBSim's socket output or CSV lines), run "
        "washout, limiter, platform and servo at --rate-hz paced to the wall clock (latest "
        "sample held), optionally send each step's command to a rig, and record it all. "
        "Stale input parks the platform; Ctrl-C (or --duration) parks it, then ends.",
    )
    p.add_argument("--listen", required=True, metavar="udp://HOST:PORT", help="where cues arrive")
    p.add_argument("--input", choices=("jsbsim", "csv"), required=True, help="packet format")
    p.add_argument("--rate-hz", type=float, default=120.0, help="loop rate (default 120)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--allow-from", action="append", default=[], metavar="HOST[:PORT]",
        help="take cues only from this sender (repeatable; default: a loopback listener "
        "takes any local sender, another one pins the first sender's host)",
    )  # fmt: skip
    add_motion_options(p)
    add_send_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.realtime.live import live_run

    check_rerun_mode(args.rerun)
    note_compiling()
    res = live_run(
        args.listen,
        input_format=args.input,
        washout=args.washout,
        platform=args.platform,
        output=args.output,
        rerun=args.rerun,
        rate_hz=args.rate_hz,
        duration_s=args.duration,
        send=send_args(args),
        progress=not args.quiet,
        allow_from=args.allow_from,
    )
    summary(res)
    return EXIT_FAIL if rig_failed(res) else EXIT_OK
