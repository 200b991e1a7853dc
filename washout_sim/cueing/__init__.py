"""Cueing algorithms: the interface, the registry, the compiled loop's shared part.

- :mod:`~washout_sim.cueing.base`: :class:`CueingAlgorithm`, what the loop needs.
- :mod:`~washout_sim.cueing.registry`: algorithms by name (the washout TOML's
  ``algorithm``), their presets and parameter files.
- :mod:`~washout_sim.cueing.compiled`: the fused loop kernel's shared part.
- :mod:`~washout_sim.cueing.classical.algorithm`: the classical washout as an algorithm.
"""

from washout_sim._lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim._lazy)
_EXPORTS = {
    "CueingAlgorithm": ".base",
    "REQUIRED_FIELDS": ".base",
    "AlgorithmSpec": ".registry",
    "algorithm_names": ".registry",
    "algorithm_spec": ".registry",
    "make_cueing": ".registry",
    "register": ".registry",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
