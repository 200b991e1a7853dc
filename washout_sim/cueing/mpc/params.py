"""MPC cueing parameters: frozen dataclasses, validated on construction, and their TOML form.

File format (the washout TOML, ``algorithm = "mpc"``). Every key is optional; a key left
out takes its value from the preset named by ``base`` (:data:`MPC_PRESETS`)::

    algorithm = "mpc"
    base = "mpc"
    horizon_s = 2.5          # prediction horizon, s, (0, 10]
    step_s = 0.05            # prediction step, s, (0, 1]; rounded to whole loop steps
    blocks = 10              # input blocks over the horizon (move blocking), 1..horizon/step
    solve_rate_hz = 30.0     # QP solves per second and channel, (0, 1000]; whole loop steps
    margin = 0.2             # fraction of the stroke, velocity, acceleration kept free, [0, 0.9]
    max_iterations = 200     # active-set iteration cap of one QP, 1..100000

    [tilt]                   # tilt coordination (the sustained part of pitch and roll)
    rate_limit_deg_s = 2.5   # hard tilt-rate limit, deg/s, (0, 3.0]: below the roll threshold
    max_deg = 20.0           # hard tilt-angle limit, deg, (0, 30]
    weight_angle = 0.0       # weight of (tilt / max)^2, >= 0 (0: the tilt is free to hold)
    weight_input = 0.01      # weight of (tilt acceleration / its limit)^2, > 0

    [surge]                  # likewise [sway] and [heave]
    weight_error = 1.0       # weight of (perceived specific-force error / threshold)^2, >= 0
    weight_raw_error = 0.1   # weight of (specific-force error / threshold)^2, >= 0
    weight_position = 1.0    # weight of (position / its limit)^2, >= 0
    weight_velocity = 0.1    # weight of (velocity / its limit)^2, >= 0
    weight_input = 0.01      # weight of (acceleration / its limit)^2, > 0
    share = 0.5              # fraction of the single-DOF range given to this DOF, (0, 1]
    reference_tau_s = 0.0    # the cue's expected decay over the horizon, s, >= 0 (0: held)

    [pitch]                  # likewise [roll] and [yaw]; pitch and roll: the rotational part
    weight_error = 1.0       # weight of (perceived angular-rate error / threshold)^2, >= 0
    weight_raw_error = 0.1   # weight of (angular-rate error / threshold)^2, >= 0
    weight_angle = 1.0       # weight of (angle / its limit)^2, >= 0
    weight_rate = 0.1        # weight of (rate / its limit)^2, >= 0
    weight_input = 0.01      # weight of (angular acceleration / its limit)^2, > 0
    share = 0.5              # fraction of the single-DOF range given to this DOF, (0, 1]
    reference_tau_s = 0.0    # the rate's expected decay over the horizon, s, >= 0 (0: held)

Every weight is dimensionless: each weighs a quantity divided by its natural scale (an
error by the scoring threshold of :func:`~washout_sim.perception.scoring_thresholds`, a
platform state by its hard limit), and the cost sums them over the horizon times the
prediction step (an integral, s). The limits themselves come from the platform
(:mod:`washout_sim.cueing.mpc.model`): ``margin`` and ``share`` say how much of it the MPC plans
with.

Ranges (why):

- ``horizon_s`` up to 10 s: the vestibular models' lead and the washout act within a few
  seconds; longer only costs solve time. ``step_s <= horizon_s`` is checked.
- ``tilt.rate_limit_deg_s <= 3.0``: the smaller of the roll (3.0 deg/s) and pitch (3.6 deg/s)
  design thresholds the metrics score perceived rotation against, so that tilt
  coordination alone is never scored as a false rotation.
- ``tilt.max_deg <= 30``: the small-angle model ``f = a + g theta`` is 4.7 % off at 30 deg.
- ``margin <= 0.9``: something must be left to plan with. With the default 0.2 = 1 - the
  default limiter knee, a planned pose never reaches the smooth limiter's knee.

A value out of range raises :class:`~washout_sim.infra.config_error.ConfigError` naming the
field; :func:`mpc_from_dict` prefixes the table path and adds file and line.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from types import MappingProxyType
from typing import Any

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import TableReader, check_field, read_section

__all__ = [
    "MPC_PRESETS",
    "MpcParams",
    "MpcRotation",
    "MpcTilt",
    "MpcTranslation",
    "REFERENCE_TAU_MAX_S",
    "TILT_RATE_MAX_DEG_S",
    "mpc_from_dict",
    "mpc_to_dict",
]

#: Largest accepted tilt-rate limit, deg/s: the roll design threshold of
#: :func:`~washout_sim.perception.scoring_thresholds` (the smaller of roll 3.0, pitch 3.6).
TILT_RATE_MAX_DEG_S = 3.0

#: Largest accepted ``reference_tau_s``, s: beyond a minute it is the held reference anyway.
REFERENCE_TAU_MAX_S = 60.0

_TRANSLATIONS = ("surge", "sway", "heave")
_ROTATIONS = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class MpcTilt:
    """Tilt coordination: the part of pitch and roll that holds a sustained specific force.

    Parameters
    ----------
    rate_limit_deg_s : float
        Hard limit on the tilt rate, deg/s, ``(0, 3.0]`` (module docstring).
    max_deg : float
        Hard limit on the tilt angle, deg, ``(0, 30]`` (the platform's own pitch and roll
        limits apply as well).
    weight_angle : float
        Weight of ``(tilt / max)^2``; 0 lets a tilt be held as long as it serves the cue.
    weight_input : float
        Weight of ``(tilt angular acceleration / its limit)^2``, > 0.
    """

    rate_limit_deg_s: float
    max_deg: float
    weight_angle: float
    weight_input: float

    def __post_init__(self) -> None:
        check_field(self, "rate_limit_deg_s", 0.0, TILT_RATE_MAX_DEG_S, lo_open=True)
        check_field(self, "max_deg", 0.0, 30.0, lo_open=True)
        check_field(self, "weight_angle", 0.0, None)
        check_field(self, "weight_input", 0.0, None, lo_open=True)


@dataclass(frozen=True)
class MpcTranslation:
    """One translational DOF (surge x, sway y or heave z).

    Parameters
    ----------
    weight_error : float
        Weight of ``(perceived specific-force error / scoring threshold)^2``.
    weight_raw_error : float
        Weight of ``(specific-force error / scoring threshold)^2``, before the otolith: its
        fast lag lets brief pulses through almost unseen, this term does not.
    weight_position, weight_velocity : float
        Washout: weights of ``(position / limit)^2`` and ``(velocity / limit)^2``.
    weight_input : float
        Weight of ``(acceleration / limit)^2``, > 0.
    share : float
        Fraction of this DOF's single-DOF range (position, velocity, acceleration) the plan
        may use, ``(0, 1]``.
    reference_tau_s : float
        Time constant, s, with which the prediction expects the aircraft's specific force on
        this axis (its deviation from the trim) to return to the trim, ``[0, 60]``; 0 holds
        it constant over the horizon (:mod:`washout_sim.cueing.mpc.model`).
    """

    weight_error: float
    weight_raw_error: float
    weight_position: float
    weight_velocity: float
    weight_input: float
    share: float
    reference_tau_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("weight_error", "weight_raw_error", "weight_position", "weight_velocity"):
            check_field(self, name, 0.0, None)
        check_field(self, "weight_input", 0.0, None, lo_open=True)
        check_field(self, "share", 0.0, 1.0, lo_open=True)
        check_field(self, "reference_tau_s", 0.0, REFERENCE_TAU_MAX_S)


@dataclass(frozen=True)
class MpcRotation:
    """One rotational DOF (roll, pitch or yaw); for roll and pitch, its rotational part.

    Parameters
    ----------
    weight_error : float
        Weight of ``(perceived angular-rate error / scoring threshold)^2``.
    weight_raw_error : float
        Weight of ``(angular-rate error / scoring threshold)^2``, before the canals.
    weight_angle, weight_rate : float
        Washout: weights of ``(angle / limit)^2`` and ``(rate / limit)^2`` (roll and pitch:
        of the rotational part only; the tilt has its own).
    weight_input : float
        Weight of ``(angular acceleration / limit)^2``, > 0.
    share : float
        Fraction of this DOF's single-DOF range the plan may use (roll and pitch: tilt and
        rotational part together), ``(0, 1]``.
    reference_tau_s : float
        Time constant, s, with which the prediction expects the aircraft's rate about this
        axis (its deviation from the trim) to return to the trim, ``[0, 60]``; 0 holds it
        constant over the horizon.
    """

    weight_error: float
    weight_raw_error: float
    weight_angle: float
    weight_rate: float
    weight_input: float
    share: float
    reference_tau_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("weight_error", "weight_raw_error", "weight_angle", "weight_rate"):
            check_field(self, name, 0.0, None)
        check_field(self, "weight_input", 0.0, None, lo_open=True)
        check_field(self, "share", 0.0, 1.0, lo_open=True)
        check_field(self, "reference_tau_s", 0.0, REFERENCE_TAU_MAX_S)


@dataclass(frozen=True)
class _MpcFields:
    """The fields both MPCs' parameter sets start with (:class:`MpcParams` says what each
    means; the coupled :class:`~washout_sim.cueing.mpc.coupled_params.Mpc6Params` adds its
    own after them)."""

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

    @property
    def tilt_rate_limit_rad_s(self) -> float:
        """The hard tilt-rate limit, rad/s (what the metrics compare the tilt rate with)."""
        return math.radians(self.tilt.rate_limit_deg_s)


@dataclass(frozen=True)
class MpcParams(_MpcFields):
    """A complete, resolved MPC parameter set (see the module docstring for every key).

    Parameters
    ----------
    horizon_s : float
        Prediction horizon, s.
    step_s : float
        Prediction step, s (rounded to a whole number of loop steps when built).
    blocks : int
        Number of input blocks over the horizon (move blocking; block lengths grow).
    solve_rate_hz : float
        QP solves per second and channel (rounded to a whole number of loop steps per
        solve; the channels' solves are spread over the loop steps in between).
    margin : float
        Fraction of the leg stroke, velocity and acceleration kept free of planned motion.
    max_iterations : int
        Iteration cap of one QP solve (a capped solve keeps the previous plan).
    tilt : MpcTilt
    surge, sway, heave : MpcTranslation
    roll, pitch, yaw : MpcRotation
    algorithm : str
        Always ``"mpc"``.
    base : str
        Name of the preset this set started from (recorded for provenance).
    """

    algorithm: str = "mpc"
    base: str = "mpc"

    def __post_init__(self) -> None:
        if self.algorithm != "mpc":
            raise ConfigError(f"must be 'mpc' (got {self.algorithm!r})", key="algorithm")
        if not isinstance(self.base, str):
            raise ConfigError("must be a string", key="base")
        check_field(self, "horizon_s", 0.0, 10.0, lo_open=True)
        check_field(self, "step_s", 0.0, 1.0, lo_open=True)
        if self.step_s > self.horizon_s:
            raise ConfigError(
                f"must not exceed horizon_s = {self.horizon_s:g} s (got {self.step_s:g})",
                key="step_s",
            )
        check_field(self, "blocks", 1.0, None, integer=True)
        n_steps = max(1, round(self.horizon_s / self.step_s))
        if self.blocks > n_steps:
            raise ConfigError(
                f"must not exceed the {n_steps} prediction steps of the horizon "
                f"(got {self.blocks})",
                key="blocks",
            )
        check_field(self, "solve_rate_hz", 0.0, 1000.0, lo_open=True)
        check_field(self, "margin", 0.0, 0.9)
        check_field(self, "max_iterations", 1.0, 100000.0, integer=True)
        want = {"tilt": MpcTilt, **dict.fromkeys(_TRANSLATIONS, MpcTranslation)}
        want.update(dict.fromkeys(_ROTATIONS, MpcRotation))
        for name, cls in want.items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"must be a {cls.__name__}", key=name)

    @property
    def horizon_steps(self) -> int:
        """Prediction steps over the horizon (before rounding the step to the loop)."""
        return max(1, round(self.horizon_s / self.step_s))


# -- the preset -------------------------------------------------------------------------------
# Tuned on the seven bundled scenarios with scripts/mpc_library.py (default platform, 120 Hz).
# First (issue 16) on the old score E + F + U and its plain library mean: from a hand-set
# start, 60 Optuna TPE trials (--tune 60, seed 16), 40 + 30 steps of the seeded local search
# (--refine, which also moves the horizon, the tilt limits, the input weights and the
# references' decay reference_tau_s). Then retuned (issue 27) on the new score E + F + M
# (perceived error, false and missing cues; no workspace term) and its library score, the
# geometric mean of the ratios to paper's: from that set (0.905), --refine 40 (0.836), then
# --params that.toml --refine 40 (0.833). Each search minimised the library score plus
# penalties for more false-cue time or limiter interventions than the better classical
# preset; values rounded to three digits. Result (scripts/mpc_library.py): lower score than
# paper and simona in all seven scenarios under both the design and the measured
# thresholds; library score 0.833 (16.7 % below paper; measured thresholds 0.786, 21.4 %),
# simona 1.354, no motion 1.501; false-cue time 8.9 s (paper 45.3 s, simona 3.8 s), 6
# limiter interventions, all on pull-up (paper 39, simona 54), peak stroke use 79 %. The
# issue's 25 % is not reached without a known future; with one (--preview) the preset
# scores 0.741 (25.9 %). The tilt rate went to its cap, 3 deg/s (the design roll
# threshold): above the measured 2.04 deg/s, which score.measured counts as false roll.
_MPC = MpcParams(
    horizon_s=2.67,
    step_s=0.05,
    blocks=10,
    solve_rate_hz=30.0,
    margin=0.1,
    max_iterations=200,
    tilt=MpcTilt(
        rate_limit_deg_s=2.99,
        max_deg=15.4,
        weight_angle=0.0,
        weight_input=0.0462,
    ),
    surge=MpcTranslation(
        weight_error=5.92,
        weight_raw_error=0.00243,
        weight_position=1.07,
        weight_velocity=0.0118,
        weight_input=0.0735,
        share=0.426,
        reference_tau_s=5.1,
    ),
    sway=MpcTranslation(
        weight_error=1.14,
        weight_raw_error=0.113,
        weight_position=44.6,
        weight_velocity=3.42,
        weight_input=0.0146,
        share=0.785,
        reference_tau_s=6.82,
    ),
    heave=MpcTranslation(
        weight_error=0.27,
        weight_raw_error=1.76,
        weight_position=15.1,
        weight_velocity=5.18,
        weight_input=0.00044,
        share=0.1,
        reference_tau_s=2.07,
    ),
    roll=MpcRotation(
        weight_error=0.941,
        weight_raw_error=0.0652,
        weight_angle=0.227,
        weight_rate=0.0632,
        weight_input=0.04,
        share=0.955,
        reference_tau_s=6.86,
    ),
    pitch=MpcRotation(
        weight_error=0.0498,
        weight_raw_error=0.0244,
        weight_angle=3.65,
        weight_rate=0.663,
        weight_input=0.0102,
        share=0.871,
        reference_tau_s=3.17,
    ),
    yaw=MpcRotation(
        weight_error=0.0562,
        weight_raw_error=0.00908,
        weight_angle=1.96,
        weight_rate=1.02,
        weight_input=0.00693,
        share=0.245,
        reference_tau_s=8.02,
    ),
)

#: MPC presets by name (read-only).
MPC_PRESETS: Mapping[str, MpcParams] = MappingProxyType({"mpc": _MPC})

_SCALARS = ("horizon_s", "step_s", "blocks", "solve_rate_hz", "margin", "max_iterations")


def mpc_from_dict(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None = None,
    text: str | None = None,
) -> MpcParams:
    """Build and validate MPC parameters from parsed TOML tables (or an equivalent dict).

    Parameters
    ----------
    data : Mapping
        Tables as in the module docstring; absent keys come from the preset ``base``.
    file : str or os.PathLike, optional
        Source file, for error messages.
    text : str, optional
        Source text, to report the line of a bad key.

    Returns
    -------
    MpcParams

    Raises
    ------
    ConfigError
        Unknown keys (at any level), wrong types (a boolean is not a number), values out
        of range or not finite, an unknown ``base``: ``file:line: key: reason``.

    Examples
    --------
    >>> p = mpc_from_dict({"algorithm": "mpc", "surge": {"share": 0.4}})
    >>> p.surge.share, p.sway.share == MPC_PRESETS["mpc"].sway.share
    (0.4, True)
    """
    return _read_params(
        data,
        file=file,
        text=text,
        cls=MpcParams,
        presets=MPC_PRESETS,
        scalars=_SCALARS,
        name="mpc",
        label="MPC",
    )


def mpc_to_dict(params: MpcParams) -> dict[str, Any]:
    """The complete resolved parameter set as nested plain dicts (TOML-ready).

    ``mpc_from_dict`` of the result gives ``params`` back (scalars first, then the
    tables, as in the module docstring).
    """
    return _params_to_dict(params, _SCALARS)


def _read_params(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None,
    text: str | None,
    cls: type,
    presets: Mapping[str, Any],
    scalars: tuple[str, ...],
    name: str,
    label: str,
) -> Any:
    """An MPC's parameter set ``cls`` from TOML tables (:func:`mpc_from_dict`): the
    ``scalars`` and the tilt, translation and rotation tables, absent keys from the preset
    ``base`` of ``presets``; ``name`` the one ``algorithm`` (and the default ``base``),
    ``label`` the presets' name in the message of an unknown ``base``."""
    if not isinstance(data, Mapping):
        raise ConfigError("MPC parameters must be a table", file=file)
    r = TableReader(data, file=file, text=text)
    algorithm = r.string("algorithm", name, choices=(name,))
    base_name = r.string("base", name)
    if base_name not in presets:
        known = ", ".join(presets)
        raise r.error("base", f"unknown {label} preset {base_name!r}; presets: {known}")
    base = presets[base_name]
    values = {k: r.number(k, getattr(base, k)) for k in scalars}
    tables: dict[str, Any] = {"tilt": read_section(r.table("tilt"), MpcTilt, base.tilt)}
    for dof in _TRANSLATIONS:
        tables[dof] = read_section(r.table(dof), MpcTranslation, getattr(base, dof))
    for dof in _ROTATIONS:
        tables[dof] = read_section(r.table(dof), MpcRotation, getattr(base, dof))
    r.check_unknown()
    try:
        return cls(**values, **tables, algorithm=algorithm, base=base_name)
    except ConfigError as exc:
        raise r.error(exc.key, exc.reason) from None


def _params_to_dict(params: Any, scalars: tuple[str, ...]) -> dict[str, Any]:
    """An MPC's parameter set as nested plain dicts: ``algorithm``, ``base``, the
    ``scalars``, then the tables (:func:`mpc_to_dict`)."""
    d = asdict(params)
    out: dict[str, Any] = {"algorithm": d["algorithm"], "base": d["base"]}
    out.update({k: d[k] for k in scalars})
    for dof in ("tilt", *_TRANSLATIONS, *_ROTATIONS):
        out[dof] = d[dof]
    return out
