"""Washout (motion cueing): aircraft cues in, commanded platform motion out.

- :mod:`~washout_sim.cueing.classical.params`: frozen parameter dataclasses, validated.
- :mod:`~washout_sim.cueing.classical.presets`: ``paper`` (seed Table 1) and ``simona`` (TU Delft).
- :mod:`~washout_sim.cueing.classical.config`: TOML format, load / dump / dict round trip.
- :mod:`~washout_sim.cueing.classical.filters`: continuous designs (discretised by
  :mod:`washout_sim.lti`).
- :mod:`~washout_sim.cueing.classical.washout`: the classical algorithm.
- :mod:`~washout_sim.cueing.classical.spec`: its entry in the cueing registry
  (:mod:`washout_sim.cueing`, which also holds the interface every algorithm fills).
- :mod:`~washout_sim.cueing.classical.figures`: the seed paper's Figures 4-8 (imports matplotlib;
  not imported here).
"""

from washout_sim._lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim._lazy)
_EXPORTS = {
    "MAX_BODY_RATE": ".washout",
    "OUTPUT_FIELDS": ".washout",
    "ClassicalWashout": ".washout",
    "WashoutOutput": ".washout",
    "WashoutRun": ".washout",
    "load_washout": ".config",
    "preset_names": ".config",
    "washout_from_dict": ".config",
    "washout_from_toml": ".config",
    "washout_to_dict": ".config",
    "washout_to_toml": ".config",
    "ALGORITHMS": ".params",
    "Rotational": ".params",
    "RotationalAxis": ".params",
    "Tilt": ".params",
    "Translational": ".params",
    "TranslationalAxis": ".params",
    "WashoutParams": ".params",
    "PRESETS": ".presets",
}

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
    "WashoutOutput",
    "WashoutParams",
    "WashoutRun",
    "load_washout",
    "preset_names",
    "washout_from_dict",
    "washout_from_toml",
    "washout_to_dict",
    "washout_to_toml",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
