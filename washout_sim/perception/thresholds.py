"""Vestibular perception thresholds, per cue axis, in SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = ["PerceptionThresholds", "AXES"]

#: Cue axis names, in the order of the columns of ``f`` (x, y, z) then ``w`` (p, q, r).
AXES: tuple[str, ...] = ("f_x", "f_y", "f_z", "w_roll", "w_pitch", "w_yaw")


@dataclass(frozen=True)
class PerceptionThresholds:
    """Perception thresholds for specific force (m/s^2) and body rate (rad/s).

    Defaults: linear, Benson et al. 1986 (Aviat Space Environ Med 57:1088): x 0.063,
    y 0.057, z 0.154 m/s^2. Angular, Benson et al. 1989 (ASEM 60:205): roll 2.04,
    pitch 2.07, yaw 1.5 deg/s (stored here in rad/s).
    """

    f_x: float = 0.063
    f_y: float = 0.057
    f_z: float = 0.154
    w_roll: float = math.radians(2.04)
    w_pitch: float = math.radians(2.07)
    w_yaw: float = math.radians(1.5)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"threshold {f.name} must be a positive number, got {value!r}")

    def as_tuple(self) -> tuple[float, ...]:
        """Thresholds in :data:`AXES` order, shape ``(6,)``."""
        return tuple(float(getattr(self, a)) for a in AXES)
