"""``washout-sim fly``: fly a scenario and record it."""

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
        help="fly a scenario and record it",
        description="Fly a scenario in JSBSim with the scripted pilot, run the motion side "
        "(washout, limiter, platform) and record everything to runs/<scenario>.mcap "
        "(and .rrd).",
    )
    p.add_argument(
        "scenario",
        nargs="?",
        default="level-to-climb",
        help="bundled scenario name or a TOML file (default: level-to-climb)",
    )
    add_motion_options(p)
    p.add_argument(
        "--realtime", action="store_true", help="pace the loop to the wall clock at its rate"
    )
    add_send_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.runs import fly_scenario

    check_rerun_mode(args.rerun)
    note_compiling()
    res = fly_scenario(
        args.scenario,
        washout=args.washout,
        platform=args.platform,
        output=args.output,
        rerun=args.rerun,
        progress=not args.quiet,
        realtime=args.realtime,
        send=send_args(args),
    )
    summary(res)
    if rig_failed(res):
        return EXIT_FAIL
    # A flight the watchdog ended is kept and valid, but it is not the manoeuvre asked for.
    return EXIT_OK if res.end_kind == "completed" else EXIT_FAIL
