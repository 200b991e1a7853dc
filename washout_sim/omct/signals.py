"""Test inputs: a sine at the motion-cueing input, faded in, settled, then whole periods.

Around level trim (``f_A = (0, 0, -G)``, ``w_A = 0``), one quantity is driven:

    u(t) = A e(t) sin(w t),   e(t) = (1 - cos(pi t / T_fade)) / 2 for t < T_fade, else 1

The raised-cosine fade starts the sine with zero slope, so it excites little transient;
the settle time lets what it does excite decay; the measurement window is then a whole
number of periods. A rotational test drives the body rate ``w_A[axis] = u`` (with the
consistent angular acceleration ``du/dt`` and attitude, the rate integrated by the
trapezoidal rule from zero); a translational test drives ``f_A[axis]`` by ``u`` about its
trim value.

Durations (why): fade ``max(1 period, 2 s)``; settle ``max(half a period, 8 s)``: the
slowest washout pole of the presets is SIMONA's heave break, 0.2 rad/s (5 s), and the
faded start leaves it only a small transient to shed (the fit's drift term takes what is
left); measure the fewest whole periods that last at least 2 s (one period below
3.1 rad/s). At the 12 frequencies that is about 480 s of loop time per test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from washout_sim.maths.frames import G
from washout_sim.omct.catalogue import OmctTest

__all__ = ["FADE_MIN_S", "SETTLE_MIN_S", "MEASURE_MIN_S", "OmctInput", "omct_input", "n_steps"]

FADE_MIN_S = 2.0
SETTLE_MIN_S = 8.0
MEASURE_MIN_S = 2.0


@dataclass(frozen=True, eq=False)
class OmctInput:
    """Aircraft cues of one test at one frequency, and where to measure.

    Attributes
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Time from the start, s.
    f_A, w_A, w_dot_A, attitude : numpy.ndarray, shape ``(n, 3)``
        Specific force (m/s^2), body rates (rad/s), angular acceleration (rad/s^2) and
        attitude (roll, pitch, yaw, rad) of the aircraft at the pilot's head.
    reference : numpy.ndarray, shape ``(n,)``
        The test's input quantity (:attr:`OmctTest.input`) over time.
    window : slice
        The samples of the whole periods to fit.
    omega : float
        rad/s.
    """

    t: np.ndarray
    f_A: np.ndarray
    w_A: np.ndarray
    w_dot_A: np.ndarray
    attitude: np.ndarray
    reference: np.ndarray
    window: slice
    omega: float


def _durations(omega: float) -> tuple[float, float, int]:
    period = 2.0 * math.pi / omega
    fade = max(period, FADE_MIN_S)
    settle = max(0.5 * period, SETTLE_MIN_S)
    periods = max(1, math.ceil(MEASURE_MIN_S / period))
    return fade, settle, periods


def n_steps(omega: float, dt: float) -> int:
    """Loop steps of one test at ``omega`` (one more than the window: the cab cues lag one)."""
    fade, settle, periods = _durations(omega)
    return int(math.ceil((fade + settle + periods * 2.0 * math.pi / omega) / dt)) + 2


def omct_input(test: OmctTest, omega: float, amplitude: float, dt: float) -> OmctInput:
    """The aircraft cues of ``test`` at ``omega`` rad/s with drive amplitude ``amplitude``.

    Parameters
    ----------
    test : OmctTest
    omega : float
        rad/s, > 0.
    amplitude : float
        In ``test.drive_unit``: rad/s (rate), rad (attitude: the rate amplitude is
        ``omega * amplitude``), m/s^2 (force).
    dt : float
        Loop step, s.

    Returns
    -------
    OmctInput
    """
    fade, settle, periods = _durations(omega)
    n = n_steps(omega, dt)
    t = np.arange(n) * dt
    env = np.where(t < fade, 0.5 * (1.0 - np.cos(np.pi * np.minimum(t, fade) / fade)), 1.0)
    denv = np.where(t < fade, 0.5 * np.pi / fade * np.sin(np.pi * np.minimum(t, fade) / fade), 0.0)
    a = omega * amplitude if test.input == "attitude" else amplitude
    u = a * env * np.sin(omega * t)
    du = a * (denv * np.sin(omega * t) + env * omega * np.cos(omega * t))
    f_A = np.zeros((n, 3))
    f_A[:, 2] = -G
    w_A = np.zeros((n, 3))
    w_dot_A = np.zeros((n, 3))
    attitude = np.zeros((n, 3))
    ax = test.axis
    if test.drive == "rate":
        w_A[:, ax] = u
        w_dot_A[:, ax] = du
        # trapezoidal integral from zero (small angles: the Euler rate is the body rate)
        attitude[1:, ax] = np.cumsum(0.5 * dt * (u[1:] + u[:-1]))
    else:
        f_A[:, ax] += u
    ref = {
        "rate": lambda: u,
        "attitude": lambda: attitude[:, ax],
        "force": lambda: u,
        # the force as the gravity-tilt angle it stands for: f_x / G pitch, -f_y / G roll
        "tilt": lambda: u / G if ax == 0 else -u / G,
    }[test.input]()
    start = int(math.ceil((fade + settle) / dt))
    length = int(round(periods * 2.0 * math.pi / omega / dt))
    return OmctInput(
        t=t,
        f_A=f_A,
        w_A=w_A,
        w_dot_A=w_dot_A,
        attitude=attitude,
        reference=ref,
        window=slice(start, start + length),
        omega=float(omega),
    )
