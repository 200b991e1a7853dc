"""What several commands share: the parser class, options, the summary of a run."""

from __future__ import annotations

import argparse
import contextlib
import re
import sys
from pathlib import Path

from washout_sim.infra.config_error import ConfigError

__all__ = [
    "EXIT_FAIL",
    "EXIT_OK",
    "EXIT_USAGE",
    "Parser",
    "Version",
    "add_motion_options",
    "add_platform_option",
    "add_send_options",
    "motion_options",
    "check_input",
    "check_rerun_mode",
    "note_compiling",
    "option_named",
    "real",
    "rig_failed",
    "send_args",
    "summary",
]

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2
_NEGATIVE_NUMBER = re.compile(r"^-(?:\.?[0-9]|(?:inf|infinity|nan)$)", re.IGNORECASE)


class Parser(argparse.ArgumentParser):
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


class Version(argparse.Action):
    """``--version``, looked up only when asked for (importlib.metadata costs ~50 ms)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kw) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit", **kw)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from washout_sim import __version__

        print(f"washout-sim {__version__}")  # on stdout, as argparse's version action
        parser.exit(0)


def add_platform_option(p: argparse.ArgumentParser, help: str | None = None) -> None:
    """``--platform PRESET|FILE.toml``, the platform every motion command takes (default: the
    ``default`` preset)."""
    p.add_argument("--platform", default="default", metavar="PRESET|FILE.toml", help=help)


def add_motion_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--washout",
        default="paper",
        metavar="PRESET|FILE.toml",
        help="cueing parameters, of any algorithm (the flag keeps its historical name): a "
        "preset (paper, simona, mpc) or a TOML file (default: paper)",
    )
    add_platform_option(p, "platform geometry and limits: a preset (default) or a TOML file")
    p.add_argument("-o", "--output", type=Path, metavar="OUT.mcap", help="recording to write")
    p.add_argument(
        "--rerun",
        choices=("save", "serve", "spawn", "off"),
        default="save",
        help="Rerun logging: save an .rrd beside the MCAP (default), serve the web viewer "
        "on 127.0.0.1, spawn the native viewer, or off",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress, only the summary")


def motion_options(args: argparse.Namespace) -> dict:
    """:func:`add_motion_options`' values as the keyword arguments of a run (``fly_scenario``,
    ``replay_cues``, ``live_run``); ``--rerun spawn`` checked and the compile notice armed
    first."""
    check_rerun_mode(args.rerun)
    note_compiling()
    return {
        "washout": args.washout,
        "platform": args.platform,
        "output": args.output,
        "rerun": args.rerun,
        "progress": not args.quiet,
    }


def add_send_options(p: argparse.ArgumentParser) -> None:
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
        type=real,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="text output: leg lengths mapped from the stroke onto LO..HI (e.g. 0 4095)",
    )


_REAL = re.compile(
    r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|[-+]?(?:inf|infinity|nan)",
    re.IGNORECASE,
)


def real(text: str) -> float:
    """A number as written in C or TOML (no ``1_0``, no spaces); finiteness is checked
    where it is used, naming the option."""
    if len(text) > 64 or not _REAL.fullmatch(text):
        raise argparse.ArgumentTypeError(f"not a number: {text[:64]!r}")
    return float(text)


def send_args(args: argparse.Namespace) -> dict | None:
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


def rig_failed(res) -> bool:
    """A run whose rig got nothing is recorded, but it is no success: one line, exit 1."""
    if res.rig_failure is None:
        return False
    print(f"washout-sim: error: {res.rig_failure} (recording kept: {res.mcap})", file=sys.stderr)
    return True


def summary(res) -> None:
    from washout_sim.metrics import headline
    from washout_sim.metrics.recording import recording_metrics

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


def note_compiling() -> None:
    # on stderr at the first kernel compiled, -q or not, terminal or not (silence looks hung)
    from washout_sim.infra.compile_notice import announce_compiling

    announce_compiling()


def check_rerun_mode(mode: str) -> None:
    """``--rerun spawn`` needs a display: say so before anything runs."""
    from washout_sim.record.rerun_server import has_display

    if mode == "spawn" and not has_display():
        raise ConfigError(
            "'spawn' needs a display ($DISPLAY or $WAYLAND_DISPLAY is unset): use 'serve' "
            "(web viewer) or 'save' (.rrd file)",
            key="--rerun",
        )


def check_input(path: Path) -> Path:
    """The one check of an input file every command makes: it exists and can be read."""
    from washout_sim.infra.config_error import open_input

    with open_input(path):
        return path


@contextlib.contextmanager
def option_named(key: str):
    """Name the option in an error about its value that names no file (``--save``)."""
    try:
        yield
    except ConfigError as exc:
        if exc.key is None:
            raise ConfigError(exc.reason, file=exc.file, line=exc.line, key=key) from None
        raise
