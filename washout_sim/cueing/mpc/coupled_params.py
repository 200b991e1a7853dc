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
# platform, 120 Hz) on the library score (geometric mean of the ratios to paper): from the
# decoupled mpc preset's values (0.826; --refine 25 from them: 0.8245), every share 1 (the
# legs bound the workspace, the share only scales the DOF's acceleration input and cost),
# each weight divided by share^2 so that the cost stays the same (0.8247), the washout
# weights (position, velocity, angle, rate) then times 0.1 (0.8214; with a known future,
# --preview, 0.718, and --preview --refine 12 from there found nothing lower), then times 3
# (0.818; with a known future 0.715), and margin 0.2 = 1 - the limiter's knee: no planned
# leg reaches the knee, and no limiter intervention over the library (21 at margin 0.1)
# for a slightly higher score (this set: 0.823); values rounded to three digits;
# max_iterations 1000 (no solve of the library reached 200, but a 1 g surge step reversed
# every 0.75 s did, tests/test_mpc6.py). The figures are in the README (Coupled MPC).
_MPC6 = Mpc6Params(
    horizon_s=2.76,
    step_s=0.05,
    blocks=10,
    solve_rate_hz=30.0,
    margin=0.2,
    max_iterations=1000,
    tilt=MpcTilt(
        rate_limit_deg_s=3.0,
        max_deg=15.1,
        weight_angle=0.0,
        weight_input=0.0522,
    ),
    surge=MpcTranslation(
        weight_error=5.49,
        weight_raw_error=0.00178,
        weight_position=0.147,
        weight_velocity=0.00149,
        weight_input=0.479,
        share=1.0,
        reference_tau_s=5.2,
    ),
    sway=MpcTranslation(
        weight_error=1.1,
        weight_raw_error=0.0918,
        weight_position=1.99,
        weight_velocity=0.187,
        weight_input=0.0267,
        share=1.0,
        reference_tau_s=6.78,
    ),
    heave=MpcTranslation(
        weight_error=0.268,
        weight_raw_error=1.76,
        weight_position=38.4,
        weight_velocity=12.8,
        weight_input=0.0319,
        share=1.0,
        reference_tau_s=2.05,
    ),
    roll=MpcRotation(
        weight_error=0.975,
        weight_raw_error=0.0561,
        weight_angle=0.00685,
        weight_rate=0.00243,
        weight_input=0.0414,
        share=1.0,
        reference_tau_s=6.9,
    ),
    pitch=MpcRotation(
        weight_error=0.0452,
        weight_raw_error=0.0244,
        weight_angle=0.117,
        weight_rate=0.0256,
        weight_input=0.0161,
        share=1.0,
        reference_tau_s=3.38,
    ),
    yaw=MpcRotation(
        weight_error=0.0658,
        weight_raw_error=0.00897,
        weight_angle=0.842,
        weight_rate=0.532,
        weight_input=0.134,
        share=1.0,
        reference_tau_s=7.97,
    ),
    trust_m=0.02,
    trust_deg=1.2,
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
