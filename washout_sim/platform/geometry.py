"""Stewart platform geometry and limits: a frozen dataclass, loaded from TOML.

Frames (ARCHITECTURE section 2): {B} is fixed to the ground, origin at the base centre,
x forward, y right, z down; {P} moves with the platform. At neutral {P} sits above {B}:
``p_BP_B = (0, 0, -neutral_height_m)``, no rotation. Leg ``i`` runs from base joint
``base_joints_m[i]`` (in {B}) to platform joint ``platform_joints_m[i]`` (in {P}).

File format (all keys at the top level). The joints are given either explicitly::

    base_joints_m = [[x, y, z], ...]       # six joints in {B}, m
    platform_joints_m = [[x, y, z], ...]   # six joints in {P}, m

or parametrically, as the usual 6-6 hexapod of three joint pairs (see
:func:`hexapod_joints` for the exact layout)::

    base_radius_m = 1.0
    platform_radius_m = 0.6
    base_half_angle_deg = 20.0       # half the angle between the two joints of a base pair
    platform_half_angle_deg = 5.0    # likewise for a platform pair
    azimuth_deg = 0.0                # azimuth of the first base pair (0 = straight ahead)
    platform_joint_z_m = 0.0         # z of the platform joints in {P} (+ = below {P})

and in both forms::

    neutral_height_m = 1.0           # {P} origin at (0, 0, -neutral_height_m) in {B}
    pilot_head_m = [0.0, 0.0, -1.0]  # pilot's head in {P}
    min_length_m = 0.9               # leg length limits (joint centre to joint centre) ...
    max_length_m = 1.5
    # ... or instead: stroke_m = 0.3, centred on the (equal) neutral leg length
    max_velocity_mps = 0.6           # leg velocity limit
    max_acceleration_mps2 = 9.0      # leg acceleration limit
    servo_omega_rad_s = 25.13        # optional, see PlatformGeometry for the defaults
    servo_zeta = 1.0
    servo_delay_s = 0.0
    guard_margin_m = 0.01
    limiter_knee = 0.8
    stale_timeout_s = 0.1
    park_velocity_mps = 0.15
    park_acceleration_mps2 = 1.0
    name = "my-platform"             # optional
    description = "..."              # optional

Unknown keys, wrong types, non-finite or out-of-range values raise
:class:`~washout_sim.infra.config_error.ConfigError` naming the key, with file and line when
known. :func:`platform_to_dict` gives the resolved explicit form (recording metadata);
loading it back gives an equal geometry.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import TableReader, load_toml, parse_toml

__all__ = [
    "PlatformGeometry",
    "hexapod_joints",
    "load_platform",
    "platform_from_dict",
    "platform_from_toml",
    "platform_to_dict",
    "preset_names",
]

# Servo natural frequency: REFERENCE.md ("Actuators and protection", Moog): 3-4x the highest
# motion frequency of interest. The washout's filter breaks are at most 5 rad/s (seed Table
# 1, w_lx) and the OMCT test band ends at 15.85 rad/s (2.5 Hz); the cueing content that
# matters is below about 1-1.3 Hz, so 4 Hz (25.1 rad/s) is 3-4x above it.
_SERVO_OMEGA = 2.0 * math.pi * 4.0
# Critically damped: no published value; zeta = 1 gives a non-overshooting leg response,
# so an achieved length never goes beyond the guarded command range.
_SERVO_ZETA = 1.0
# Accepted servo ranges (the argument is servo.linear_command_limits'):
# zeta >= 1: the impulse response is then non-negative, so the achieved length stays inside
#   the range of the commanded lengths; an underdamped servo overshoots it (by
#   exp(-pi zeta / sqrt(1 - zeta^2)) of a step: 73 % at zeta = 0.1, 16 % at 0.5).
# omega <= 60 rad/s = 0.5 / dt at the 120 Hz loop: a commanded length is held over a loop
#   step, and a servo much faster than the step follows each held step as a jump, with
#   accelerations near omega^2 times the step (450 m/s^2 for a 5 mm step at 300 rad/s);
#   the guard then has to cut its limits to keep the servo out of saturation: with the
#   default legs at 120 Hz, to 0.59 m/s and 4.6 m/s^2 at 60 rad/s, 0.13 m/s at 100 rad/s.
# omega >= 1 rad/s (0.16 Hz): below, the leg lags the cueing band itself.
_SERVO_ZETA_RANGE = (1.0, 10.0)
_SERVO_OMEGA_RANGE = (1.0, 60.0)

_SCALARS = (
    "neutral_height_m",
    "min_length_m",
    "max_length_m",
    "max_velocity_mps",
    "max_acceleration_mps2",
    "servo_omega_rad_s",
    "servo_zeta",
    "servo_delay_s",
    "guard_margin_m",
    "limiter_knee",
    "stale_timeout_s",
    "park_velocity_mps",
    "park_acceleration_mps2",
)
_PARAMETRIC = (
    "base_radius_m",
    "platform_radius_m",
    "base_half_angle_deg",
    "platform_half_angle_deg",
    "azimuth_deg",
    "platform_joint_z_m",
)


def _frozen_array(a: Any, shape: tuple[int, ...], key: str) -> np.ndarray:
    try:
        arr = np.array(a, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"must be numbers of shape {shape}", key=key) from None
    if arr.shape != shape:
        raise ConfigError(f"must have shape {shape} (got {arr.shape})", key=key)
    if not np.all(np.isfinite(arr)):
        raise ConfigError("must be finite", key=key)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class PlatformGeometry:
    """Joint layout, leg limits and the settings of the actuator and safety models.

    All values SI. Array fields are read-only numpy arrays. Two geometries compare equal
    when :func:`platform_to_dict` of both is equal.

    Parameters
    ----------
    base_joints_m : array_like, shape ``(6, 3)``
        Base joints in {B} (x fwd, y right, z down), m.
    platform_joints_m : array_like, shape ``(6, 3)``
        Platform joints in {P}, m.
    neutral_height_m : float
        Neutral pose ``p_BP_B = (0, 0, -neutral_height_m)``, m, > 0.
    pilot_head_m : array_like, shape ``(3,)``
        Pilot's head in {P}, m (z down: a head above the platform has negative z).
    min_length_m, max_length_m : float
        Leg length limits, m; the neutral legs must lie inside the usable stroke
        ``[min_length_m + guard_margin_m, max_length_m - guard_margin_m]``.
    max_velocity_mps, max_acceleration_mps2 : float
        Leg velocity and acceleration limits, m/s and m/s^2.
    servo_omega_rad_s : float
        Natural frequency of the second-order leg servo, in ``[1, 60]`` rad/s. Default
        ``2 pi 4 Hz``: the Moog rule of 3-4x the highest motion frequency of interest
        (REFERENCE.md), taken as 1-1.3 Hz. The upper bound is ``0.5 / dt`` at the 120 Hz
        loop (see ``_SERVO_OMEGA_RANGE``); at coarser loop steps the guard lowers its
        limits (:func:`~.servo.linear_command_limits`).
    servo_zeta : float
        Servo damping ratio, in ``[1, 10]``; default 1 (critically damped, no overshoot).
        An underdamped servo would overshoot its command past the stroke.
    servo_delay_s : float
        Transport delay of the servo, s (rounded to whole loop steps); default 0. The
        14 CFR Part 60 budget of 100-150 ms (REFERENCE.md) is for the whole chain.
    guard_margin_m : float
        The actuator guard keeps commanded lengths this far inside the limits, m.
    limiter_knee : float
        Fraction of the usable stroke (from the neutral length toward either end) where
        the smooth limiter's soft knee starts, in ``(0, 1)``.
    stale_timeout_s : float
        A command stream without a fresh sample for longer than this parks the platform.
        Default 0.1 s: six frames of the Moog host rate (60 Hz, REFERENCE.md).
    park_velocity_mps, park_acceleration_mps2 : float
        Leg velocity and acceleration of the return to neutral after a fault; at most the
        leg limits.
    name, description : str
        Labels for listings and recordings.
    """

    base_joints_m: np.ndarray
    platform_joints_m: np.ndarray
    neutral_height_m: float
    pilot_head_m: np.ndarray
    min_length_m: float
    max_length_m: float
    max_velocity_mps: float
    max_acceleration_mps2: float
    servo_omega_rad_s: float = _SERVO_OMEGA
    servo_zeta: float = _SERVO_ZETA
    servo_delay_s: float = 0.0
    guard_margin_m: float = 0.01
    limiter_knee: float = 0.8
    stale_timeout_s: float = 0.1
    park_velocity_mps: float = 0.15
    park_acceleration_mps2: float = 1.0
    name: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "base_joints_m", _frozen_array(self.base_joints_m, (6, 3), "base_joints_m"))
        set_(
            self,
            "platform_joints_m",
            _frozen_array(self.platform_joints_m, (6, 3), "platform_joints_m"),
        )
        set_(self, "pilot_head_m", _frozen_array(self.pilot_head_m, (3,), "pilot_head_m"))
        for key in _SCALARS:
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ConfigError(f"must be a number, not {type(v).__name__}", key=key)
            if not math.isfinite(v):
                raise ConfigError(f"must be finite (got {v})", key=key)
            set_(self, key, float(v))
        self._check_ranges()

    def _check_ranges(self) -> None:
        for key in ("base_joints_m", "platform_joints_m"):
            joints = getattr(self, key)
            # pairs may share a point (3-3 and 6-3 designs), all six may not
            if np.ptp(joints, axis=0).max() < 1e-6:
                raise ConfigError("all six joints are one point: no hexapod", key=key)
        if not np.hypot(self.platform_joints_m[:, 0], self.platform_joints_m[:, 1]).mean() > 0:
            raise ConfigError(
                "all on the platform's vertical axis: the platform cannot be turned",
                key="platform_joints_m",
            )

        def positive(key: str, hi: float = math.inf) -> None:
            v = getattr(self, key)
            if not 0.0 < v <= hi:
                raise ConfigError(f"must be in (0, {hi:g}] (got {v:g})", key=key)

        for key in (
            "neutral_height_m",
            "min_length_m",
            "max_velocity_mps",
            "max_acceleration_mps2",
            "stale_timeout_s",
        ):
            positive(key)
        w_lo, w_hi = _SERVO_OMEGA_RANGE
        if not w_lo <= self.servo_omega_rad_s <= w_hi:
            raise ConfigError(
                f"must be in [{w_lo:g}, {w_hi:g}] rad/s (got {self.servo_omega_rad_s:g}): "
                "a faster servo follows each loop step's held command as a jump, which the "
                "guard could keep out of saturation only by cutting the leg limits",
                key="servo_omega_rad_s",
            )
        z_lo, z_hi = _SERVO_ZETA_RANGE
        if not z_lo <= self.servo_zeta <= z_hi:
            raise ConfigError(
                f"must be in [{z_lo:g}, {z_hi:g}] (got {self.servo_zeta:g}): an underdamped "
                "servo overshoots its command, so the achieved leg length could pass the "
                "stroke limits",
                key="servo_zeta",
            )
        positive("park_velocity_mps", self.max_velocity_mps)
        positive("park_acceleration_mps2", self.max_acceleration_mps2)
        if not 0.0 <= self.servo_delay_s <= 1.0:
            raise ConfigError(
                f"must be in [0, 1] s (got {self.servo_delay_s:g})", key="servo_delay_s"
            )
        if not 0.0 < self.limiter_knee < 1.0:
            raise ConfigError(f"must be in (0, 1) (got {self.limiter_knee:g})", key="limiter_knee")
        if self.max_length_m <= self.min_length_m:
            raise ConfigError(
                f"must be > min_length_m = {self.min_length_m:g} (got {self.max_length_m:g})",
                key="max_length_m",
            )
        span = self.max_length_m - self.min_length_m
        if not 0.0 <= self.guard_margin_m < 0.25 * span:
            raise ConfigError(
                f"must be in [0, {0.25 * span:g}) m, a quarter of the stroke "
                f"(got {self.guard_margin_m:g})",
                key="guard_margin_m",
            )
        lo, hi = self.usable_stroke_m
        L0 = self.neutral_lengths_m
        if L0.min() <= lo or L0.max() >= hi:
            raise ConfigError(
                f"neutral leg lengths {L0.min():.4f}..{L0.max():.4f} m (from the joints and "
                f"neutral_height_m) are not inside the usable stroke ({lo:.4f}, {hi:.4f}) m "
                "= limits -+ guard_margin_m",
                key="min_length_m" if L0.min() <= lo else "max_length_m",
            )
        cond = _neutral_condition(self)
        if not cond < 1e6:
            raise ConfigError(
                f"the joints make a singular platform at neutral (Jacobian condition {cond:.3g})",
                key="platform_joints_m",
            )

    # -- derived quantities (cheap, computed on demand) ----------------------------------
    @property
    def neutral_p_BP_B(self) -> np.ndarray:
        """Neutral platform position ``(0, 0, -h)`` in {B}, shape ``(3,)``."""
        return np.array([0.0, 0.0, -self.neutral_height_m])

    @property
    def neutral_pose(self) -> np.ndarray:
        """Neutral pose ``(x, y, z, roll, pitch, yaw) = (0, 0, -h, 0, 0, 0)``, shape ``(6,)``."""
        return np.array([0.0, 0.0, -self.neutral_height_m, 0.0, 0.0, 0.0])

    @property
    def neutral_lengths_m(self) -> np.ndarray:
        """Leg lengths at neutral, shape ``(6,)``."""
        legs = self.platform_joints_m + self.neutral_p_BP_B - self.base_joints_m
        return np.sqrt(np.sum(legs * legs, axis=1))

    @property
    def usable_stroke_m(self) -> tuple[float, float]:
        """``(min_length_m + guard_margin_m, max_length_m - guard_margin_m)``."""
        return (self.min_length_m + self.guard_margin_m, self.max_length_m - self.guard_margin_m)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PlatformGeometry):
            return NotImplemented
        return platform_to_dict(self) == platform_to_dict(other)

    def __hash__(self) -> int:
        return hash(repr(sorted(platform_to_dict(self).items())))


def _neutral_condition(geom: PlatformGeometry) -> float:
    """2-norm condition number of the pose Jacobian at neutral, rotations scaled to metres.

    The quantity :func:`washout_sim.platform.kinematics.jacobian_condition` gives at
    ``geom.neutral_pose`` (tested equal), in numpy: validating a geometry needs no compiled
    kernel. At neutral ``R_BP = I`` and the Euler-rate map is the identity, so row ``i`` is
    ``(u_i, (P_i x u_i) / rho)``, ``u_i`` the unit leg vector, ``P_i`` the platform joint
    and ``rho`` the mean platform joint radius. ``inf`` when singular or not finite.
    """
    legs = geom.platform_joints_m + geom.neutral_p_BP_B - geom.base_joints_m
    with np.errstate(divide="ignore", invalid="ignore"):
        u = legs / np.sqrt(np.sum(legs * legs, axis=1))[:, None]
        rho = np.mean(np.hypot(geom.platform_joints_m[:, 0], geom.platform_joints_m[:, 1]))
        J = np.hstack([u, np.cross(geom.platform_joints_m, u) / rho])
    if not np.isfinite(J).all():
        return math.inf
    s = np.linalg.svd(J, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0.0 else math.inf


def hexapod_joints(
    base_radius_m: float,
    platform_radius_m: float,
    base_half_angle_deg: float,
    platform_half_angle_deg: float,
    azimuth_deg: float = 0.0,
    platform_joint_z_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Joints of a 6-6 hexapod with three joint pairs on the base and on the platform.

    Base pair ``k`` (k = 0, 1, 2) is centred at azimuth ``a_k = azimuth_deg + 120 k`` deg;
    its joints are legs ``2k`` (at ``a_k - base_half_angle_deg``) and ``2k+1`` (at
    ``a_k + base_half_angle_deg``). Leg ``2k`` runs to the platform pair centred at
    ``a_k - 60`` deg, leg ``2k+1`` to the one at ``a_k + 60`` deg, each to that pair's
    joint nearer to ``a_k`` (platform joint azimuth ``a_k -+ (60 - platform_half_angle_deg)``).
    Azimuth is measured from +x toward +y (right), so with ``azimuth_deg = 0`` the layout
    is mirror-symmetric about the x-z plane. Base joints lie in the plane ``z = 0`` of {B},
    platform joints in ``z = platform_joint_z_m`` of {P}.

    Returns
    -------
    base_joints_m, platform_joints_m : numpy.ndarray, shape ``(6, 3)``
    """
    centre = np.radians(azimuth_deg + 120.0 * np.array([0, 0, 1, 1, 2, 2]))
    side = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
    ab = centre + side * math.radians(base_half_angle_deg)
    ap = centre + side * math.radians(60.0 - platform_half_angle_deg)
    base = np.stack([base_radius_m * np.cos(ab), base_radius_m * np.sin(ab), np.zeros(6)], 1)
    plat = np.stack(
        [
            platform_radius_m * np.cos(ap),
            platform_radius_m * np.sin(ap),
            np.full(6, platform_joint_z_m),
        ],
        1,
    )
    return base, plat


def _vector(r: TableReader, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """A numeric array of ``shape`` from a TOML array (nested for 2-D)."""
    v = r.data[key]

    def ok(x: Any, depth: int) -> bool:
        if depth == len(shape):
            return isinstance(x, int | float) and not isinstance(x, bool)
        return isinstance(x, list) and len(x) == shape[depth] and all(ok(y, depth + 1) for y in x)

    if not ok(v, 0):
        form = "[x, y, z]" if len(shape) == 1 else f"{shape[0]} arrays [x, y, z]"
        raise r.error(key, f"must be an array of {form} numbers (no booleans)")
    arr = np.array(v, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise r.error(key, "must be finite")
    return arr


def _check_required(r: TableReader) -> None:
    """Every required key that is missing, in one error (a new platform file lacks
    several at once)."""
    d = r.data
    missing = []
    explicit = [k for k in ("base_joints_m", "platform_joints_m") if k in d]
    if explicit or not any(k in d for k in _PARAMETRIC):
        if not explicit and not any(k in d for k in _PARAMETRIC):
            missing.append("base_joints_m and platform_joints_m (or the parametric form: "
                           "base_radius_m, platform_radius_m, base_half_angle_deg, "
                           "platform_half_angle_deg)")  # fmt: skip
        else:
            missing += [k for k in ("base_joints_m", "platform_joints_m") if k not in d]
    else:
        missing += [k for k in _PARAMETRIC[:4] if k not in d]
    missing += [k for k in ("neutral_height_m", "pilot_head_m") if k not in d]
    if "stroke_m" not in d:
        missing += [k for k in ("min_length_m", "max_length_m") if k not in d]
    missing += [k for k in ("max_velocity_mps", "max_acceleration_mps2") if k not in d]
    if len(missing) > 1:
        first = missing[0].split(" ", 1)[0]
        raise r.error(first, f"required keys are missing: {'; '.join(missing)} "
                      "(washout-sim platform show prints a complete file)")  # fmt: skip


def platform_from_dict(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None = None,
    text: str | None = None,
    name: str = "",
) -> PlatformGeometry:
    """Build and validate a geometry from parsed TOML (see the module docstring).

    Parameters
    ----------
    data : Mapping
        The top-level table.
    file : str or os.PathLike, optional
        Source file, for error messages.
    text : str, optional
        Source text, to report the line of a bad key.
    name : str
        Name used when the table has no ``name`` key.

    Returns
    -------
    PlatformGeometry

    Raises
    ------
    ConfigError
        Naming the key (and file and line when known).
    """
    if not isinstance(data, Mapping):
        raise ConfigError("platform geometry must be a table", file=file)
    r = TableReader(data, file=file, text=text)
    _check_required(r)
    explicit = [k for k in ("base_joints_m", "platform_joints_m") if r.has(k)]
    parametric = [k for k in _PARAMETRIC if r.has(k)]
    if explicit and parametric:
        raise r.error(
            parametric[0],
            "give either base_joints_m/platform_joints_m or the "
            "parametric keys (base_radius_m, ...), not both",
        )
    if explicit:
        for k in ("base_joints_m", "platform_joints_m"):
            if not r.has(k):
                raise r.error(k, "required key is missing")
        base = _vector(r, "base_joints_m", (6, 3))
        plat = _vector(r, "platform_joints_m", (6, 3))
    elif parametric:
        base, plat = hexapod_joints(
            r.number("base_radius_m", lo=0.0, lo_open=True),
            r.number("platform_radius_m", lo=0.0, lo_open=True),
            r.number("base_half_angle_deg", lo=0.0, hi=60.0),
            r.number("platform_half_angle_deg", lo=0.0, hi=60.0),
            r.number("azimuth_deg", 0.0, lo=-360.0, hi=360.0),
            r.number("platform_joint_z_m", 0.0, lo=-1.0, hi=1.0),
        )
    else:
        raise r.error(
            "base_joints_m",
            "required key is missing (or give the parametric "
            "form: base_radius_m, platform_radius_m, ...)",
        )

    values: dict[str, Any] = {}
    h = r.number("neutral_height_m", lo=0.0, lo_open=True)
    values["neutral_height_m"] = h
    if not r.has("pilot_head_m"):
        raise r.error("pilot_head_m", "required key is missing")
    values["pilot_head_m"] = _vector(r, "pilot_head_m", (3,))
    if r.has("stroke_m"):
        if r.has("min_length_m") or r.has("max_length_m"):
            raise r.error("stroke_m", "give either stroke_m or min_length_m and max_length_m")
        stroke = r.number("stroke_m", lo=0.0, lo_open=True)
        legs = plat + np.array([0.0, 0.0, -h]) - base
        L0 = np.sqrt(np.sum(legs * legs, axis=1))
        if L0.max() - L0.min() > 1e-9 * L0.max():
            raise r.error(
                "stroke_m",
                "needs six equal neutral legs; give min_length_m and max_length_m instead",
            )
        values["min_length_m"] = float(L0.mean() - 0.5 * stroke)
        values["max_length_m"] = float(L0.mean() + 0.5 * stroke)
    else:
        values["min_length_m"] = r.number("min_length_m")
        values["max_length_m"] = r.number("max_length_m")
    defaults = {f.name: f.default for f in fields(PlatformGeometry)}
    for key in _SCALARS:
        if key not in values:
            d = defaults[key]
            values[key] = r.number(key) if d is MISSING else r.number(key, d)
    values["name"] = r.string("name", name)
    values["description"] = r.string("description", "")
    r.check_unknown()
    try:
        return PlatformGeometry(base_joints_m=base, platform_joints_m=plat, **values)
    except ConfigError as exc:
        raise r.error(exc.key, exc.reason) from None


def platform_from_toml(
    text: str, *, file: str | os.PathLike[str] | None = None, name: str = ""
) -> PlatformGeometry:
    """Parse and validate a geometry from TOML text (see the module docstring)."""
    return platform_from_dict(parse_toml(text, file=file), file=file, text=text, name=name)


def preset_names() -> tuple[str, ...]:
    """Names of the built-in platform presets."""
    from washout_sim.platform.presets import PRESETS

    return tuple(PRESETS)


def load_platform(spec: str | os.PathLike[str]) -> PlatformGeometry:
    """Load a platform from a preset name or a TOML file.

    Parameters
    ----------
    spec : str or os.PathLike
        A preset name (``"default"``) or the path of a ``.toml`` file. A ``Path``, a
        string ending in ``.toml`` or naming an existing file is a file.

    Returns
    -------
    PlatformGeometry

    Raises
    ------
    ConfigError
        Unknown preset (listing the presets), unreadable file, bad TOML, bad keys or values.

    Examples
    --------
    >>> load_platform("default").name
    'default'
    """
    from washout_sim.platform.presets import PRESETS

    is_path = isinstance(spec, os.PathLike)
    text_spec = os.fspath(spec)
    if not is_path and text_spec in PRESETS:
        return platform_from_toml(PRESETS[text_spec], file=f"<preset {text_spec}>", name=text_spec)
    if is_path or text_spec.endswith(".toml") or Path(text_spec).is_file():
        path = Path(text_spec)
        if not path.is_file():
            raise ConfigError("platform file not found", file=path)
        data, text = load_toml(path)
        return platform_from_dict(data, file=path, text=text, name=path.stem)
    raise ConfigError(
        f"unknown platform preset {text_spec!r}; presets: {', '.join(PRESETS)} (or a .toml file)",
        key="platform",
    )


def platform_to_dict(geom: PlatformGeometry) -> dict[str, Any]:
    """The resolved geometry as plain TOML/JSON-ready values (explicit joint form).

    Keys are those of the file format (joints as nested lists); feeding the result to
    :func:`platform_from_dict` gives an equal geometry.
    """
    out: dict[str, Any] = {"name": geom.name}
    if geom.description:
        out["description"] = geom.description
    out["base_joints_m"] = geom.base_joints_m.tolist()
    out["platform_joints_m"] = geom.platform_joints_m.tolist()
    out["pilot_head_m"] = geom.pilot_head_m.tolist()
    for key in _SCALARS:
        out[key] = getattr(geom, key)
    return out
