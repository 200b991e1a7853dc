"""``washout-sim live``: the motion side in real time on cues from a running simulator (UDP).

Receive aircraft cues over UDP (JSBSim's socket output or CSV lines), run washout, limiter,
platform and servo at --rate-hz paced to the wall clock (latest sample held), optionally
send each step's command to a rig, and record it all. Stale input parks the platform; Ctrl-C
(or --duration) parks it, then ends.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from washout_sim.cli import common as c
from washout_sim.infra.config_error import ConfigError

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--listen", metavar="udp://HOST:PORT", help="where cues arrive")
    from washout_sim.realtime.names import INPUT_FORMATS, input_help

    p.add_argument("--input", choices=tuple(INPUT_FORMATS),
                   help=f"packet format: {input_help()}")  # fmt: skip
    p.add_argument(
        "--rig", type=Path, metavar="RIG.toml",
        help="a rig profile: platform, output, input and cueing in one file (README, Real "
        "time: rig profiles); --platform, --washout, --rate-hz given here override it",
    )  # fmt: skip
    p.add_argument("--rate-hz", type=float, default=120.0, help="loop rate (default 120)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--allow-from", action="append", default=[], metavar="HOST[:PORT]",
        help="take cues only from this sender (repeatable; default: a loopback listener "
        "takes any local sender, another one pins the first sender's host)",
    )  # fmt: skip
    c.add_motion_options(p)
    c.add_send_options(p)


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.realtime.live import live_run

    c.check_rerun_mode(args.rerun)
    if args.rig is not None:
        from washout_sim.cli import build_parser
        from washout_sim.realtime.rig.profile import live_options

        opts = live_options(args, build_parser("live").parse_args(["live"]))
        print(f"rig: {opts['rig'].name} ({args.rig})", file=sys.stderr, flush=True)
    else:
        for key, v in (("--listen", args.listen), ("--input", args.input)):
            if v is None:
                raise ConfigError("is required (or give a rig profile, --rig RIG.toml)", key=key)
        opts = {
            "listen_url": args.listen, "input_format": args.input, "washout": args.washout,
            "platform": args.platform, "rate_hz": args.rate_hz, "send": c.send_args(args),
        }  # fmt: skip
    c.note_compiling()
    res = live_run(
        output=args.output, rerun=args.rerun, duration_s=args.duration,
        progress=not args.quiet, allow_from=args.allow_from, **opts,
    )  # fmt: skip
    c.summary(res)
    return c.EXIT_FAIL if c.rig_failed(res) else c.EXIT_OK
