"""Objective Motion Cueing Test (ICAO 9625): frequency response of the whole motion chain.

- :mod:`~washout_sim.omct.catalogue`: the ten tests and the 12 frequencies (one table).
- :mod:`~washout_sim.omct.signals`: the sine inputs (fade-in, settle, whole periods).
- :mod:`~washout_sim.omct.fit`: first-harmonic least-squares fit and its residual.
- :mod:`~washout_sim.omct.run`: the runs, through :class:`~washout_sim.run.loop.MotionLoop`.
- :mod:`~washout_sim.omct.analytic`: the classical washout's continuous-design responses.
- :mod:`~washout_sim.omct.files`: ``--amplitudes`` and ``--boundaries`` TOML files.
- :mod:`~washout_sim.omct.report`: terminal table and JSON.
- :mod:`~washout_sim.omct.bode`: Bode PNGs (imports matplotlib; not imported here).
"""

from washout_sim.omct.catalogue import FREQUENCIES_RAD_S, GROUPS, TESTS, OmctTest
from washout_sim.omct.files import default_amplitudes, load_amplitudes, load_boundaries
from washout_sim.omct.run import OmctPoint, OmctResult, run_omct, run_point

__all__ = [
    "FREQUENCIES_RAD_S",
    "GROUPS",
    "TESTS",
    "OmctTest",
    "OmctPoint",
    "OmctResult",
    "default_amplitudes",
    "load_amplitudes",
    "load_boundaries",
    "run_omct",
    "run_point",
]
