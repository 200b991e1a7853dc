"""The last safety layer: a per-actuator guard on the commanded leg lengths.

Whatever comes in (NaN, inf, 10 g steps, jumps), the guarded commanded length sequence
``c_k`` of every leg satisfies, at every step ``k`` with the loop step ``dt``:

* position: ``lo <= c_k <= hi``, ``lo = min_length_m + guard_margin_m``,
  ``hi = max_length_m - guard_margin_m``;
* velocity, the first backward difference: ``|v_k| <= v_cmd``,
  ``v_k = (c_k - c_{k-1}) / dt``;
* acceleration, the second backward difference: ``|a_k| <= a_cmd``,
  ``a_k = (v_k - v_{k-1}) / dt``;

with ``v_cmd <= max_velocity_mps`` and ``a_cmd <= max_acceleration_mps2`` the limits of
:func:`~.servo.linear_command_limits`: low enough that the servo model never saturates on
such a command, so that the *achieved* length stays inside ``[lo, hi]`` as well, and the
achieved velocity and acceleration inside the leg limits (the argument is there). They
equal the leg limits for the default servo at 120 Hz; a servo fast for the loop step, or a
coarse loop step, lowers them.

to rounding (about 1e-12 relative), from the state at rest at ``c_{-1} = c_{-2}`` inside
``[lo, hi]``. Braking starts early enough that the stroke end is never hit:

With ``w = c_k - c_{k-1}`` the step and ``delta = a_max dt^2`` the largest change of step,
the hardest stop from ``w > 0`` moves ``w - delta, w - 2 delta, ...`` until zero, a
distance ``D(w) = m w - delta m (m + 1) / 2`` with ``m = floor(w / delta)``. A step ``w``
is allowed only if ``w + D(w) <= hi - c_{k-1}`` (the same toward ``lo``). ``w + D(w)`` is
continuous, piecewise linear and increasing, so the largest allowed step has the closed
form of :func:`max_step_to_stop` -- the exact discrete-time counterpart of
``v^2 <= 2 a_max d``. A state that satisfies it keeps a feasible braking step forever, so
the three limits can always be met together.

The guard clips the desired step into ``[w_{k-1} - delta, w_{k-1} + delta]`` (acceleration),
``[-v_max dt, v_max dt]`` (velocity) and the stopping bounds (position). A non-finite
desired length is taken as "stay": the guard then brakes to a halt.

Compiled kernel (see :mod:`washout_sim._jit`): :func:`guard_step` ``(par, st, desired)``,
with ``ActuatorGuard.kernel_args == (par, st)``.

``par`` (5): ``[0] lo``, ``[1] hi`` (m), ``[2] w_max = v_max dt``, ``[3] delta = a_max
dt^2`` (m per step), ``[4] d_free`` (m, the distance beyond which the stopping bound cannot
bind).

``st`` (18): ``[0:6] c``, ``[6:12] c_prev`` (m), ``[12:15] clipped`` (bit masks of the
legs clipped by the position, velocity, acceleration bound at the last step, as floats),
``[15:18] corr`` (the largest correction of each kind at the last step, m).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from washout_sim._jit import njit
from washout_sim.platform.events import InterventionTracker, legs_text
from washout_sim.platform.servo import linear_command_limits

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["ActuatorGuard", "guard_step", "max_step_to_stop"]

#: Clipping below this (m) is rounding, not an intervention: it is not reported.
EVENT_THRESHOLD_M = 1e-9

_POS, _VEL, _ACC = 0, 1, 2

# offsets into par and st (module docstring)
_LO, _HI, _W_MAX, _DELTA, _D_FREE = 0, 1, 2, 3, 4
_C, _C_PREV, _CLIPPED, _CORR = 0, 6, 12, 15
_N_ST = 18


@njit
def max_step_to_stop(d: float, delta: float) -> float:
    """Largest step ``w >= 0`` from which a halt within distance ``d`` is still possible.

    Parameters
    ----------
    d : float
        Distance to the boundary, ``>= 0`` (negative is taken as 0).
    delta : float
        Largest change of the step per sample, ``a_max dt^2``, > 0.

    Returns
    -------
    float
        The ``w`` with ``w + D(w) = d`` (see the module docstring): with
        ``m = floor((sqrt(1 + 8 d / delta) - 1) / 2)``, ``w = d / (m + 1) + delta m / 2``.
        For large ``d`` it tends to ``sqrt(2 delta d)``, i.e. ``v = sqrt(2 a_max d)``.
    """
    if not d > 0.0:
        return 0.0
    # np.floor keeps m a float: the same value as int(math.floor) for any finite argument
    m = np.floor((math.sqrt(1.0 + 8.0 * d / delta) - 1.0) * 0.5)
    return d / (m + 1.0) + 0.5 * delta * m


@njit
def guard_step(par, st, desired):
    """Guard one step of desired lengths (the kernel of :meth:`ActuatorGuard.step`).

    Parameters
    ----------
    par : numpy.ndarray, shape ``(5,)``
        Constants (module docstring).
    st : numpy.ndarray, shape ``(18,)``
        State, updated: ``st[0:6]`` becomes the guarded commanded lengths, ``st[6:12]``
        the previous ones, ``st[12:18]`` the masks and corrections of this step.
    desired : numpy.ndarray, shape ``(6,)``
        Desired commanded lengths, m (anything: NaN, inf, jumps).
    """
    lo, hi, wv, dA, d_free = par[_LO], par[_HI], par[_W_MAX], par[_DELTA], par[_D_FREE]
    for k in range(3):
        st[_CLIPPED + k] = 0.0
        st[_CORR + k] = 0.0
    for i in range(6):
        c1 = st[_C + i]
        w1 = c1 - st[_C_PREV + i]
        up, kup = w1 + dA, _ACC
        if wv < up:
            up, kup = wv, _VEL
        d = hi - c1
        if d < d_free:
            s = max_step_to_stop(d, dA)
            if s < up:
                up, kup = s, _POS
        dn, kdn = w1 - dA, _ACC
        if -wv > dn:
            dn, kdn = -wv, _VEL
        d = c1 - lo
        if d < d_free:
            s = -max_step_to_stop(d, dA)
            if s > dn:
                dn, kdn = s, _POS
        wd = desired[i] - c1
        if not math.isfinite(wd):
            wd = 0.0
        # on an empty interval (rounding only) the upper bound wins
        k = 0
        if wd > up:
            w, k, e = up, kup, wd - up
        elif wd < dn:
            w, k, e = (dn if dn <= up else up), kdn, dn - wd
        else:
            w, e = wd, 0.0
        if e > EVENT_THRESHOLD_M:
            # a leg has one kind per step: adding its bit is the bitwise or
            st[_CLIPPED + k] += float(1 << i)
            if e > st[_CORR + k]:
                st[_CORR + k] = e
        st[_C_PREV + i] = c1
        st[_C + i] = c1 + w


class ActuatorGuard:
    """Per-leg position / velocity / acceleration guard (see the module docstring).

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.

    Attributes
    ----------
    v_max, a_max : float
        The command's velocity and acceleration limits (m/s, m/s^2), from
        :func:`~.servo.linear_command_limits`.
    c : numpy.ndarray, shape ``(6,)``
        Guarded commanded lengths of the last step (a view of :attr:`st`).
    c_prev : numpy.ndarray, shape ``(6,)``
        Those of the step before (so ``c - c_prev`` is the last step ``w``).
    clipped : numpy.ndarray, shape ``(3,)``
        Bit masks (integral floats) of the legs clipped at the last step by the position
        (stopping), the velocity and the acceleration bound.
    par, st : numpy.ndarray
        Constants and state of :func:`guard_step` (module docstring).
    kernel_args : tuple
        ``(par, st)``, the leading arguments of :func:`guard_step`.
    """

    def __init__(self, geom: PlatformGeometry, dt: float) -> None:
        if not dt > 0.0:
            raise ValueError("dt must be > 0")
        self.dt = float(dt)
        self.lo, self.hi = geom.usable_stroke_m
        # limits low enough that the servo never saturates, so that its achieved length
        # stays inside [lo, hi] too (servo.linear_command_limits)
        self.v_max, self.a_max = linear_command_limits(
            geom.servo_omega_rad_s,
            geom.servo_zeta,
            self.dt,
            geom.max_velocity_mps,
            geom.max_acceleration_mps2,
        )
        self.w_max = self.v_max * self.dt
        self.delta = self.a_max * self.dt * self.dt
        # Beyond this distance from a stroke end the stopping bound is >= w_max, so it
        # cannot bind and need not be computed: w_max + D(w_max), with a rounding margin.
        m = math.floor(self.w_max / self.delta)
        self._d_free = (self.w_max + m * self.w_max - 0.5 * self.delta * m * (m + 1)) * (
            1.0 + 1e-9
        ) + 1e-12
        self.par = np.array([self.lo, self.hi, self.w_max, self.delta, self._d_free])
        self.st = np.zeros(_N_ST)
        self.kernel_args = (self.par, self.st)
        self.c = self.st[_C : _C + 6]
        self.c_prev = self.st[_C_PREV : _C_PREV + 6]
        self.clipped = self.st[_CLIPPED : _CLIPPED + 3]
        self._corr = self.st[_CORR : _CORR + 3]
        self._desired = np.zeros(6)
        self._trackers = (
            InterventionTracker("guard_position", _describe_brake),
            InterventionTracker("guard_velocity", _describe_corr),
            InterventionTracker("guard_acceleration", _describe_corr),
        )
        self.reset(geom.neutral_lengths_m.tolist())

    def reset(self, lengths) -> None:
        """At rest at ``lengths`` (6 floats, inside the usable stroke)."""
        for i in range(6):
            x = float(lengths[i])
            if not self.lo <= x <= self.hi:
                raise ValueError(f"leg {i + 1} length {x} is outside [{self.lo}, {self.hi}]")
            self.c[i] = x
            self.c_prev[i] = x
        for tr in self._trackers:
            tr.reset()

    def step(self, desired) -> np.ndarray:
        """Guard one step of desired lengths.

        Parameters
        ----------
        desired : array_like, shape ``(6,)``
            Desired commanded lengths, m (anything: NaN, inf, jumps).

        Returns
        -------
        numpy.ndarray, shape ``(6,)``
            :attr:`c`, the guarded commanded lengths.
        """
        if type(desired) is not np.ndarray or desired.dtype != np.float64:
            self._desired[:] = desired
            desired = self._desired
        guard_step(self.par, self.st, desired)
        return self.c

    def interventions_active(self) -> bool:
        """Whether an intervention's end is still to be reported."""
        a, b, c = self._trackers
        return a.active or b.active or c.active

    def report(self, t: float, events: list) -> None:
        """Start / end events of the guard's interventions at time ``t`` (see events)."""
        m, corr = self.clipped.tolist(), self._corr.tolist()
        for k in range(3):
            tr = self._trackers[k]
            if m[k] or tr.active:
                legs = int(m[k])
                tr.update(t, legs != 0, corr[k], legs, events)


def _describe_corr(peak: float, legs: int) -> str:
    return f"{legs_text(legs)}, command corrected by {peak * 1e3:.3f} mm per step"


def _describe_brake(peak: float, legs: int) -> str:
    return f"{legs_text(legs)} braked for the stroke end, by {peak * 1e3:.3f} mm per step"
