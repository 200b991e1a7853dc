"""Washout (motion cueing): aircraft cues in, commanded platform motion out.

- :mod:`~washout_sim.washout.params`: frozen parameter dataclasses, validated.
- :mod:`~washout_sim.washout.presets`: ``paper`` (seed Table 1) and ``simona`` (TU Delft).
- :mod:`~washout_sim.washout.config`: TOML format, load / dump / dict round trip.
- :mod:`~washout_sim.washout.filters`: continuous designs (discretised by
  :mod:`washout_sim.lti`).
- :mod:`~washout_sim.washout.classical`: the classical algorithm.
- :mod:`~washout_sim.washout.stage`: the stage interface and :func:`make_washout`.
- :mod:`~washout_sim.washout.figures`: the seed paper's Figures 4-8 (imports matplotlib;
  not imported here).
"""

from washout_sim.washout.classical import (
    MAX_BODY_RATE,
    OUTPUT_FIELDS,
    ClassicalWashout,
    WashoutOutput,
    WashoutRun,
)
from washout_sim.washout.config import (
    load_washout,
    preset_names,
    washout_from_dict,
    washout_from_toml,
    washout_to_dict,
    washout_to_toml,
)
from washout_sim.washout.params import (
    ALGORITHMS,
    Rotational,
    RotationalAxis,
    Tilt,
    Translational,
    TranslationalAxis,
    WashoutParams,
)
from washout_sim.washout.presets import PRESETS
from washout_sim.washout.stage import Washout, make_washout

__all__ = [
    "ALGORITHMS",
    "MAX_BODY_RATE",
    "OUTPUT_FIELDS",
    "PRESETS",
    "ClassicalWashout",
    "Rotational",
    "RotationalAxis",
    "Tilt",
    "Translational",
    "TranslationalAxis",
    "Washout",
    "WashoutOutput",
    "WashoutParams",
    "WashoutRun",
    "load_washout",
    "make_washout",
    "preset_names",
    "washout_from_dict",
    "washout_from_toml",
    "washout_to_dict",
    "washout_to_toml",
]
