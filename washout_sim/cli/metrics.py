"""``washout-sim metrics``: cue metrics of a recording.

Compute cue metrics (raw and perceived) of a recording: the cue-fidelity score first, then
RMS error, correlation, gain, delay, false-cue episodes, workspace use, limiter
interventions.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from washout_sim.cli import common as c

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", type=Path, help="RECORDING.mcap")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    """The handler: the library's call, its output printed; the exit code."""
    from washout_sim.metrics.recording import recording_metrics

    ms, doc = recording_metrics(args.recording)
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        from washout_sim.metrics import format_metrics_table, headline

        print("\n".join(headline(ms)))  # the score first
        print()
        print(format_metrics_table(ms))
    return c.EXIT_OK
