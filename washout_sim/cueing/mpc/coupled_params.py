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

import math
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from types import MappingProxyType
from typing import Any

from washout_sim.cueing.mpc.params import (
    MPC_PRESETS,
    MpcParams,
    MpcRotation,
    MpcTilt,
    MpcTranslation,
)
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import TableReader, check_field, read_section

__all__ = ["MPC6_PRESETS", "Mpc6Params", "mpc6_from_dict", "mpc6_to_dict"]

_TRANSLATIONS = ("surge", "sway", "heave")
_ROTATIONS = ("roll", "pitch", "yaw")
_SCALARS = (
    "horizon_s",
    "step_s",
    "blocks",
    "solve_rate_hz",
    "margin",
    "max_iterations",
    "trust_m",
    "trust_deg",
)


@dataclass(frozen=True)
class Mpc6Params:
    """A complete, resolved parameter set of the coupled MPC (module docstring).

    The fields of :class:`~washout_sim.cueing.mpc.params.MpcParams` (same meaning and
    ranges, checked by building :attr:`core`) plus ``trust_m`` and ``trust_deg``.
    """

    horizon_s: float
    step_s: float
    blocks: int
    solve_rate_hz: float
    margin: float
    max_iterations: int
    tilt: MpcTilt
    surge: MpcTranslation
    sway: MpcTranslation
    heave: MpcTranslation
    roll: MpcRotation
    pitch: MpcRotation
    yaw: MpcRotation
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

    @property
    def tilt_rate_limit_rad_s(self) -> float:
        """The hard tilt-rate limit, rad/s."""
        return math.radians(self.tilt.rate_limit_deg_s)


def _from_mpc(p: MpcParams, **changes: Any) -> Mpc6Params:
    own = {f.name for f in fields(MpcParams)} - {"algorithm", "base"}
    return Mpc6Params(**{k: getattr(p, k) for k in own}, **changes)


# The preset: see its comment in the README's MPC section (scripts/mpc6_library.py).
_MPC6 = _from_mpc(MPC_PRESETS["mpc"])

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
    if not isinstance(data, Mapping):
        raise ConfigError("MPC parameters must be a table", file=file)
    r = TableReader(data, file=file, text=text)
    algorithm = r.string("algorithm", "mpc6", choices=("mpc6",))
    base_name = r.string("base", "mpc6")
    if base_name not in MPC6_PRESETS:
        raise r.error(
            "base", f"unknown mpc6 preset {base_name!r}; presets: {', '.join(MPC6_PRESETS)}"
        )
    base = MPC6_PRESETS[base_name]
    scalars = {k: r.number(k, getattr(base, k)) for k in _SCALARS}
    tables: dict[str, Any] = {"tilt": read_section(r.table("tilt"), MpcTilt, base.tilt)}
    for name in _TRANSLATIONS:
        tables[name] = read_section(r.table(name), MpcTranslation, getattr(base, name))
    for name in _ROTATIONS:
        tables[name] = read_section(r.table(name), MpcRotation, getattr(base, name))
    r.check_unknown()
    try:
        return Mpc6Params(**scalars, **tables, algorithm=algorithm, base=base_name)
    except ConfigError as exc:
        raise r.error(exc.key, exc.reason) from None


def mpc6_to_dict(params: Mpc6Params) -> dict[str, Any]:
    """The complete resolved set as nested plain dicts; ``mpc6_from_dict`` gives it back."""
    d = asdict(params)
    out: dict[str, Any] = {"algorithm": d["algorithm"], "base": d["base"]}
    out.update({k: d[k] for k in _SCALARS})
    for name in ("tilt", *_TRANSLATIONS, *_ROTATIONS):
        out[name] = d[name]
    return out
