"""The ``washout-sim`` command: parse, call, print. Exit codes: 0 ok, 1 failed check, 2 bad input.

Bad input anywhere (scenario, washout and platform files, CSV, MCAP, command-line values)
is printed as one line ``file:line: key: reason`` with exit code 2, without a traceback
unless ``--debug`` is given.

One module per command (:data:`COMMANDS`, one line each): its docstring (the line
``washout-sim --help`` shows after ``: ``, then the command's description),
``add_arguments(parser)`` and its handler, ``run(args) -> exit code``, which calls the
library and prints what it returns. Only the chosen command's module is
imported (start-up time: ``fly`` must not pay for ``tune``'s imports); ``--help``
imports them all, each light: the library is imported inside the handlers.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from washout_sim.cli.common import EXIT_FAIL, EXIT_OK, EXIT_USAGE, Parser, Version
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.run_failed import RunFailed

__all__ = ["COMMANDS", "main", "build_parser", "run"]

#: Command name -> its module (in ``washout-sim --help``'s order).
COMMANDS: dict[str, str] = {
    "fly": "washout_sim.cli.fly",
    "replay": "washout_sim.cli.replay",
    "scenarios": "washout_sim.cli.scenarios",
    "view": "washout_sim.cli.view",
    "metrics": "washout_sim.cli.metrics",
    "compare": "washout_sim.cli.compare",
    "figures": "washout_sim.cli.figures",
    "recover": "washout_sim.cli.recover",
    "platform": "washout_sim.cli.platform",
    "table": "washout_sim.cli.table",
    "omct": "washout_sim.cli.omct",
    "tune": "washout_sim.cli.tune",
    "live": "washout_sim.cli.live",
    "listen": "washout_sim.cli.listen",
}


def _chosen(argv: Sequence[str]) -> str | None:
    """The command named on the command line (its first word that is not an option)."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The command-line parser: every command's, or (``only``) one command's in full.

    Parameters
    ----------
    only : str, optional
        A command name: only its module is imported and its parser built; the other
        commands are still known by name (``--help`` of the whole lists them all).
    """
    parser = Parser(
        prog="washout-sim",
        description="Motion cueing for flight simulators: fly scripted manoeuvres in JSBSim, "
        "drive a 6-DOF Stewart platform through a washout algorithm within its limits, and "
        "record everything to MCAP and Rerun.",
        epilog="Run 'washout-sim COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action=Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name, module in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name)  # known by name; not the chosen one
            continue
        cmd = importlib.import_module(module)
        summary, _, description = cmd.__doc__.partition("\n\n")
        help_line = " ".join(summary.split()).partition(": ")[2].removesuffix(".")
        p = sub.add_parser(name, help=help_line, description=" ".join(description.split()))
        cmd.add_arguments(p)
        p.set_defaults(handler=cmd.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``washout-sim``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_chosen(argv))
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
        return args.handler(args)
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


def _one_blas_thread() -> None:
    """Numpy's OpenBLAS with one thread, unless the environment says otherwise.

    Loading OpenBLAS starts a thread per core and gives each its buffers: 65 ms of every
    command's numpy import on the 2-core VM (82 ms against 147), before ``fly`` can fork
    its motion process. No command multiplies matrices large enough to gain from threads
    (the MPC's are 80 wide, and threaded OpenBLAS delayed its steps, README, Coupled MPC);
    ``tune``'s workers, which inherit it, each take a core of their own. Set
    ``OPENBLAS_NUM_THREADS`` to choose otherwise; the Python API leaves it alone.
    """
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def run() -> int:
    """The ``washout-sim`` console script: :func:`main`, then a quick way out.

    Every file is closed and stdio flushed by then (and atexit handlers still run); what
    the interpreter's shutdown would still spend is the cyclic garbage collector walking
    every object numba built (about 0.4 s after a ``fly``), to free memory the process is
    about to give back anyway. Freezing them first skips that walk.
    """
    import gc

    _one_blas_thread()
    code = main()
    try:
        sys.stdout.flush()
    except BrokenPipeError:  # the reader left after the last write: the buffer is dropped
        _drop_stdout()
    sys.stderr.flush()
    gc.freeze()
    return code
