"""Vestibular perception thresholds, per cue axis, in SI units.

Two sets (both in REFERENCE.md, "Perception thresholds", with their sources); the
fidelity score is reported under each (:mod:`washout_sim.metrics.score`):

- :class:`PerceptionThresholds` (default): the *measured* thresholds of Benson et al.
  (1986, 1989). The cue metrics apply them to the *raw* signals, in the diagnostic
  per-sample false-cue figures (``*.raw_false_cue_*``), as the floor below which an
  aircraft axis counts as still, and to the perceived signals for ``score.measured``.
- :func:`scoring_thresholds`: the larger *design* values used for washout tuning
  (attributed to Reid & Nahon, *unverified* in REFERENCE.md). The cue metrics apply them to
  the *perceived* signals: the reported false- and missing-cue episodes and ``score``,
  the score tuning and the CI gate rank by. A washout
  designed to keep tilt coordination below the tilt-rate limit (3 deg/s in both presets,
  "tilt rate limit ~3 deg/s" in the same source) must not be scored as a false rotation:
  the design values (roll 3.0, pitch 3.6 deg/s) are at or above that limit, the measured
  ones (roll 2.04, pitch 2.07 deg/s) are not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = ["PerceptionThresholds", "AXES", "scoring_thresholds"]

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


def scoring_thresholds() -> PerceptionThresholds:
    """The design thresholds used to score perceived cues.

    0.17 m/s^2 (x, y), 0.28 m/s^2 (z); roll 3.0, pitch 3.6, yaw 2.6 deg/s: values often used
    for washout tuning, attributed to Reid & Nahon (*unverified*, REFERENCE.md).

    Returns
    -------
    PerceptionThresholds
    """
    return PerceptionThresholds(
        f_x=0.17,
        f_y=0.17,
        f_z=0.28,
        w_roll=math.radians(3.0),
        w_pitch=math.radians(3.6),
        w_yaw=math.radians(2.6),
    )
