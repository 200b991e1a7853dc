"""The coupled MPC's entry in the cueing registry (light: neither solver nor model imported)."""

from __future__ import annotations

from washout_sim.cueing.mpc.coupled_params import MPC6_PRESETS, mpc6_from_dict, mpc6_to_dict
from washout_sim.cueing.registry import AlgorithmSpec, deferred

SPEC = AlgorithmSpec(
    name="mpc6",
    presets=MPC6_PRESETS,
    params_from_dict=mpc6_from_dict,
    params_to_dict=mpc6_to_dict,
    make=deferred("washout_sim.cueing.mpc.coupled:Mpc6Cueing"),
)
