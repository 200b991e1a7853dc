"""Otolith model: perceived specific force from specific force, per axis.

Young & Meiry (1968), in the time-constant form quoted in REFERENCE.md::

    f_hat / f = K (tau_A s + 1) / ((tau_L s + 1)(tau_S s + 1))
    K = 0.4, tau_A = 13.2 s, tau_L = 5.33 s, tau_S = 0.66 s

The static gain is ``K`` (0.4); between the break frequencies (0.19 and 1.5 rad/s) the gain
rises towards ``K tau_A / tau_L`` = 0.99 (it peaks near 0.9), so transients in the manoeuvre
band are perceived at about twice the weight of sustained specific force (gravity included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from washout_sim.maths.lti import ContinuousTF
from washout_sim.perception.organ import AxisOrgan, OrganParams

__all__ = ["OtolithParams", "Otolith"]


@dataclass(frozen=True)
class OtolithParams(OrganParams):
    """Otolith model parameters (Young & Meiry 1968, via REFERENCE.md).

    Parameters
    ----------
    gain : float
        Static gain ``K``, dimensionless (0.4).
    tau_lead : float
        Lead time constant ``tau_A``, s (13.2).
    tau_long : float
        Long lag time constant ``tau_L``, s (5.33).
    tau_short : float
        Short lag time constant ``tau_S``, s (0.66).
    omega_warp : float
        Tustin pre-warp frequency, rad/s. 1 rad/s is the geometric centre of the OMCT band
        0.1-10 rad/s; a discretisation choice, not physiology.
    """

    gain: float = 0.4
    tau_lead: float = 13.2
    tau_long: float = 5.33
    tau_short: float = 0.66
    omega_warp: float = 1.0

    @property
    def dc_gain(self) -> float:
        """Static gain ``H(0)`` = ``K``."""
        return float(self.gain)

    def transfer_function(self) -> ContinuousTF:
        """The continuous design ``K (tau_A s + 1) / ((tau_L s + 1)(tau_S s + 1))``."""
        num = (self.gain * self.tau_lead, self.gain)
        den = tuple(np.polymul((self.tau_long, 1.0), (self.tau_short, 1.0)))
        return ContinuousTF(num, den, omega_warp=self.omega_warp)


class Otolith(AxisOrgan):
    """Three-axis otolith model (x, y, z specific force), discretised by Tustin.

    Parameters
    ----------
    dt : float
        Sample time, s.
    params : OtolithParams, optional

    Notes
    -----
    The same transfer function acts on each body axis independently (:class:`AxisOrgan`:
    ``reset``, ``step`` and ``run`` on specific force, m/s^2). A NaN fed to :meth:`step` or
    :meth:`run` stays in the state until :meth:`reset`;
    :func:`washout_sim.perception.perceive` bridges NaN gaps.

    Examples
    --------
    >>> oto = Otolith(dt=1 / 120)
    >>> oto.reset(np.array([0.0, 0.0, -9.80665]))
    >>> oto.step(np.array([0.0, 0.0, -9.80665]))[2].round(4)  # static gain K = 0.4
    np.float64(-3.9227)
    """

    params_type = OtolithParams
