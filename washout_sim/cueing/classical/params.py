"""Washout parameters: frozen dataclasses, validated on construction.

The structure mirrors the TOML file (see :mod:`washout_sim.cueing.classical.config`):
``params.translational.x.gain``, ``params.tilt.omega_lp``, ``params.rotational.yaw.zeta_hp``.
A value out of range raises :class:`~washout_sim.infra.config_error.ConfigError` naming the field;
the loader prefixes the table path and adds file and line.

Ranges (why):

- ``gain`` in ``[0, 2]``: 0 switches a channel off (a common tuning step); above 2 the
  washout would amplify the aircraft cue beyond any published set.
- ``limit_mps2 > 0``: the asymptote of the smooth input limit.
- ``omega_hp``, ``omega_lp >=`` :data:`OMEGA_MIN` (1e-3 rad/s, a time constant of about
  17 min, longer than any run), ``zeta_* > 0``: a stable, causal filter whose design
  survives floating point (``omega**2`` of a tinier value underflows to a zero filter). The
  upper bound (Nyquist) needs the sample time and is checked when the filters are built.
- ``omega_b >= 0``: 0 means second order only. ``omega_b`` above ``omega_hp`` is allowed:
  the filter is still a stable high-pass, only a more aggressive one.
- ``rate_limit_deg_s >= 0``: 0 means no tilt-rate limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import check_field

__all__ = [
    "ALGORITHMS",
    "TranslationalAxis",
    "Translational",
    "Tilt",
    "RotationalAxis",
    "Rotational",
    "WashoutParams",
    "OMEGA_MIN",
]

#: The ``algorithm`` of a :class:`WashoutParams` (other algorithms have parameter sets of
#: their own: :mod:`washout_sim.cueing.registry`).
ALGORITHMS = ("classical",)
#: Lowest natural frequency of a second-order washout filter, rad/s (module docstring).
OMEGA_MIN = 1e-3


@dataclass(frozen=True)
class TranslationalAxis:
    """One translational channel (surge x, sway y or heave z).

    Parameters
    ----------
    gain : float
        ``k1`` of seed eq. 5, ``[0, 2]``: gain of this axis's high-pass channel (it scales
        the base-frame acceleration demand; the tilt has its own gain ``k2``).
    limit_mps2 : float
        Asymptote of the smooth limit on the specific-force deviation from level flight
        (before either gain: it bounds the high-pass demand and the tilt alike), m/s^2.
    omega_hp : float
        Natural frequency of the second-order high-pass, rad/s.
    zeta_hp : float
        Its damping ratio.
    omega_b : float
        Break frequency of the extra first-order high-pass ``s/(s + omega_b)``, rad/s;
        0 = second order only.
    """

    gain: float
    limit_mps2: float
    omega_hp: float
    zeta_hp: float
    omega_b: float

    def __post_init__(self) -> None:
        check_field(self, "gain", 0.0, 2.0, False)
        check_field(self, "limit_mps2", 0.0, None, True)
        check_field(self, "omega_hp", OMEGA_MIN, None, False)
        check_field(self, "zeta_hp", 0.0, None, True)
        check_field(self, "omega_b", 0.0, None, False)


@dataclass(frozen=True)
class Translational:
    """The three translational channels."""

    x: TranslationalAxis
    y: TranslationalAxis
    z: TranslationalAxis


@dataclass(frozen=True)
class Tilt:
    """Tilt coordination (seed eq. 6), shared by pitch (from f_x) and roll (from f_y).

    Parameters
    ----------
    gain : float
        ``k2`` of seed eq. 6: the tilt's gain, alone (the high-pass gains ``k1`` do not
        act on the tilt); 0 switches tilt coordination off.
    omega_lp : float
        Natural frequency of the second-order low-pass, rad/s.
    zeta_lp : float
        Its damping ratio.
    rate_limit_deg_s : float
        Maximum tilt rate, deg/s (kept below the rotation threshold); 0 = no limit.
    """

    gain: float
    omega_lp: float
    zeta_lp: float
    rate_limit_deg_s: float

    def __post_init__(self) -> None:
        check_field(self, "gain", 0.0, 2.0, False)
        check_field(self, "omega_lp", OMEGA_MIN, None, False)
        check_field(self, "zeta_lp", 0.0, None, True)
        check_field(self, "rate_limit_deg_s", 0.0, None, False)


@dataclass(frozen=True)
class RotationalAxis:
    """One rotational channel (roll p, pitch q or yaw r).

    Parameters
    ----------
    gain : float
        Input scaling of the body rate, ``[0, 2]``.
    omega_hp, zeta_hp : float
        Second-order high-pass natural frequency (rad/s) and damping ratio.
    omega_b : float
        Extra first-order high-pass break, rad/s; 0 = second order only.
    """

    gain: float
    omega_hp: float
    zeta_hp: float
    omega_b: float

    def __post_init__(self) -> None:
        check_field(self, "gain", 0.0, 2.0, False)
        check_field(self, "omega_hp", OMEGA_MIN, None, False)
        check_field(self, "zeta_hp", 0.0, None, True)
        check_field(self, "omega_b", 0.0, None, False)


@dataclass(frozen=True)
class Rotational:
    """The three rotational channels."""

    roll: RotationalAxis
    pitch: RotationalAxis
    yaw: RotationalAxis


@dataclass(frozen=True)
class WashoutParams:
    """A complete, resolved washout parameter set.

    Parameters
    ----------
    translational : Translational
    tilt : Tilt
    rotational : Rotational
    algorithm : str
        One of :data:`ALGORITHMS`.
    base : str
        Name of the preset this set started from (recorded for provenance).
    """

    translational: Translational
    tilt: Tilt
    rotational: Rotational
    algorithm: str = "classical"
    base: str = "paper"

    @property
    def tilt_rate_limit_rad_s(self) -> float:
        """The tilt-rate limit, rad/s (what the metrics and Rerun compare tilt rates with)."""
        return math.radians(self.tilt.rate_limit_deg_s)

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(
                f"unknown algorithm {self.algorithm!r}; known: {', '.join(ALGORITHMS)}",
                key="algorithm",
            )
        if not isinstance(self.base, str):
            raise ConfigError("must be a string", key="base")
        for f in fields(self):
            want = {"translational": Translational, "tilt": Tilt, "rotational": Rotational}
            if f.name in want and not isinstance(getattr(self, f.name), want[f.name]):
                raise ConfigError(f"must be a {want[f.name].__name__}", key=f.name)
