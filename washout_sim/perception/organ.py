"""What the otolith and canal models share: one organ's filter on each body axis.

An organ (:mod:`~washout_sim.perception.otolith`, :mod:`~washout_sim.perception.canals`)
is a parameter set that gives a continuous transfer function, acting on the three body
axes independently; :class:`AxisOrgan` discretises it by Tustin and filters a cue
through it, sample by sample or a whole array at once.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, ClassVar

import numpy as np

from washout_sim.maths.lti import FilterBank

__all__ = ["AxisOrgan", "OrganParams", "check_positive"]


def check_positive(obj: object, names: tuple[str, ...]) -> None:
    """Raise ValueError unless each field ``names`` of ``obj`` is a finite number > 0."""
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise ValueError(
                f"{type(obj).__name__}.{name} must be a positive number, got {value!r}"
            )


class OrganParams:
    """Mixin of an organ's parameter dataclass: every field a finite number > 0, checked
    when it is built (ValueError naming the first that is not)."""

    def __post_init__(self) -> None:
        check_positive(self, tuple(f.name for f in fields(self)))


class AxisOrgan:
    """An organ's transfer function on each of the three body axes, discretised by Tustin.

    Parameters
    ----------
    dt : float
        Sample time, s.
    params : optional
        The organ's parameter set (default: :attr:`params_type`'s defaults).

    Notes
    -----
    The cue and the perceived cue are in the organ's unit (specific force m/s^2, body rate
    rad/s). :meth:`step` is allocation-free; :meth:`run` filters a whole array from the
    current state and agrees with stepping to rounding.
    """

    #: The parameter set's class (its ``transfer_function()`` gives the filter).
    params_type: ClassVar[type]

    def __init__(self, dt: float, params: Any = None) -> None:
        self.params = self.params_type() if params is None else params
        self.dt = float(dt)
        self.bank = FilterBank([self.params.transfer_function()] * 3, self.dt)

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Reset to rest, or to the steady state for a constant cue ``x0`` (3,)."""
        self.bank.reset(None if x0 is None else np.asarray(x0, dtype=float))

    def step(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Advance one sample: the cue ``x`` (3,) -> the perceived cue (3,)."""
        return self.bank.step(x, out)

    def run(self, x: np.ndarray) -> np.ndarray:
        """Filter a cue ``x`` (n, 3) -> the perceived cue (n, 3)."""
        return self.bank.run(x)
