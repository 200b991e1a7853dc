"""Semicircular canal model: perceived angular velocity from angular velocity, per axis.

Telban & Cardullo (2005), NASA CR-2005-213747 (*unverified* in REFERENCE.md): torsion
pendulum with adaptation and a rate (lead) term::

    w_hat / w = tau_L tau_a s^2 (tau_lead s + 1) / ((tau_L s + 1)(tau_a s + 1)(tau_S s + 1))
    tau_L = 5.73 s, tau_a = 80 s, tau_S = 0.005 s, tau_lead = 0.06 s

Form chosen: the numerator ``tau_L tau_a s^2`` makes the band gain (between 1/tau_L and
1/tau_lead rad/s) unity and the static gain zero, so a sustained rotation is washed out with
the cupula (tau_L) and adaptation (tau_a) time constants. This is the product of two
first-order high-passes ``tau s/(tau s + 1)`` with the lead-lag ``(tau_lead s + 1)/(tau_S s
+ 1)``; the same polynomial form appears in public re-implementations of the Telban &
Cardullo canal (coefficients ``5.73 * 80 s^2 (1 + 0.06 s) / ((1 + 80 s)(1 + 5.73 s)(1 +
0.005 s))``). The report itself was not available to check.

Discretisation: ``tau_S`` = 0.005 s is a pole at 200 rad/s, above the 120 Hz loop's
frequencies of interest but below its Nyquist frequency (377 rad/s). Tustin keeps it stable
(it maps to z = 0.09 at 120 Hz) but warps its frequency axis: the discrete filter at digital
frequency w responds like the continuous one at (2/T') tan(w T'/2), so the 200 rad/s corner
appears near 167 rad/s. Below 10 rad/s the warp is under 0.06 % in frequency, far inside
the OMCT-style tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from washout_sim.maths.lti import ContinuousTF
from washout_sim.perception.organ import AxisOrgan, OrganParams

__all__ = ["CanalParams", "SemicircularCanals"]


@dataclass(frozen=True)
class CanalParams(OrganParams):
    """Semicircular canal parameters (Telban & Cardullo 2005, *unverified*).

    Parameters
    ----------
    tau_long : float
        Cupula long time constant ``tau_L``, s (5.73).
    tau_adapt : float
        Adaptation time constant ``tau_a``, s (80).
    tau_short : float
        Short time constant ``tau_S``, s (0.005).
    tau_lead : float
        Rate-sensitivity lead, s (0.06).
    omega_warp : float
        Tustin pre-warp frequency, rad/s (centre of the OMCT band; a discretisation choice).
    """

    tau_long: float = 5.73
    tau_adapt: float = 80.0
    tau_short: float = 0.005
    tau_lead: float = 0.06
    omega_warp: float = 1.0

    @property
    def dc_gain(self) -> float:
        """Static gain ``H(0)``: zero (a sustained rotation is not perceived)."""
        return 0.0

    def transfer_function(self) -> ContinuousTF:
        """The continuous design (see the module docstring)."""
        k = self.tau_long * self.tau_adapt
        num = tuple(np.polymul((k * self.tau_lead, k), (1.0, 0.0, 0.0)))
        den = tuple(
            np.polymul(
                np.polymul((self.tau_long, 1.0), (self.tau_adapt, 1.0)), (self.tau_short, 1.0)
            )
        )
        return ContinuousTF(num, den, omega_warp=self.omega_warp)


class SemicircularCanals(AxisOrgan):
    """Three-axis canal model (roll p, pitch q, yaw r body rates), discretised by Tustin.

    Parameters
    ----------
    dt : float
        Sample time, s.
    params : CanalParams, optional

    Notes
    -----
    One transfer function per body axis, no cross-coupling (:class:`AxisOrgan`: ``reset``,
    ``step`` and ``run`` on body rates, rad/s).
    """

    params_type = CanalParams
