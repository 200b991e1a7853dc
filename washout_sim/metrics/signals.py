"""The input of the cue metrics: aircraft and cab cues plus platform usage, over one run."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CueSignals"]

_ARRAYS: dict[str, int | None] = {
    # name -> number of columns (None: 1-D)
    "f_aircraft": 3,
    "w_aircraft": 3,
    "f_cab": 3,
    "w_cab": 3,
    "tilt": 2,
    "tilt_rate": 2,
    "leg_length": 6,
    "leg_velocity": 6,
    "leg_acceleration": 6,
    "fk_residual": None,
}


@dataclass(frozen=True, eq=False)
class CueSignals:
    """Cue and platform histories of one run, uniformly sampled.

    Parameters
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Sample times, s, strictly increasing with a constant step.
    f_aircraft, f_cab : numpy.ndarray, shape ``(n, 3)``
        Specific force at the pilot's head, body FRD, m/s^2, gravity reaction included
        (level rest reads ``(0, 0, -9.80665)``), in the aircraft and in the cab.
    w_aircraft, w_cab : numpy.ndarray, shape ``(n, 3)``
        Body rates (p, q, r), rad/s, aircraft and cab.
    tilt : numpy.ndarray, shape ``(n, 2)``
        Tilt-coordination angles (roll, pitch), rad.
    tilt_rate : numpy.ndarray, shape ``(n, 2)``
        Their rates, rad/s.
    tilt_rate_limit : float
        Tilt rate limit, rad/s; ``0`` means none.
    leg_length : numpy.ndarray, shape ``(n, 6)``
        Achieved actuator lengths, m.
    leg_length_min, leg_length_max : float
        Actuator length limits, m.
    leg_velocity, leg_acceleration : numpy.ndarray, shape ``(n, 6)``
        Actuator velocities (m/s) and accelerations (m/s^2).
    leg_velocity_max, leg_acceleration_max : float
        Their limits (magnitudes), m/s and m/s^2.
    limiter_interventions : int
        How many times the safety limiter acted.
    fk_residual : numpy.ndarray, shape ``(n,)``
        Forward-kinematics residual per sample, m.

    Notes
    -----
    Arrays are copied to read-only float arrays, except float64 arrays that are already
    read-only, which are kept as they are (a long run's histories are not duplicated; the
    caller promises not to change them). Non-finite samples are allowed (a park after a
    fault); the metrics skip them and say so.
    """

    t: np.ndarray
    f_aircraft: np.ndarray
    w_aircraft: np.ndarray
    f_cab: np.ndarray
    w_cab: np.ndarray
    tilt: np.ndarray
    tilt_rate: np.ndarray
    tilt_rate_limit: float
    leg_length: np.ndarray
    leg_length_min: float
    leg_length_max: float
    leg_velocity: np.ndarray
    leg_velocity_max: float
    leg_acceleration: np.ndarray
    leg_acceleration_max: float
    limiter_interventions: int
    fk_residual: np.ndarray

    def __post_init__(self) -> None:
        t = _frozen_array(self.t)
        if t.ndim != 1 or t.shape[0] < 2:
            raise ValueError(f"t must have shape (n,) with n >= 2, got {t.shape}")
        if not np.isfinite(t).all():
            raise ValueError("t must be finite")
        step = np.diff(t)
        dt = finite_median(step)
        if not dt > 0.0 or (step <= 0.0).any():
            raise ValueError("t must be strictly increasing")
        if np.abs(step - dt).max() > 1e-3 * dt:
            raise ValueError("t must be uniformly sampled (the perception filters assume it)")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "_dt", dt)  # what dt gives: the median of t's steps (kept)
        n = t.shape[0]
        for name, cols in _ARRAYS.items():
            a = _frozen_array(getattr(self, name))
            want = (n,) if cols is None else (n, cols)
            if a.shape != want:
                raise ValueError(f"{name} must have shape {want}, got {a.shape}")
            object.__setattr__(self, name, a)
        for name in ("tilt_rate_limit", "leg_length_min", "leg_length_max"):
            _finite(name, getattr(self, name))
        if self.tilt_rate_limit < 0.0:
            raise ValueError("tilt_rate_limit must be >= 0 (0 = no limit)")
        if not self.leg_length_max > self.leg_length_min:
            raise ValueError("leg_length_max must exceed leg_length_min")
        for name in ("leg_velocity_max", "leg_acceleration_max"):
            if not _finite(name, getattr(self, name)) > 0.0:
                raise ValueError(f"{name} must be positive")
        n_int = self.limiter_interventions
        if isinstance(n_int, bool) or not isinstance(n_int, int | np.integer) or n_int < 0:
            raise ValueError(f"limiter_interventions must be an int >= 0, got {n_int!r}")
        object.__setattr__(self, "limiter_interventions", int(n_int))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """Sample time, s: the median step of ``t``."""
        return self._dt


def _frozen_array(x: object) -> np.ndarray:
    if isinstance(x, np.ndarray) and x.dtype == np.float64 and not x.flags.writeable:
        return x
    a = np.array(x, dtype=float)
    a.setflags(write=False)
    return a


def finite_median(x: np.ndarray) -> float:
    """``np.median(x)`` of a finite 1-D ``x``, the same value, without its NaN check.

    ``np.median`` checks for NaN through ``numpy.ma``, which it imports: 20 ms of the first
    run summary in every process (the motion process's close). The rest is numpy's: the
    same partition (its ``kth``, the last element's included: with equal values, 0.0 and
    -0.0, it decides which lands in the middle) and ``np.mean`` of the middle one or two.
    """
    n = x.shape[0]
    k = n // 2
    if n % 2:
        return float(np.mean(np.partition(x, [k, -1])[k : k + 1]))
    return float(np.mean(np.partition(x, [k - 1, k, -1])[k - 1 : k + 1]))


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)
