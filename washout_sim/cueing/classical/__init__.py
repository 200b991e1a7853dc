"""The classical washout (motion cueing): aircraft cues in, commanded platform motion out.

- :mod:`~washout_sim.cueing.classical.params`: frozen parameter dataclasses, validated.
- :mod:`~washout_sim.cueing.classical.presets`: ``paper`` (seed Table 1) and ``simona``
  (TU Delft).
- :mod:`~washout_sim.cueing.classical.config`: its TOML tables, read and written back (any
  algorithm's file is loaded by :mod:`washout_sim.cueing.loader`).
- :mod:`~washout_sim.cueing.classical.filters`: continuous designs (discretised by
  :mod:`washout_sim.maths.lti`).
- :mod:`~washout_sim.cueing.classical.washout`: the algorithm, its kernels and state.
- :mod:`~washout_sim.cueing.classical.algorithm`: it behind the cueing interface, and the
  compiled block kernel fused with the platform stage.
- :mod:`~washout_sim.cueing.classical.spec`: its entry in the cueing registry.
- :mod:`~washout_sim.cueing.classical.figures`: the seed paper's Figures 4-8 (imports
  matplotlib; not imported here).
"""

from washout_sim.infra.lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim.infra.lazy)
_EXPORTS = {
    "OUTPUT_FIELDS": ".washout",
    "ClassicalWashout": ".washout",
    "WashoutOutput": ".washout",
    "WashoutRun": ".washout",
    "classical_from_dict": ".config",
    "classical_to_dict": ".config",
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
    "ClassicalWashout",
    "OUTPUT_FIELDS",
    "PRESETS",
    "Rotational",
    "RotationalAxis",
    "Tilt",
    "Translational",
    "TranslationalAxis",
    "WashoutOutput",
    "WashoutParams",
    "WashoutRun",
    "classical_from_dict",
    "classical_to_dict",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
