"""Benchmarks of washout-sim on this machine: ``python -m benchmarks [--json] [--quick]``.

Not part of the test suite (``tests/test_benchmarks_smoke.py`` only checks that a tiny run
produces every figure). Modules, one concept each:

* :mod:`.timing` -- sizes of a run, repeats and medians, percentiles;
* :mod:`.machine` -- the machine the figures were measured on;
* :mod:`.fixtures` -- the scenario (the bundled 60 s ``turbulence-cruise``) and its cues;
* :mod:`.end_to_end` -- ``fly`` against JSBSim stepping alone;
* :mod:`.motion` -- the online motion step and batch replay;
* :mod:`.filters` -- the washout's linear filter banks against scipy;
* :mod:`.recording` -- MCAP and Rerun logging cost per step;
* :mod:`.profiling` -- cProfile of the fly loop and of the motion step;
* :mod:`.report` -- targets, the table and the JSON object.
"""

from benchmarks.report import TARGETS

__all__ = ["TARGETS"]
