"""``washout-sim scenarios``: list the bundled scenarios; show or copy out a bundled file.

List the bundled scenarios with a one-line description each. The other bundled files (the
seed paper's cue CSVs, an example CSV, JSBSim's live output directive) are listed by
--files; --show prints one, --copy writes it into a directory as a starting point to edit
(never over an existing file).
"""

from __future__ import annotations

import argparse
import sys

from washout_sim.cli import common as c
from washout_sim.infra.config_error import ConfigError

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    what = p.add_mutually_exclusive_group()
    what.add_argument("--files", action="store_true", help="list every bundled file, with paths")
    what.add_argument(
        "--show", metavar="NAME", help="print a bundled file (a scenario name or a file name)"
    )
    what.add_argument(
        "--copy", nargs=2, metavar=("NAME", "DIR"), help="write a bundled file into DIR"
    )


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.infra import bundled

    if args.show is not None:
        sys.stdout.write(bundled.find_bundled(args.show).read_text("utf-8"))
        return c.EXIT_OK
    if args.copy is not None:
        print(bundled.copy_bundled(*args.copy))
        return c.EXIT_OK
    files = bundled.bundled_files()
    if not files:
        raise ConfigError(bundled.nothing_found())
    if args.files:
        w = max(len(f.name) for f in files)
        for f in files:
            print(f"{f.name:<{w}}  {f}")
        return c.EXIT_OK
    from washout_sim.flight.scenario import list_scenarios, load_scenario

    rows = []
    for path in list_scenarios():
        sc = load_scenario(path)
        rows.append((sc.name, sc.aircraft, f"{sc.duration_s:g} s", sc.description))
    w0 = max((len(r[0]) for r in rows), default=0)
    w1 = max((len(r[1]) for r in rows), default=0)
    for name, ac, dur, desc in rows:
        print(f"{name:<{w0}}  {ac:<{w1}}  {dur:>5}  {desc}")
    return c.EXIT_OK
