"""``washout-sim metrics``: cue metrics of a recording."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from washout_sim.cli.common import (
    EXIT_OK,
)

__all__ = ["add_parser", "run"]


def add_parser(sub, name: str) -> argparse.ArgumentParser:
    """The command's parser, added to ``sub`` as ``name``."""
    p = sub.add_parser(
        name,
        help="cue metrics of a recording",
        description="Compute cue metrics (raw and perceived) of a recording: the "
        "cue-fidelity score first, then RMS error, correlation, gain, delay, false-cue "
        "episodes, workspace use, limiter interventions.",
    )
    p.add_argument("recording", type=Path, help="RECORDING.mcap")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    return p


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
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
