"""``washout-sim live``: the motion side in real time on cues from a running simulator (UDP).

Receive aircraft cues over UDP (JSBSim's socket output or CSV lines), run washout, limiter,
platform and servo at --rate-hz paced to the wall clock (latest sample held), optionally
send each step's command to a rig, and record it all. Stale input parks the platform; Ctrl-C
(or --duration) parks it, then ends.
"""

from __future__ import annotations

import argparse

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--listen", required=True, metavar="udp://HOST:PORT", help="where cues arrive")
    p.add_argument("--input", choices=("jsbsim", "csv"), required=True, help="packet format")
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

    opts = c.motion_options(args)
    res = live_run(
        args.listen, input_format=args.input, rate_hz=args.rate_hz, duration_s=args.duration,
        send=c.send_args(args), allow_from=args.allow_from, **opts,
    )  # fmt: skip
    c.summary(res)
    return c.EXIT_FAIL if c.rig_failed(res) else c.EXIT_OK
