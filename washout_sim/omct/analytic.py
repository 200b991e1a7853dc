"""The classical washout's OMCT responses from its continuous design (the test reference).

Computed from the parameters alone with ``scipy.signal.freqs``, independently of the
discrete filters the washout runs, for small motion about level trim (small-angle,
linear). One function per channel, so a change of the algorithm is a change of one of
them:

* :func:`translational_hp`: seed eq. 5, ``s^2/(s^2 + 2 zeta w s + w^2) * s/(s + w_b)``;
* :func:`rotational_hp`: ``k s^2/(s^2 + 2 zeta w s + w^2) (* s/(s + w_b))``;
* :func:`tilt_per_force`: the specific force the tilt coordination reproduces with
  gravity per unit of aircraft specific force, seed eq. 6 linearised
  (``G atan(x / G) ~ x``): ``k2 w^2/(s^2 + 2 zeta w s + w^2)``, independent of the
  high-pass gain ``k1`` (``washout/classical.py``).
* :func:`servo_response`: the leg servo as the loop runs it (the exact zero-order-hold
  discretisation of ``w^2/(s^2 + 2 zeta w s + w^2)``, its transport delay, and the
  length reported at the end of the step it was commanded in).

How they combine (``G`` gravity, ``r_z`` the head's z in {P}, negative = above the
platform origin; ``T`` = :func:`tilt_per_force`, ``HP`` = :func:`translational_hp`,
``R`` = :func:`rotational_hp`, ``s = j w``):

* 1-3: ``R``;
* 4, 5: ``k1 HP (1 - T) + T (1 + r_z s^2 / G)``: the translation makes the high-passed
  part of the force not taken by the tilt (the washout's demand is ``k1 (R f_s + g)``,
  seed eq. 1-2 and 5); the tilt adds gravity ``T`` and swings the head by ``r_z`` times
  its angular acceleration;
* 6: ``k1 HP``;
* 7, 8: ``R (1 - k1 HP + r_z s^2 / G)``: the cab's pitch (roll) brings gravity in, the
  washout's demand ``k1 (R f_s + g)`` translates against it through ``HP``;
* 9, 10: ``T``.
"""

from __future__ import annotations

import numpy as np

from washout_sim.cueing.classical import RotationalAxis, Tilt, TranslationalAxis, WashoutParams
from washout_sim.maths.frames import G
from washout_sim.omct.catalogue import TESTS
from washout_sim.platform import PlatformGeometry

__all__ = [
    "translational_hp",
    "rotational_hp",
    "tilt_lowpass",
    "tilt_per_force",
    "servo_response",
    "washout_response",
]

_TRANS = ("x", "y", "z")
_ROT = ("roll", "pitch", "yaw")


def _freqs(num, den, w: np.ndarray) -> np.ndarray:
    from scipy.signal import freqs

    return freqs(num, den, worN=np.asarray(w, dtype=float))[1]


def _hp_den(omega: float, zeta: float, omega_b: float) -> np.ndarray:
    den = np.array([1.0, 2.0 * zeta * omega, omega**2])
    return np.polymul(den, [1.0, omega_b]) if omega_b > 0.0 else den


def translational_hp(axis: TranslationalAxis, w: np.ndarray) -> np.ndarray:
    """Seed eq. 5's high-pass at ``j w`` (unit gain: ``k1`` acts before it)."""
    den = _hp_den(axis.omega_hp, axis.zeta_hp, axis.omega_b)
    return _freqs(np.r_[1.0, np.zeros(len(den) - 1)], den, w)


def rotational_hp(axis: RotationalAxis, w: np.ndarray) -> np.ndarray:
    """Rotational channel ``k HP`` at ``j w`` (body rate in, platform rate out)."""
    den = _hp_den(axis.omega_hp, axis.zeta_hp, axis.omega_b)
    return axis.gain * _freqs(np.r_[1.0, np.zeros(len(den) - 1)], den, w)


def tilt_lowpass(tilt: Tilt, w: np.ndarray) -> np.ndarray:
    """``k2 w_l^2/(s^2 + 2 zeta w_l s + w_l^2)`` at ``j w`` (seed eq. 6)."""
    wl = tilt.omega_lp
    return _freqs([tilt.gain * wl * wl], [1.0, 2.0 * tilt.zeta_lp * wl, wl * wl], w)


def tilt_per_force(params: WashoutParams, axis: str, w: np.ndarray) -> np.ndarray:
    """Tilt's gravity specific force per aircraft specific force, axis ``"x"`` or ``"y"``.

    Seed eq. 6: ``k2 LP``, whatever the translational gain ``k1`` of that axis (``axis``
    is kept so that a per-axis tilt design changes this function alone).
    """
    del axis  # one tilt design for both axes today
    return tilt_lowpass(params.tilt, w)


def servo_response(geometry: PlatformGeometry, w: np.ndarray, dt: float) -> np.ndarray:
    """Achieved over commanded leg length, per loop step of ``dt``, at ``w`` rad/s.

    The exact zero-order-hold equivalent ``G(z)`` of ``w_s^2/(s^2 + 2 zeta w_s s + w_s^2)``
    (the set-point is held over the step), times ``z`` (the length is reported at the end
    of the step the command arrived in), times ``z^-D`` (transport delay, ``D`` =
    ``round(servo_delay_s / dt)`` steps).
    """
    from scipy.signal import cont2discrete, freqz

    ws, zeta = geometry.servo_omega_rad_s, geometry.servo_zeta
    num, den, _ = cont2discrete(([ws * ws], [1.0, 2.0 * zeta * ws, ws * ws]), dt, method="zoh")
    wd = np.asarray(w, dtype=float) * dt
    h = freqz(np.ravel(num), den, worN=wd)[1]
    delay = round(geometry.servo_delay_s / dt)
    return h * np.exp(1j * wd * (1 - delay))


def washout_response(
    params: WashoutParams, geometry: PlatformGeometry, number: int, w: np.ndarray
) -> np.ndarray:
    """Continuous-design response of OMCT test ``number`` at ``w`` (ideal platform).

    Parameters
    ----------
    params : WashoutParams
        A classical washout.
    geometry : PlatformGeometry
        For the pilot's head position in {P}.
    number : int
        Test number (:data:`~washout_sim.omct.catalogue.TESTS`).
    w : numpy.ndarray
        rad/s.

    Returns
    -------
    numpy.ndarray of complex
        Output over input (the quantities of :data:`TESTS`).
    """
    test = TESTS[number]
    w = np.asarray(w, dtype=float)
    s = 1j * w
    r_z = float(geometry.pilot_head_m[2])
    tr, ro = params.translational, params.rotational
    if number in (1, 2, 3):
        return rotational_hp(getattr(ro, _ROT[test.axis]), w)
    if number in (4, 5):
        ax = getattr(tr, _TRANS[test.axis])
        T = tilt_per_force(params, _TRANS[test.axis], w)
        return ax.gain * translational_hp(ax, w) * (1.0 - T) + T * (1.0 + r_z * s * s / G)
    if number == 6:
        return tr.z.gain * translational_hp(tr.z, w)
    if number in (7, 8):
        # pitch brings f_x, roll f_y: the translational axis of the same side
        R = rotational_hp(getattr(ro, _ROT[test.axis]), w)
        ax = tr.x if number == 7 else tr.y
        return R * (1.0 - ax.gain * translational_hp(ax, w) + r_z * s * s / G)
    return tilt_per_force(params, _TRANS[test.axis], w)
