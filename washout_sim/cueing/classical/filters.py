"""Continuous-time designs of the classical washout's linear filters.

Each function returns :class:`~washout_sim.maths.lti.ContinuousTF` objects; the washout
discretises them once (Tustin, pre-warped at the filter's natural frequency). The input
gains are not part of these transfer functions: they act before the smooth input limit.

Translational channel (seed eq. 5), per axis, from the base-frame acceleration demand::

    HP(s) = s^2 / (s^2 + 2 zeta w s + w^2) * s / (s + w_b)      (w_b = 0: first factor only)

Position, velocity and acceleration are ``HP/s^2``, ``HP/s`` and ``HP``: three proper
transfer functions of the same input rather than one filter and two numerical
integrators. Why: the bilinear map is a substitution ``s -> c (z-1)/(z+1)``, so with one
pre-warp constant ``c`` for all three, the discrete position is exactly the discrete
acceleration integrated twice by the (warped) trapezoidal rule -- the three outputs are
mutually consistent by construction -- and each is a stable filter whose state is the
whole channel state, so the position of a third-order channel provably returns to zero
(an explicit integrator would carry any rounding or limiter-induced offset forever).
"""

from __future__ import annotations

import numpy as np

from washout_sim.cueing.classical.params import RotationalAxis, Tilt, TranslationalAxis
from washout_sim.maths.lti import ContinuousTF

__all__ = ["translational_tfs", "tilt_tf", "rotational_tf"]


def _hp_den(omega: float, zeta: float, omega_b: float) -> tuple[float, ...]:
    den = np.array([1.0, 2.0 * zeta * omega, omega * omega])
    if omega_b > 0.0:
        den = np.polymul(den, [1.0, omega_b])
    return tuple(float(c) for c in den)


def translational_tfs(axis: TranslationalAxis) -> tuple[ContinuousTF, ContinuousTF, ContinuousTF]:
    """Position, velocity and acceleration per unit acceleration demand (seed eq. 5).

    Parameters
    ----------
    axis : TranslationalAxis

    Returns
    -------
    (position, velocity, acceleration) : tuple of ContinuousTF
        ``HP/s^2`` (m per m/s^2), ``HP/s`` and ``HP``; all warped at ``omega_hp``.
    """
    den = _hp_den(axis.omega_hp, axis.zeta_hp, axis.omega_b)
    n = len(den) - 1  # HP = s^n / den
    w = axis.omega_hp
    return (
        ContinuousTF((1.0,) + (0.0,) * (n - 2), den, w),
        ContinuousTF((1.0,) + (0.0,) * (n - 1), den, w),
        ContinuousTF((1.0,) + (0.0,) * n, den, w),
    )


def tilt_tf(tilt: Tilt) -> ContinuousTF:
    """Tilt-coordination low-pass ``w^2 / (s^2 + 2 zeta w s + w^2)`` (seed eq. 6).

    Unit gain: ``k2`` acts on its input (so a gain of 0 gives exactly zero, and no filter
    design depends on it). Its output is the sustained specific force that the tilt must
    reproduce, m/s^2; the tilt angle is ``atan`` of it over ``G``. Warped at ``omega_lp``.
    """
    w = tilt.omega_lp
    return ContinuousTF((w * w,), (1.0, 2.0 * tilt.zeta_lp * w, w * w), w)


def rotational_tf(axis: RotationalAxis) -> ContinuousTF:
    """Body-rate high-pass ``s^2/(s^2 + 2 zeta w s + w^2)`` (times ``s/(s + w_b)``).

    Unit gain: the input gain acts before it. Warped at ``omega_hp``.
    """
    den = _hp_den(axis.omega_hp, axis.zeta_hp, axis.omega_b)
    return ContinuousTF((1.0,) + (0.0,) * (len(den) - 1), den, axis.omega_hp)
