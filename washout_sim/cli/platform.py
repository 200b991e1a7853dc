"""``washout-sim platform``: platform kinematics tools (ik, envelope, show).

Stewart platform tools.
"""

from __future__ import annotations

import argparse
import json
import sys

from washout_sim.cli import common as c
from washout_sim.infra.config_error import ConfigError

__all__ = ["add_arguments", "run"]


#: The tools, in the order ``--help`` lists them: name -> (help, description).
_TOOLS = {
    "ik": (
        "leg lengths for a pose",
        "Print the six leg lengths for a pose given as displacement from neutral in the base "
        "frame {B} (x forward, y right, z down): metres and degrees.",
    ),
    "envelope": (
        "single-DOF envelope",
        "Print the single-DOF excursion each way in each DOF on the guarded stroke (the "
        "limits less guard_margin_m: what the guard ever commands), and each DOF's velocity "
        "and acceleration at neutral that the leg limits allow.",
    ),
    "show": (
        "print a complete platform file to start from",
        "Print the platform (a preset or a file, resolved) as a complete platform file: every "
        "key, with its unit as a comment; loading it back gives the same platform.",
    ),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    psub = p.add_subparsers(dest="platform_command", metavar="TOOL", parser_class=c.Parser)
    tools = {
        name: psub.add_parser(name, help=help_, description=description)
        for name, (help_, description) in _TOOLS.items()
    }
    tools["ik"].add_argument(
        "--pose",
        nargs=6,
        type=float,
        required=True,
        metavar=("SURGE", "SWAY", "HEAVE", "ROLL", "PITCH", "YAW"),
        help="surge, sway, heave in m (heave + down), roll, pitch, yaw in deg",
    )
    for q in tools.values():  # after --pose: ik's help lists it first
        c.add_platform_option(q)
    tools["ik"].add_argument("--json", action="store_true", help="print JSON")
    tools["envelope"].add_argument(
        "--moog", action="store_true", help="beside the Moog 6DOF2000E's table"
    )


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim import platform as plat

    if args.platform_command is None:
        raise ConfigError("choose a tool: ik, envelope or show (see 'washout-sim platform "
                          "--help')")  # fmt: skip
    geom = plat.load_platform(args.platform)
    if args.platform_command == "show":
        from washout_sim.platform.show import platform_toml

        sys.stdout.write(platform_toml(geom))
        return c.EXIT_OK
    if args.platform_command == "ik":
        report = plat.ik_report(geom, args.pose)
        if args.json:
            print(json.dumps(report, indent=2))
        else:
            print(plat.format_ik(geom, args.pose))
        # a pose outside the stroke is a failed check, as a CI script would want to know
        return c.EXIT_OK if report["within_limits"] else c.EXIT_FAIL
    else:
        from washout_sim.platform.envelope import MOOG_6DOF2000E

        print(plat.format_envelope(geom, MOOG_6DOF2000E if args.moog else None,
                                   margin_m=geom.guard_margin_m, rates=True))  # fmt: skip
    return c.EXIT_OK
