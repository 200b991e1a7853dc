"""The MPC's entry in the cueing registry (light: neither the solver nor the model imported)."""

from __future__ import annotations

from washout_sim.cueing.mpc.params import MPC_PRESETS, mpc_from_dict, mpc_to_dict
from washout_sim.cueing.registry import AlgorithmSpec


def _make(params, dt, geometry):
    from washout_sim.cueing.mpc.algorithm import MpcCueing

    return MpcCueing(params, dt, geometry)


SPEC = AlgorithmSpec(
    name="mpc",
    presets=MPC_PRESETS,
    params_from_dict=mpc_from_dict,
    params_to_dict=mpc_to_dict,
    make=_make,
)
