"""``washout-sim tune``: optimise washout parameters over the scenario library.

:mod:`.space` reads the search space (``SPACE.toml``), :mod:`.library` flies each scenario
once and scores a parameter set by replaying the kept aircraft cues in memory,
:mod:`.executors` runs trials in a process pool or on Dask, :mod:`.study` drives Optuna
(ask/tell, fixed batches, journal storage) and :mod:`.results` writes what a study found.
Optuna and Dask are imported only here, when the command runs.
"""
