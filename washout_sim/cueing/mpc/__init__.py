"""Model predictive motion cueing (``algorithm = "mpc"`` in the washout TOML).

- :mod:`~washout_sim.cueing.mpc.params`: the parameter set, its TOML form and the ``mpc`` preset.
- :mod:`~washout_sim.cueing.mpc.model`: the decoupled channel models and the platform's limits.
- :mod:`~washout_sim.cueing.mpc.qp`: one channel's condensed QP, solved by DAQP.
- :mod:`~washout_sim.cueing.mpc.algorithm`: :class:`MpcCueing`, the cueing algorithm.
- :mod:`~washout_sim.tune.mpc_library`: the MPC through the platform stage into the metrics.
"""

from washout_sim.infra.lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim.infra.lazy)
_EXPORTS = {
    "MPC_LAYOUT": ".algorithm",
    "MpcCueing": ".algorithm",
    "MPC_PRESETS": ".params",
    "MpcParams": ".params",
    "MpcRotation": ".params",
    "MpcTilt": ".params",
    "MpcTranslation": ".params",
    "mpc_from_dict": ".params",
    "mpc_to_dict": ".params",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
