"""The MPC's entry in the cueing registry (light: neither the solver nor the model imported)."""

from __future__ import annotations

from washout_sim.cueing.mpc.params import MPC_PRESETS, mpc_from_dict, mpc_to_dict
from washout_sim.cueing.registry import AlgorithmSpec, deferred

SPEC = AlgorithmSpec(
    name="mpc",
    presets=MPC_PRESETS,
    params_from_dict=mpc_from_dict,
    params_to_dict=mpc_to_dict,
    make=deferred("washout_sim.cueing.mpc.algorithm:MpcCueing"),
)
