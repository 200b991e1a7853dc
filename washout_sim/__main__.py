"""``python -m washout_sim`` is the same as the ``washout-sim`` command."""

import sys

from washout_sim.cli import run

sys.exit(run())
