"""The ``washout-sim`` command: parse, call, print. Exit codes: 0 ok, 1 failed check, 2 bad input.

Bad input anywhere (scenario, washout and platform files, CSV, MCAP, command-line values)
is printed as one line ``file:line: key: reason`` with exit code 2, without a traceback
unless ``--debug`` is given.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from washout_sim.config_error import ConfigError
from washout_sim.run_failed import RunFailed

__all__ = ["main", "build_parser"]

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2
_NEGATIVE_NUMBER = re.compile(r"^-(?:\.?[0-9]|(?:inf|infinity|nan)$)", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message for bad command lines.

    Every (sub-)command takes ``--debug``, before or after its name: the default is
    suppressed, so a sub-command's parser never resets what the main parser set.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # A value such as -1e308 (``--scale-range -1e308 1e308``) is a number, not an
        # option: Python 3.11's argparse takes only -1 and -1.5 for numbers (Python 3.13
        # takes any "-digit"; this is its test, and -inf / -nan, which a check then names).
        self._negative_number_matcher = _NEGATIVE_NUMBER
        self.add_argument(
            "--debug",
            action="store_true",
            default=argparse.SUPPRESS,
            help="show tracebacks and JSBSim output",
        )

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _Version(argparse.Action):
    """``--version``, looked up only when asked for (importlib.metadata costs ~50 ms)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kw) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit", **kw)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from washout_sim import __version__

        print(f"washout-sim {__version__}")  # on stdout, as argparse's version action
        parser.exit(0)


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
    parser.add_argument("--version", action=_Version)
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
    p.add_argument(
        "--realtime", action="store_true", help="pace the loop to the wall clock at its rate"
    )
    _add_send_options(p)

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
    p.add_argument(
        "--preview",
        action="store_true",
        help="let the MPC know the recorded cues ahead over its horizon (a replay knows "
        "the future; fly does not): mpc only",
    )
    _add_motion_options(p)

    p = sub.add_parser(
        "scenarios",
        help="list the bundled scenarios; show or copy out a bundled file",
        description="List the bundled scenarios with a one-line description each. The "
        "other bundled files (the seed paper's cue CSVs, an example CSV, JSBSim's live "
        "output directive) are listed by --files; --show prints one, --copy writes it into "
        "a directory as a starting point to edit (never over an existing file).",
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument("--files", action="store_true", help="list every bundled file, with paths")
    what.add_argument(
        "--show", metavar="NAME", help="print a bundled file (a scenario name or a file name)"
    )
    what.add_argument(
        "--copy", nargs=2, metavar=("NAME", "DIR"), help="write a bundled file into DIR"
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
        description="Compute cue metrics (raw and perceived) of a recording: the "
        "cue-fidelity score first, then RMS error, correlation, gain, delay, false-cue "
        "episodes, workspace use, limiter interventions.",
    )
    p.add_argument("recording", type=Path, help="RECORDING.mcap")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")

    p = sub.add_parser(
        "compare",
        help="compare candidate metrics against a baseline (CI gate)",
        description="Compare two metrics JSON files (from 'washout-sim metrics --json'). "
        "The verdict comes first: the cue-fidelity score and its change, then the key "
        "metrics (score, perceived errors, false-cue time, limit use, interventions) that "
        "worsened beyond their tolerance. Exit 0 when none did, 1 when one did, 2 for bad "
        "input.",
    )
    p.add_argument("baseline", type=Path, help="BASELINE.json")
    p.add_argument("candidate", type=Path, help="CANDIDATE.json")
    p.add_argument(
        "--allow-different-scenarios",
        action="store_true",
        help="compare metrics of different scenarios (refused by default: bad input)",
    )
    p.add_argument("--tolerance", type=Path, metavar="FILE.toml", help="tolerances per metric")
    p.add_argument(
        "--all", action="store_true", help="list the diagnostic metrics too (they never regress)"
    )

    p = sub.add_parser(
        "figures",
        help="plot recordings as PNG figures (several runs of one input overlaid)",
        description="Plot aircraft vs cab cues (raw and perceived) per axis and the tilt "
        "coordination from a recording; the seed paper's Figures 4-6 for its level-to-climb "
        "case and 7-8 for its yaw-rate ramp (aircraft_scenarios/paper-*.csv). Several "
        "recordings of the same input are overlaid; recordings of different inputs are "
        "refused.",
    )
    p.add_argument("recordings", type=Path, nargs="+", metavar="RECORDING", help="RUN.mcap ...")
    p.add_argument(
        "-o", "--out-dir", type=Path, help="directory for the PNGs (default RUN-figures/)"
    )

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
        help="platform kinematics tools (ik, envelope, show)",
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
        description="Print the single-DOF excursion each way in each DOF on the guarded "
        "stroke (the limits less guard_margin_m: what the guard ever commands), and each "
        "DOF's velocity and acceleration at neutral that the leg limits allow.",
    )
    q.add_argument("--platform", default="default", metavar="PRESET|FILE.toml")
    q.add_argument("--moog", action="store_true", help="beside the Moog 6DOF2000E's table")
    q = psub.add_parser(
        "show",
        help="print a complete platform file to start from",
        description="Print the platform (a preset or a file, resolved) as a complete platform "
        "file: every key, with its unit as a comment; loading it back gives the same platform.",
    )
    q.add_argument("--platform", default="default", metavar="PRESET|FILE.toml")

    p = sub.add_parser(
        "table",
        help="several runs side by side, score first",
        description="One column per run (a recording or its metrics JSON): the cue-fidelity "
        "score, per-axis perceived RMS error, false-cue time, peak stroke / velocity / "
        "acceleration use, limiter interventions; then the library scores of each tuning: "
        "the geometric mean of its score's ratio to paper's on each scenario (1.0 = paper), "
        "under the design and the measured thresholds, and the mean score.",
    )
    p.add_argument("runs", type=Path, nargs="+", metavar="RUN", help="REC.mcap or METRICS.json")
    p.add_argument("--bounds", type=Path, metavar="BOUNDS.json",
                   help="the ideal drive's bounds per scenario (aircraft_scenarios/baselines/"
                   "bounds.json): also each scenario's share of paper's distance to it "
                   "closed")  # fmt: skip
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--markdown", action="store_true", help="print a Markdown table")
    fmt.add_argument("--json", action="store_true", help="print JSON")

    p = sub.add_parser(
        "omct",
        help="Objective Motion Cueing Test: frequency response of the whole chain, Bode plots",
        description="Drive the motion-cueing input with sines (ICAO 9625 OMCT: ten tests, 12 "
        "frequencies from 0.1 to 15.85 rad/s) through washout, limiter, kinematics, servo "
        "and cab cues; print gain, phase and fit residual per test and write Bode PNGs. "
        "Exit 1 when a point lies outside its --boundaries region.",
    )
    p.add_argument("--washout", default="paper", metavar="PRESET|FILE.toml")
    p.add_argument("--platform", default="default", metavar="PRESET|FILE.toml")
    p.add_argument("--tests", default="1,2,3,4,5,6,7,8,9,10", help="e.g. 1,4,9 (default all)")
    p.add_argument("--amplitudes", type=Path, metavar="A.toml", help="drive amplitudes per test")
    p.add_argument("--boundaries", type=Path, metavar="B.toml", help="criterion regions")
    p.add_argument(
        "-o", "--out-dir", type=Path, default=Path("runs/omct"), help="PNGs (default runs/omct)"
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of the tables")
    p.add_argument("--ideal-platform", action="store_true", help="take the servo model out")
    p.add_argument("--rate-hz", type=float, default=120.0, help="loop rate (default 120)")

    p = sub.add_parser(
        "tune",
        help="optimise washout parameters over the scenario library (Optuna; local or Dask)",
        description="Fly each scenario once, then search the parameters of SPACE.toml with "
        "Optuna's TPE sampler, replaying the kept aircraft cues in memory for every trial; "
        "the objective is the library fidelity score. The study is kept in --study DIR "
        "(running again resumes it), with best.toml, trials.csv and PNG figures.",
    )
    p.add_argument("space", type=Path, metavar="SPACE.toml", help="start, parameters, ranges")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="default: all bundled ones")
    p.add_argument("--trials", type=int, default=100, help="trials in the study (default 100)")
    p.add_argument("--workers", type=int, help="local processes (default: usable cores)")
    p.add_argument(
        "--force-workers", action="store_true",
        help="allow --workers above the usable cores (refused otherwise)",
    )  # fmt: skip
    p.add_argument("--dask", metavar="ADDRESS|local", help="a Dask scheduler, or a LocalCluster")
    p.add_argument("--study", type=Path, metavar="DIR", help="default runs/tune-<SPACE>")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    p.add_argument("--batch", type=int, default=8, help="trials per batch (default 8)")
    p.add_argument("--platform", default="default", metavar="PRESET|FILE.toml")
    p.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, only the summary")

    p = sub.add_parser(
        "live",
        help="the motion side in real time on cues from a running simulator (UDP)",
        description="Receive aircraft cues over UDP (JSBSim's socket output or CSV lines), run "
        "washout, limiter, platform and servo at --rate-hz paced to the wall clock (latest "
        "sample held), optionally send each step's command to a rig, and record it all. "
        "Stale input parks the platform; Ctrl-C (or --duration) parks it, then ends.",
    )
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
    _add_motion_options(p)
    _add_send_options(p)

    p = sub.add_parser(
        "listen",
        help="print and record the commands a rig would receive (bench test)",
        description="Bind a UDP port and print each command packet that arrives (binary: "
        "decoded; text: as received), optionally recording them to a CSV file. Ctrl-C, "
        "SIGTERM and SIGHUP end it as --count does: the file keeps what was received; a "
        "listen that received nothing writes no file.",
    )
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
    return parser


def _add_send_options(p: argparse.ArgumentParser) -> None:
    from washout_sim.realtime.names import send_format_help

    p.add_argument(
        "--send",
        metavar="udp://HOST:PORT|serial:///DEV?baud=N",
        help="send each step's command here (UDP, or a serial port)",
    )
    p.add_argument(
        "--send-format",
        default=None,
        metavar="NAME[:key=value,...]",
        help=f"command packets (README, Real time): {send_format_help()}",
    )
    p.add_argument(
        "--template",
        default=None,
        help="text output string: fields l1..l6 seq t x y z roll pitch yaw flags with a "
        "numeric format spec (width <= 32, precision <= 17), literal ASCII text; default "
        "'L{l1:.4f},{l2:.4f},{l3:.4f},{l4:.4f},{l5:.4f},{l6:.4f}\\n'",
    )
    p.add_argument(
        "--scale-range",
        type=_real,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="text output: leg lengths mapped from the stroke onto LO..HI (e.g. 0 4095)",
    )


_REAL = re.compile(
    r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|[-+]?(?:inf|infinity|nan)",
    re.IGNORECASE,
)


def _real(text: str) -> float:
    """A number as written in C or TOML (no ``1_0``, no spaces); finiteness is checked
    where it is used, naming the option."""
    if len(text) > 64 or not _REAL.fullmatch(text):
        raise argparse.ArgumentTypeError(f"not a number: {text[:64]!r}")
    return float(text)


def _send_args(args: argparse.Namespace) -> dict | None:
    if args.send is None:
        from washout_sim.realtime.outputs import make_output

        make_output(None, args.send_format, args.template, args.scale_range, None)
        return None
    return {
        "url": args.send,
        "fmt": args.send_format or "binary",
        "template": args.template,
        "scale_range": args.scale_range,
    }


def _rig_failed(res) -> bool:
    """A run whose rig got nothing is recorded, but it is no success: one line, exit 1."""
    if res.rig_failure is None:
        return False
    print(f"washout-sim: error: {res.rig_failure} (recording kept: {res.mcap})", file=sys.stderr)
    return True


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from washout_sim import bundled

    if args.show is not None:
        sys.stdout.write(bundled.find_bundled(args.show).read_text("utf-8"))
        return EXIT_OK
    if args.copy is not None:
        print(bundled.copy_bundled(*args.copy))
        return EXIT_OK
    files = bundled.bundled_files()
    if not files:
        raise ConfigError(bundled.nothing_found())
    if args.files:
        w = max(len(f.name) for f in files)
        for f in files:
            print(f"{f.name:<{w}}  {f}")
        return EXIT_OK
    from washout_sim.flight.scenario import list_scenarios, load_scenario

    rows = []
    for path in list_scenarios():
        sc = load_scenario(path)
        rows.append((sc.name, sc.aircraft, f"{sc.duration_s:g} s", sc.description))
    w0 = max((len(r[0]) for r in rows), default=0)
    w1 = max((len(r[1]) for r in rows), default=0)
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
    ms = res.metrics if res.metrics is not None else recording_metrics(res.mcap)[0]
    for line in headline(ms):
        print(f"  {line}")
    print(f"recording: {res.mcap}")
    if res.rrd is not None:
        print(f"rerun:     {res.rrd}")
    print(f"look at it: washout-sim view {res.rrd or res.mcap}")


def _note_compiling() -> None:
    # on stderr at the first kernel compiled, -q or not, terminal or not (silence looks hung)
    from washout_sim.compile_notice import announce_compiling

    announce_compiling()


def _check_rerun_mode(mode: str) -> None:
    """``--rerun spawn`` needs a display: say so before anything runs."""
    from washout_sim.record.rerun_server import has_display

    if mode == "spawn" and not has_display():
        raise ConfigError(
            "'spawn' needs a display ($DISPLAY or $WAYLAND_DISPLAY is unset): use 'serve' "
            "(web viewer) or 'save' (.rrd file)",
            key="--rerun",
        )


def _check_input(path: Path) -> Path:
    """The one check of an input file every command makes: it exists and can be read."""
    from washout_sim.config_error import open_input

    with open_input(path):
        return path


def _cmd_fly(args: argparse.Namespace) -> int:
    from washout_sim.runs import fly_scenario

    _check_rerun_mode(args.rerun)
    _note_compiling()
    res = fly_scenario(
        args.scenario,
        washout=args.washout,
        platform=args.platform,
        output=args.output,
        rerun=args.rerun,
        progress=not args.quiet,
        realtime=args.realtime,
        send=_send_args(args),
    )
    _summary(res)
    if _rig_failed(res):
        return EXIT_FAIL
    # A flight the watchdog ended is kept and valid, but it is not the manoeuvre asked for.
    return EXIT_OK if res.end_kind == "completed" else EXIT_FAIL


def _cmd_replay(args: argparse.Namespace) -> int:
    from washout_sim.runs import replay_cues

    _check_rerun_mode(args.rerun)
    _note_compiling()
    res = replay_cues(
        args.input,
        washout=args.washout,
        platform=args.platform,
        output=args.output,
        rerun=args.rerun,
        rate_hz=args.rate_hz,
        progress=not args.quiet,
        preview=args.preview,
    )
    _summary(res)
    return EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from washout_sim.output_path import check_output_file
    from washout_sim.record import view

    _check_input(args.recording)
    if args.recording.suffix not in (".mcap", ".rrd"):
        raise ConfigError("expected a .mcap or .rrd file", file=str(args.recording))
    if args.save is not None:
        with _option_named("--save"):
            check_output_file(args.save, suffix=".rrd")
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
        from washout_sim.metrics import format_metrics_table, headline

        print("\n".join(headline(ms)))  # the score first
        print()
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
    from washout_sim.metrics.compare import check_same_scenario

    base = load_metrics_json(args.baseline)
    cand = load_metrics_json(args.candidate)
    if not args.allow_different_scenarios:
        check_same_scenario(base, cand, file=str(args.candidate))
    tol = load_tolerances(args.tolerance) if args.tolerance else default_tolerances()
    c = compare(base, cand, tol)
    print(format_comparison(c, diagnostics=args.all))
    if c.regressions:
        names = ", ".join(c.regressions)
        print(f"REGRESSED: {names}", file=sys.stderr)
        return EXIT_FAIL
    return EXIT_OK


def _cmd_figures(args: argparse.Namespace) -> int:
    from washout_sim.figures import recording_figures
    from washout_sim.output_path import check_output_dir

    if args.out_dir is not None:
        check_output_dir(args.out_dir)
    for p in recording_figures(args.recordings, args.out_dir):
        print(p)
    return EXIT_OK


def _cmd_recover(args: argparse.Namespace) -> int:
    from washout_sim.output_path import check_output_file
    from washout_sim.record import recover
    from washout_sim.record.recover import find_broken

    if args.output.exists():
        raise ConfigError("exists; not overwritten (choose another name)", file=str(args.output))
    broken = _check_input(find_broken(args.broken))
    check_output_file(args.output, suffix=".mcap")
    if broken.resolve() == args.output.resolve():
        raise ConfigError("output would overwrite the input", file=str(args.output))
    if broken != args.broken:
        print(f"reading {broken} (what the run writing {args.broken} left)", file=sys.stderr)
    rep = recover(broken, args.output)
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
        raise ConfigError("choose a tool: ik, envelope or show (see 'washout-sim platform "
                          "--help')")  # fmt: skip
    geom = plat.load_platform(args.platform)
    if args.platform_command == "show":
        from washout_sim.platform.show import platform_toml

        sys.stdout.write(platform_toml(geom))
        return EXIT_OK
    if args.platform_command == "ik":
        report = plat.ik_report(geom, args.pose)
        if args.json:
            print(json.dumps(report, indent=2))
        else:
            print(plat.format_ik(geom, args.pose))
        # a pose outside the stroke is a failed check, as a CI script would want to know
        return EXIT_OK if report["within_limits"] else EXIT_FAIL
    else:
        from washout_sim.platform.envelope import MOOG_6DOF2000E

        print(plat.format_envelope(geom, MOOG_6DOF2000E if args.moog else None,
                                   margin_m=geom.guard_margin_m, rates=True))  # fmt: skip
    return EXIT_OK


def _cmd_table(args: argparse.Namespace) -> int:
    from washout_sim.metrics import format_runs_table, load_metrics_json, runs_table
    from washout_sim.runs import recording_metrics

    docs = [
        load_metrics_json(p) if p.suffix.lower() == ".json" else recording_metrics(p)[1]
        for p in args.runs
    ]
    from washout_sim.metrics.table import load_bounds

    bounds = load_bounds(args.bounds) if args.bounds is not None else None
    table = runs_table(docs, bounds)
    if args.json:
        print(json.dumps(table, indent=2))
    else:
        print(format_runs_table(table, markdown=args.markdown))
    return EXIT_OK


@contextlib.contextmanager
def _option_named(key: str):
    """Name the option in an error about its value that names no file (``--save``)."""
    try:
        yield
    except ConfigError as exc:
        if exc.key is None:
            raise ConfigError(exc.reason, file=exc.file, line=exc.line, key=key) from None
        raise


def _cmd_omct(args: argparse.Namespace) -> int:
    import math

    from washout_sim import omct
    from washout_sim.omct.catalogue import parse_test_list
    from washout_sim.omct.report import format_results, inside, results_json
    from washout_sim.output_path import check_output_dir
    from washout_sim.platform import load_platform
    from washout_sim.washout import load_washout

    try:
        tests = parse_test_list(args.tests)
    except ValueError as exc:
        raise ConfigError(str(exc), key="--tests") from None
    if not (math.isfinite(args.rate_hz) and 10.0 <= args.rate_hz <= 1000.0):
        raise ConfigError(f"must be within 10..1000 Hz, got {args.rate_hz:g}", key="--rate-hz")
    wp, geom = load_washout(args.washout), load_platform(args.platform)
    amps = omct.load_amplitudes(args.amplitudes) if args.amplitudes else None
    bounds = omct.load_boundaries(args.boundaries) if args.boundaries else {}
    check_output_dir(args.out_dir)
    _note_compiling()
    res = omct.run_omct(
        wp, geom, tests=tests, amplitudes=amps, rate_hz=args.rate_hz,
        ideal_platform=args.ideal_platform,
    )  # fmt: skip
    from washout_sim.omct.bode import bode_figures

    title = f"{wp.algorithm} {args.washout}, platform {args.platform}"
    paths = bode_figures(res, args.out_dir, boundaries=bounds, title=title)
    if args.json:
        doc = results_json(
            res, washout=wp, geometry=geom, rate_hz=args.rate_hz,
            ideal_platform=args.ideal_platform, boundaries=bounds,
        )  # fmt: skip
        print(json.dumps(doc, indent=2))
    else:
        print(format_results(res, bounds), end="")
        for path in paths:
            print(f"bode: {path}")
    outside = [
        f"{r.test.number}@{p.omega_rad_s:.3g}"
        for r in res
        for i, p in enumerate(r.points)
        if inside(p, bounds.get(r.test.number), i) is False
    ]
    if outside:
        print(f"OUTSIDE BOUNDARIES: {', '.join(outside)}", file=sys.stderr)
        return EXIT_FAIL
    return EXIT_OK


def _cmd_tune(args: argparse.Namespace) -> int:
    from washout_sim.tune.command import run_tune

    _note_compiling()
    return run_tune(
        _check_input(args.space), scenarios=args.scenarios, trials=args.trials,
        workers=args.workers, dask=args.dask, study_dir=args.study, seed=args.seed,
        batch=args.batch, platform=args.platform, quiet=args.quiet,
        figures=not args.no_figures, force_workers=args.force_workers,
    )  # fmt: skip


def _cmd_live(args: argparse.Namespace) -> int:
    from washout_sim.realtime.live import live_run

    _check_rerun_mode(args.rerun)
    if args.rig is not None:
        from washout_sim.realtime.rig.profile import live_options

        opts = live_options(args, build_parser().parse_args(["live"]))
        print(f"rig: {opts['rig'].name} ({args.rig})", file=sys.stderr, flush=True)
    else:
        for key, v in (("--listen", args.listen), ("--input", args.input)):
            if v is None:
                raise ConfigError("is required (or give a rig profile, --rig RIG.toml)", key=key)
        opts = {
            "listen_url": args.listen, "input_format": args.input, "washout": args.washout,
            "platform": args.platform, "rate_hz": args.rate_hz, "send": _send_args(args),
        }  # fmt: skip
    _note_compiling()
    res = live_run(
        output=args.output,
        rerun=args.rerun,
        duration_s=args.duration,
        progress=not args.quiet,
        allow_from=args.allow_from,
        **opts,
    )
    _summary(res)
    return EXIT_FAIL if _rig_failed(res) else EXIT_OK


def _cmd_listen(args: argparse.Namespace) -> int:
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
    "table": _cmd_table,
    "omct": _cmd_omct,
    "tune": _cmd_tune,
    "live": _cmd_live,
    "listen": _cmd_listen,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``washout-sim``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    logging.basicConfig(
        level=logging.DEBUG if debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:  # bad input anywhere, unreadable recordings included
        _report(exc, debug)
        return EXIT_USAGE  # bad input is 2 with or without --debug
    except RunFailed as exc:  # a full disk, a lost motion process: the reason says what is kept
        _report(exc, debug)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("washout-sim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `washout-sim metrics X | head`: the reader left
        _drop_stdout()
        return EXIT_OK


def _report(exc: Exception, debug: bool) -> None:
    """The one-line error of a failed command; ``--debug`` adds the traceback before it."""
    if debug:
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
    print(f"washout-sim: error: {exc}", file=sys.stderr)


def _drop_stdout() -> None:
    """Point stdout at the null device once its reader has gone.

    Python's recipe for SIGPIPE (the ``signal`` module's docs, "Note on SIGPIPE"): what is
    still buffered, and any flush at exit, then goes nowhere instead of raising again.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def run() -> int:
    """The ``washout-sim`` console script: :func:`main`, then a quick way out.

    Every file is closed and stdio flushed by then (and atexit handlers still run); what
    the interpreter's shutdown would still spend is the cyclic garbage collector walking
    every object numba built (about 0.4 s after a ``fly``), to free memory the process is
    about to give back anyway. Freezing them first skips that walk.
    """
    import gc

    code = main()
    try:
        sys.stdout.flush()
    except BrokenPipeError:  # the reader left after the last write: the buffer is dropped
        _drop_stdout()
    sys.stderr.flush()
    gc.freeze()
    return code
