"""First-harmonic least-squares fit over whole periods.

``y(t) ~ a sin(w t) + b cos(w t) + c + d (t - t_mid)``: the first harmonic with an offset
(gravity, a tilt's mean) and a slow drift (what is left of a transient whose time constant
is long against the window), fitted by least squares. The harmonic is returned as the
phasor ``Y = a + j b`` (so ``a sin + b cos = Im(Y e^{j w t})``); the gain and phase of a
test are the ratio of the output's phasor to the input's. The residual, RMS of what the
model leaves over the RMS of the harmonic, is a nonlinearity indicator: a linear
response leaves rounding-size residuals, a limiter or a rate limit leaves percents.
"""

from __future__ import annotations

import numpy as np

__all__ = ["first_harmonic"]


def first_harmonic(t: np.ndarray, y: np.ndarray, omega: float) -> tuple[complex, float]:
    """Fit the first harmonic of ``y(t)`` at ``omega``.

    Parameters
    ----------
    t, y : numpy.ndarray, shape ``(n,)``
        Samples (whole periods; ``n >= 4``).
    omega : float
        rad/s.

    Returns
    -------
    phasor : complex
        ``a + j b`` of ``a sin(w t) + b cos(w t)``.
    residual : float
        RMS of the fit's residual over the RMS of the harmonic (``|Y| / sqrt 2``); NaN when
        ``y`` is not finite, inf when the harmonic is zero and the residual is not.

    Examples
    --------
    >>> t = np.arange(1200) / 120.0
    >>> Y, r = first_harmonic(t, 2.0 * np.sin(np.pi * t + 0.5) + 3.0, np.pi)
    >>> round(abs(Y), 12), round(float(np.angle(Y)), 12), bool(r < 1e-12)
    (2.0, 0.5, True)
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if not np.isfinite(y).all():
        return complex(np.nan, np.nan), float("nan")
    tc = t - 0.5 * (t[0] + t[-1])
    M = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), tc])
    coef, *_ = np.linalg.lstsq(M, y, rcond=None)
    rest = y - M @ coef
    Y = complex(coef[0], coef[1])
    rms_h = abs(Y) / np.sqrt(2.0)
    rms_r = float(np.sqrt(np.mean(rest * rest)))
    if rms_h == 0.0:
        return Y, 0.0 if rms_r == 0.0 else float("inf")
    return Y, rms_r / rms_h
