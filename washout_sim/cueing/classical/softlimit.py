"""Smooth input limit: exactly linear for small inputs, tanh-shaped towards an asymptote.

A hard clip would put a corner (a jerk spike, felt as a bump) into the cue whenever the
input crosses the limit. This limit is the identity up to a knee at half the asymptote and
then bends smoothly towards the asymptote::

    y = x                                          for |x| <= a,  a = limit / 2
    y = sign(x) (a + (L - a) tanh((|x| - a) / (L - a)))   beyond

It is continuous with its first and second derivatives at the knee (tanh'(0) = 1,
tanh''(0) = 0), monotonic, odd, and ``|y| < L`` for every finite input (``tanh`` rounds to
1 beyond about 19 (L - a), so there ``|y| = L``). Keeping it exactly linear
below the knee means small cues (and the frequency-response checks) see no distortion at
all, and a washout gain is exactly the gain for ordinary manoeuvres.

:func:`soft_limit_scalar` is a compiled kernel (``washout_sim.infra.jit``), called per step by
the washout's kernel; :func:`soft_limit` applies the same compiled formula elementwise, so
the batch and the per-step paths agree bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from washout_sim.infra.jit import njit

__all__ = ["KNEE_FRACTION", "soft_limit", "soft_limit_scalar"]

#: Knee of the limit as a fraction of its asymptote.
KNEE_FRACTION = 0.5


@njit
def soft_limit_scalar(x: float, limit: float) -> float:
    """:func:`soft_limit` for one float (the per-step path; callable from kernels)."""
    a = KNEE_FRACTION * limit
    ax = abs(x)
    if ax <= a:
        return x
    b = limit - a
    y = a + b * math.tanh((ax - a) / b)
    return y if x > 0.0 else -y


def soft_limit(x: np.ndarray, limit: float) -> np.ndarray:
    """Smooth limit of ``x`` to ``(-limit, limit)``, identity for ``|x| <= limit / 2``.

    Parameters
    ----------
    x : array_like
        Any shape.
    limit : float
        Asymptote, > 0.

    Returns
    -------
    numpy.ndarray
        Same shape as ``x``; bit for bit equal to :func:`soft_limit_scalar` elementwise.

    Examples
    --------
    >>> soft_limit([1.0, 3.5, 1e9], 6.0).round(4).tolist()
    [1.0, 3.4954, 6.0]
    """
    x = np.asarray(x, dtype=float)
    y = np.empty(x.shape)
    # Every sample through the scalar kernel, so that the batch and the per-step paths
    # agree bit for bit (math.tanh and np.tanh may differ by an ulp).
    _soft_limit_into(x.ravel(), float(limit), y.reshape(-1))
    return y


@njit
def _soft_limit_into(x, limit, y):
    """``y[i] = soft_limit_scalar(x[i], limit)`` for 1-D ``x``, ``y`` of equal length."""
    for i in range(x.shape[0]):
        y[i] = soft_limit_scalar(x[i], limit)
