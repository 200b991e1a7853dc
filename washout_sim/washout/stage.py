"""The washout stage interface, and the factory that picks an algorithm by name."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from washout_sim.config_error import ConfigError
from washout_sim.washout.classical import ClassicalWashout, WashoutOutput, WashoutRun
from washout_sim.washout.params import WashoutParams

__all__ = ["Washout", "make_washout"]


class Washout(Protocol):
    """What the pipeline needs from any washout algorithm.

    ``step`` maps one sample of aircraft cues (``f_A`` (3,), ``w_A`` (3,)) to the commanded
    platform motion, allocation-free; ``run`` does the same over ``(n, 3)`` arrays and
    equals stepping to 1e-12; ``reset()`` returns to the neutral (level-flight) state and
    ``reset(f_A, w_A)`` to the steady state of that sample held (True if it could);
    ``apply_limit(scale)`` is the limiter's anti-windup hook.
    """

    params: WashoutParams
    dt: float
    output: WashoutOutput

    def reset(self, f_A: np.ndarray | None = None, w_A: np.ndarray | None = None) -> bool: ...

    def step(self, f_A: np.ndarray, w_A: np.ndarray) -> WashoutOutput: ...

    def run(self, f_A: np.ndarray, w_A: np.ndarray) -> WashoutRun: ...

    def apply_limit(self, scale: float) -> None: ...


_ALGORITHMS = {"classical": ClassicalWashout}


def make_washout(params: WashoutParams, dt: float) -> Washout:
    """Build the washout stage for ``params.algorithm``.

    Parameters
    ----------
    params : WashoutParams
    dt : float
        Loop sample time, s.

    Returns
    -------
    Washout

    Raises
    ------
    ConfigError
        If the algorithm is unknown, or a filter frequency is not below Nyquist for ``dt``.
    """
    cls = _ALGORITHMS.get(params.algorithm)
    if cls is None:
        raise ConfigError(
            f"unknown algorithm {params.algorithm!r}; known: {', '.join(_ALGORITHMS)}",
            key="algorithm",
        )
    return cls(params, dt)
