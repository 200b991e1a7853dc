"""The ``washout-sim`` command: parse, call, print. Exit codes: 0 ok, 1 failed check, 2 bad input.

Bad input anywhere (scenario, washout and platform files, CSV, MCAP, command-line values)
is printed as one line ``file:line: key: reason`` with exit code 2, without a traceback
unless ``--debug`` is given.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from washout_sim import __version__
from washout_sim.config_error import ConfigError
from washout_sim.run_failed import RunFailed

__all__ = ["main", "build_parser"]

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message for bad command lines."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _add_motion_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--washout",
        default="paper",
        metavar="PRESET|FILE.toml",
        help="washout parameters: a preset (paper, simona) or a TOML file (default: paper)",
    )
    p.add_argument(
        "--platform",
        default="default",
        metavar="PRESET|FILE.toml",
        help="platform geometry and limits: a preset (default) or a TOML file",
    )
    p.add_argument("-o", "--output", type=Path, metavar="OUT.mcap", help="recording to write")
    p.add_argument(
        "--rerun",
        choices=("save", "serve", "spawn", "off"),
        default="save",
        help="Rerun logging: save an .rrd beside the MCAP (default), serve the web viewer "
        "on 127.0.0.1, spawn the native viewer, or off",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, only the summary")


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser (exposed for tests and documentation)."""
    parser = _Parser(
        prog="washout-sim",
        description="Motion cueing for flight simulators: fly scripted manoeuvres in JSBSim, "
        "drive a 6-DOF Stewart platform through a washout algorithm within its limits, and "
        "record everything to MCAP and Rerun.",
        epilog="Run 'washout-sim COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"washout-sim {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and JSBSim output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser(
        "fly",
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
    _add_motion_options(p)

    p = sub.add_parser(
        "replay",
        help="re-run the motion side on recorded aircraft cues (MCAP or CSV)",
        description="Run washout, limiter, kinematics, servo, perception and metrics on "
        "aircraft cues from one of our recordings (its /aircraft/cues) or a CSV file with "
        "columns t, f_x, f_y, f_z, p, q, r [, roll, pitch, yaw].",
    )
    p.add_argument("input", type=Path, help="RECORDING.mcap or CUES.csv")
    p.add_argument(
        "--rate-hz",
        type=float,
        default=None,
        help="loop rate; CSV input is resampled to it (default: the recording's, or 120)",
    )
    _add_motion_options(p)

    p = sub.add_parser(
        "scenarios",
        help="list the bundled scenarios",
        description="List the bundled scenarios with a one-line description each.",
    )

    p = sub.add_parser(
        "view",
        help="open a recording in Rerun",
        description="Open a recording (.mcap or .rrd) in Rerun with the prepared layout: the "
        "native viewer where there is a display, otherwise the web viewer on 127.0.0.1.",
    )
    p.add_argument("recording", type=Path, help="RECORDING.mcap or RECORDING.rrd")
    p.add_argument("--save", type=Path, metavar="OUT.rrd", help="convert to .rrd, headless")

    p = sub.add_parser(
        "metrics",
        help="cue metrics of a recording",
        description="Compute cue metrics (raw and perceived) of a recording: RMS error, "
        "correlation, gain, delay, false cues, workspace use, limiter interventions.",
    )
    p.add_argument("recording", type=Path, help="RECORDING.mcap")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")

    p = sub.add_parser(
        "compare",
        help="compare candidate metrics against a baseline (CI gate)",
        description="Compare two metrics JSON files (from 'washout-sim metrics --json'). "
        "Exit 0 when nothing regressed beyond its tolerance, 1 when something did, 2 for "
        "bad input.",
    )
    p.add_argument("baseline", type=Path, help="BASELINE.json")
    p.add_argument("candidate", type=Path, help="CANDIDATE.json")
    p.add_argument("--tolerance", type=Path, metavar="FILE.toml", help="tolerances per metric")

    p = sub.add_parser(
        "figures",
        help="plot a recording as PNG figures",
        description="Plot aircraft vs cab cues (raw and perceived) per axis, and the seed "
        "paper's Figures 4-8, from a recording.",
    )
    p.add_argument("recording", type=Path, help="RECORDING.mcap")
    p.add_argument("-o", "--out-dir", type=Path, help="directory for the PNGs")

    p = sub.add_parser(
        "recover",
        help="rewrite what a killed run left into a valid MCAP file",
        description="Read a partial recording (what a killed run left, *.partial) and write "
        "every complete message into a valid MCAP file.",
    )
    p.add_argument("broken", type=Path, help="BROKEN.mcap (or .partial)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FIXED.mcap")

    p = sub.add_parser(
        "platform",
        help="platform kinematics tools (ik, envelope)",
        description="Stewart platform tools.",
    )
    psub = p.add_subparsers(dest="platform_command", metavar="TOOL", parser_class=_Parser)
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
    return parser


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from washout_sim.flight.scenario import list_scenarios, load_scenario

    rows = []
    for path in list_scenarios():
        sc = load_scenario(path)
        rows.append((sc.name, sc.aircraft, f"{sc.duration_s:g} s", sc.description))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    for name, ac, dur, desc in rows:
        print(f"{name:<{w0}}  {ac:<{w1}}  {dur:>5}  {desc}")
    return EXIT_OK


def _summary(res) -> None:
    from washout_sim.metrics import headline
    from washout_sim.runs import recording_metrics

    status = "completed" if res.end_kind == "completed" else f"ended early: {res.end_message}"
    print(f"{res.steps} steps in {res.wall_s:.1f} s ({status})")
    if res.end_kind not in ("completed",):
        print(f"  watchdog: {res.end_kind}: {res.end_message}")
    for note in res.notes:
        print(f"  {note}")
    ms, _ = recording_metrics(res.mcap)
    for line in headline(ms):
        print(f"  {line}")
    print(f"recording: {res.mcap}")
    if res.rrd is not None:
        print(f"rerun:     {res.rrd}")
    print(f"look at it: washout-sim view {res.rrd or res.mcap}")


def _note_compiling(quiet: bool) -> None:
    from washout_sim._jit import CACHE_DIR, cache_is_cold

    if not quiet and sys.stderr.isatty() and cache_is_cold():
        print(
            f"compiling the loop's kernels into {CACHE_DIR} (once per install, ~30 s)",
            file=sys.stderr,
        )


def _cmd_fly(args: argparse.Namespace) -> int:
    from washout_sim.runs import fly_scenario

    _note_compiling(args.quiet)
    res = fly_scenario(
        args.scenario,
        washout=args.washout,
        platform=args.platform,
        output=args.output,
        rerun=args.rerun,
        progress=not args.quiet,
    )
    _summary(res)
    # A flight the watchdog ended is kept and valid, but it is not the manoeuvre asked for.
    return EXIT_OK if res.end_kind == "completed" else EXIT_FAIL


def _cmd_replay(args: argparse.Namespace) -> int:
    from washout_sim.runs import replay_cues

    _note_compiling(args.quiet)
    res = replay_cues(
        args.input,
        washout=args.washout,
        platform=args.platform,
        output=args.output,
        rerun=args.rerun,
        rate_hz=args.rate_hz,
        progress=not args.quiet,
    )
    _summary(res)
    return EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from washout_sim.record import view

    if not args.recording.exists():
        raise ConfigError("file not found", file=str(args.recording))
    if args.recording.suffix not in (".mcap", ".rrd"):
        raise ConfigError("expected a .mcap or .rrd file", file=str(args.recording))
    if args.save is not None and args.save.suffix != ".rrd":
        raise ConfigError("--save needs a .rrd file name", file=str(args.save))
    view(args.recording, save=args.save)  # prints the web viewer's URL itself
    if args.save is not None:
        print(f"saved {args.save}")
    return EXIT_OK


def _cmd_metrics(args: argparse.Namespace) -> int:
    from washout_sim.runs import recording_metrics

    ms, doc = recording_metrics(args.recording)
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        from washout_sim.metrics import format_metrics_table

        print(format_metrics_table(ms))
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    from washout_sim.metrics import (
        compare,
        default_tolerances,
        format_comparison,
        load_metrics_json,
        load_tolerances,
    )

    base = load_metrics_json(args.baseline)
    cand = load_metrics_json(args.candidate)
    tol = load_tolerances(args.tolerance) if args.tolerance else default_tolerances()
    c = compare(base, cand, tol)
    print(format_comparison(c))
    if c.regressions:
        names = ", ".join(c.regressions)
        print(f"REGRESSED: {names}", file=sys.stderr)
        return EXIT_FAIL
    return EXIT_OK


def _cmd_figures(args: argparse.Namespace) -> int:
    from washout_sim.runs import recording_figures

    for p in recording_figures(args.recording, args.out_dir):
        print(p)
    return EXIT_OK


def _cmd_recover(args: argparse.Namespace) -> int:
    from washout_sim.record import recover

    if args.output.exists():
        raise ConfigError("exists; not overwritten (choose another name)", file=str(args.output))
    if not args.broken.exists():
        raise ConfigError("file not found", file=str(args.broken))
    rep = recover(args.broken, args.output)
    upto = (
        "no messages" if rep.last_time_ns is None else f"up to t = {rep.last_time_ns / 1e9:.3f} s"
    )
    print(
        f"recovered {rep.messages_kept} messages on {rep.channels} channels ({upto}) "
        f"into {args.output}"
    )
    return EXIT_OK


def _cmd_platform(args: argparse.Namespace) -> int:
    from washout_sim import platform as plat

    if args.platform_command is None:
        raise ConfigError("choose a tool: ik or envelope (see 'washout-sim platform --help')")
    geom = plat.load_platform(args.platform)
    if args.platform_command == "ik":
        if args.json:
            print(json.dumps(plat.ik_report(geom, args.pose), indent=2))
        else:
            print(plat.format_ik(geom, args.pose))
    else:
        print(plat.format_envelope(geom))
    return EXIT_OK


COMMANDS = {
    "fly": _cmd_fly,
    "replay": _cmd_replay,
    "scenarios": _cmd_scenarios,
    "view": _cmd_view,
    "metrics": _cmd_metrics,
    "compare": _cmd_compare,
    "figures": _cmd_figures,
    "recover": _cmd_recover,
    "platform": _cmd_platform,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``washout-sim``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:  # bad input anywhere, unreadable recordings included
        if args.debug:
            raise
        print(f"washout-sim: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except RunFailed as exc:  # a full disk, a lost motion process: the reason says what is kept
        if args.debug:
            raise
        print(f"washout-sim: error: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("washout-sim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `washout-sim metrics X | head`: the reader left
        sys.stdout = None  # type: ignore[assignment]  # nothing more to flush at exit
        return EXIT_OK
