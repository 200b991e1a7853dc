"""``washout-sim fly``: fly a scenario and record it.

Fly a scenario in JSBSim with the scripted pilot, run the motion side (washout, limiter,
platform) and record everything to runs/<scenario>.mcap (and .rrd).
"""

from __future__ import annotations

import argparse

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        nargs="?",
        default="level-to-climb",
        help="bundled scenario name or a TOML file (default: level-to-climb)",
    )
    c.add_motion_options(p)
    p.add_argument(
        "--realtime", action="store_true", help="pace the loop to the wall clock at its rate"
    )
    c.add_send_options(p)


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.infra.config_error import ConfigError
    from washout_sim.run.runs import fly_scenario

    opts = c.motion_options(args)
    send = c.send_args(args)
    if send is not None and not args.realtime:
        raise ConfigError("needs --realtime", key="--send")
    pacing = None
    if args.realtime:
        from washout_sim.realtime.paced import Pacing

        pacing = Pacing(send)
    res = fly_scenario(args.scenario, pacing=pacing, single_run=True, **opts)
    c.summary(res)
    if c.rig_failed(res):
        return c.EXIT_FAIL
    # A flight the watchdog ended is kept and valid, but it is not the manoeuvre asked for.
    return c.EXIT_OK if res.end_kind == "completed" else c.EXIT_FAIL
