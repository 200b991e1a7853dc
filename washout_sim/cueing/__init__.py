"""The cueing stage: aircraft cues in, commanded platform motion out, by any algorithm.

- :mod:`~washout_sim.cueing.base`: :class:`CueingAlgorithm`, what the loop needs, and the
  limits every algorithm shares (:data:`MAX_BODY_RATE`).
- :mod:`~washout_sim.cueing.registry`: algorithms by name (the washout TOML's
  ``algorithm``), their presets and parameter files.
- :mod:`~washout_sim.cueing.loader`: one loader for any algorithm (preset or TOML file).
- :mod:`~washout_sim.cueing.compiled`: the fused loop kernel's shared part.
- :mod:`~washout_sim.cueing.classical`: the classical washout.
- :mod:`~washout_sim.cueing.mpc`: model predictive cueing.

The algorithms import this interface, never the other way round: the registry names each
algorithm's light spec module as a string, imported on look-up.
"""

from washout_sim.infra.lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim.infra.lazy)
_EXPORTS = {
    "CueingAlgorithm": ".base",
    "MAX_BODY_RATE": ".base",
    "REQUIRED_FIELDS": ".base",
    "AlgorithmSpec": ".registry",
    "algorithm_names": ".registry",
    "algorithm_spec": ".registry",
    "deferred": ".registry",
    "make_cueing": ".registry",
    "register": ".registry",
    "cueing_from_dict": ".loader",
    "cueing_from_toml": ".loader",
    "cueing_label": ".loader",
    "cueing_to_dict": ".loader",
    "cueing_to_toml": ".loader",
    "load_cueing": ".loader",
    "located_at": ".loader",
    "preset_names": ".loader",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
