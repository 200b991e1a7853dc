"""Parameters of the coupled MPC (``algorithm = "mpc6"``): the MPC's, plus the trust region.

File format: the MPC's (:mod:`washout_sim.cueing.mpc.params`, every key and table), with
``algorithm = "mpc6"``, ``base`` one of :data:`MPC6_PRESETS`, and two keys more::

    algorithm = "mpc6"
    base = "mpc6"
    trust_m = 0.02     # trust region of the linearised legs, translations, m, (0, 0.2]
    trust_deg = 1.2    # and rotations, deg, (0, 10]

What differs in meaning: the legs bound the positions, velocities and accelerations (the
actuators' own limits, ``margin`` kept free of each); a DOF's ``share`` scales its
single-DOF range only where that range is still used, as the bound of its acceleration
input and the scale of its cost terms. The trust region bounds how far one solve's plan
may leave the poses it was linearised about (the previous plan), hence the linearisation
error the leg margin must cover (:mod:`washout_sim.cueing.mpc.legs`): the error grows with
its square, while a smaller region slows how fast a plan may change (by ``trust`` per
solve at every checkpoint).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

from washout_sim.cueing.mpc.params import _SCALARS as _MPC_SCALARS
from washout_sim.cueing.mpc.params import (
    MpcParams,
    MpcRotation,
    MpcTilt,
    MpcTranslation,
    _MpcFields,
    _params_to_dict,
    _read_params,
)
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import check_field

__all__ = ["MPC6_PRESETS", "Mpc6Params", "mpc6_from_dict", "mpc6_to_dict"]

_SCALARS = (*_MPC_SCALARS, "trust_m", "trust_deg")


@dataclass(frozen=True)
class Mpc6Params(_MpcFields):
    """A complete, resolved parameter set of the coupled MPC (module docstring).

    The fields of :class:`~washout_sim.cueing.mpc.params.MpcParams` (same meaning and
    ranges, checked by building :attr:`core`) plus ``trust_m`` and ``trust_deg``.
    """

    trust_m: float = 0.02
    trust_deg: float = 1.2
    algorithm: str = "mpc6"
    base: str = "mpc6"

    def __post_init__(self) -> None:
        if self.algorithm != "mpc6":
            raise ConfigError(f"must be 'mpc6' (got {self.algorithm!r})", key="algorithm")
        check_field(self, "trust_m", 0.0, 0.2, lo_open=True)
        check_field(self, "trust_deg", 0.0, 10.0, lo_open=True)
        _ = self.core  # the MPC's own checks

    @property
    def core(self) -> MpcParams:
        """The same values as the decoupled MPC's parameter set (its channel models)."""
        own = {f.name for f in fields(MpcParams)} - {"algorithm", "base"}
        return MpcParams(**{k: getattr(self, k) for k in own})


# The preset, tuned on the seven bundled scenarios with scripts/mpc6_library.py (default
# platform, 120 Hz) on the library score (geometric mean of the ratios to paper). The set
# before it (commit 2f51bc1: the decoupled preset's weights with every share 1 and the cost
# kept, the washout weights times 0.3, margin 0.2; 0.823, but 177.3 s of false and missing
# cue time against the decoupled mpc preset's 169.0 s) with its trust region's trust_m cut
# from 0.02 to 0.005 (a scan of trust_m times 0.1 to 0.5: 0.8155 and 172.5 s, the least
# false cue time in turbulence-cruise's pitch rate), then `--search 400 --seed 1` from it
# (one to four parameters moved per step, the held targets and the mpc preset's cue time
# as penalties; the script's docstring): 0.780 (measured 0.721), 168.9 s of cue time, 7/7
# wins under both threshold sets, no failed solve, no limiter intervention (margin 0.211,
# above 1 - the limiter's knee). Values rounded to three digits (the same figures, measured
# again); max_iterations 1000 (no solve of the library reached 200, but a 1 g surge step
# reversed every 0.75 s did, tests/test_mpc6.py). The figures are in the README (Coupled
# MPC).
_MPC6 = Mpc6Params(
    horizon_s=4.0,
    step_s=0.05,
    blocks=10,
    solve_rate_hz=30.0,
    margin=0.211,
    max_iterations=1000,
    tilt=MpcTilt(
        rate_limit_deg_s=3.0,
        max_deg=17.2,
        weight_angle=0.0,
        weight_input=0.231,
    ),
    surge=MpcTranslation(
        weight_error=6.37,
        weight_raw_error=0.0072,
        weight_position=0.13,
        weight_velocity=0.00377,
        weight_input=0.0359,
        share=1.0,
        reference_tau_s=8.44,
    ),
    sway=MpcTranslation(
        weight_error=2.38,
        weight_raw_error=0.139,
        weight_position=0.296,
        weight_velocity=0.014,
        weight_input=0.00407,
        share=1.0,
        reference_tau_s=3.77,
    ),
    heave=MpcTranslation(
        weight_error=0.363,
        weight_raw_error=0.243,
        weight_position=14.4,
        weight_velocity=8.96,
        weight_input=0.00426,
        share=1.0,
        reference_tau_s=3.63,
    ),
    roll=MpcRotation(
        weight_error=0.975,
        weight_raw_error=0.0544,
        weight_angle=0.00748,
        weight_rate=0.00348,
        weight_input=0.255,
        share=1.0,
        reference_tau_s=2.49,
    ),
    pitch=MpcRotation(
        weight_error=0.000624,
        weight_raw_error=0.0163,
        weight_angle=0.0375,
        weight_rate=0.0212,
        weight_input=0.00026,
        share=1.0,
        reference_tau_s=5.32,
    ),
    yaw=MpcRotation(
        weight_error=0.237,
        weight_raw_error=0.0331,
        weight_angle=0.00376,
        weight_rate=0.404,
        weight_input=0.0789,
        share=1.0,
        reference_tau_s=3.08,
    ),
    trust_m=0.00495,
    trust_deg=0.833,
)

#: Coupled-MPC presets by name (read-only).
MPC6_PRESETS: Mapping[str, Mpc6Params] = MappingProxyType({"mpc6": _MPC6})


def mpc6_from_dict(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None = None,
    text: str | None = None,
) -> Mpc6Params:
    """Build and validate coupled-MPC parameters from parsed TOML tables.

    As :func:`~washout_sim.cueing.mpc.params.mpc_from_dict` (absent keys from ``base``;
    unknown keys, wrong types, values out of range raise ``ConfigError`` with file, line
    and key).

    Examples
    --------
    >>> p = mpc6_from_dict({"algorithm": "mpc6", "trust_m": 0.01})
    >>> p.trust_m, p.surge == MPC6_PRESETS["mpc6"].surge
    (0.01, True)
    """
    return _read_params(
        data,
        file=file,
        text=text,
        cls=Mpc6Params,
        presets=MPC6_PRESETS,
        scalars=_SCALARS,
        name="mpc6",
        label="mpc6",
    )


def mpc6_to_dict(params: Mpc6Params) -> dict[str, Any]:
    """The complete resolved set as nested plain dicts; ``mpc6_from_dict`` gives it back."""
    return _params_to_dict(params, _SCALARS)
