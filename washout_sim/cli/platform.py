"""``washout-sim platform``: platform kinematics tools (ik, envelope)."""

from __future__ import annotations

import argparse
import json

from washout_sim.cli.common import (
    EXIT_FAIL,
    EXIT_OK,
    Parser,
)
from washout_sim.infra.config_error import ConfigError

__all__ = ["add_parser", "run"]


def add_parser(sub, name: str) -> argparse.ArgumentParser:
    """The command's parser, added to ``sub`` as ``name``."""
    p = sub.add_parser(
        name,
        help="platform kinematics tools (ik, envelope)",
        description="Stewart platform tools.",
    )
    psub = p.add_subparsers(dest="platform_command", metavar="TOOL", parser_class=Parser)
    q = psub.add_parser(
        "ik",
        help="leg lengths for a pose",
        description="Print the six leg lengths for a pose given as displacement from "
        "neutral in the base frame {B} (x forward, y right, z down): metres and degrees.",
    )
    q.add_argument(
        "--pose",
        nargs=6,
        type=float,
        required=True,
        metavar=("SURGE", "SWAY", "HEAVE", "ROLL", "PITCH", "YAW"),
        help="surge, sway, heave in m (heave + down), roll, pitch, yaw in deg",
    )
    q.add_argument("--platform", default="default", metavar="PRESET|FILE.toml")
    q.add_argument("--json", action="store_true", help="print JSON")
    q = psub.add_parser(
        "envelope",
        help="single-DOF envelope",
        description="Print the single-DOF excursion each way in each DOF, from the stroke "
        "limits, beside the Moog 6DOF2000E reference.",
    )
    q.add_argument("--platform", default="default", metavar="PRESET|FILE.toml")
    return p


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim import platform as plat

    if args.platform_command is None:
        raise ConfigError("choose a tool: ik or envelope (see 'washout-sim platform --help')")
    geom = plat.load_platform(args.platform)
    if args.platform_command == "ik":
        report = plat.ik_report(geom, args.pose)
        if args.json:
            print(json.dumps(report, indent=2))
        else:
            print(plat.format_ik(geom, args.pose))
        # a pose outside the stroke is a failed check, as a CI script would want to know
        return EXIT_OK if report["within_limits"] else EXIT_FAIL
    else:
        print(plat.format_envelope(geom))
    return EXIT_OK
