"""The classical washout's entry in the cueing registry (light: no kernels imported)."""

from __future__ import annotations

from washout_sim.cueing.classical.config import classical_from_dict, classical_to_dict
from washout_sim.cueing.classical.presets import PRESETS
from washout_sim.cueing.registry import AlgorithmSpec, deferred

SPEC = AlgorithmSpec(
    name="classical",
    presets=PRESETS,
    params_from_dict=classical_from_dict,
    params_to_dict=classical_to_dict,
    make=deferred("washout_sim.cueing.classical.algorithm:ClassicalCueing"),
)
