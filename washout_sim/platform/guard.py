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

Compiled kernels (see :mod:`washout_sim.infra.jit`): :func:`guard_step` ``(guard, desired)``
and :func:`guard_report` ``(guard, events, step, t)``, on the guard's record
(:attr:`ActuatorGuard.record`, laid out as :data:`GUARD`: :data:`GUARD_PAR` and
:data:`GUARD_ST`), read by name.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import KernelArrays, Layout
from washout_sim.platform.events import (
    EVENT,
    EVENT_QUEUE,
    GUARD_ACCELERATION,
    GUARD_POSITION,
    GUARD_VELOCITY,
    TRACKER,
    intervention_text,
    take_records,
    track,
)
from washout_sim.platform.servo import linear_command_limits

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = [
    "ActuatorGuard",
    "GUARD",
    "GUARD_BOUND",
    "GUARD_PAR",
    "GUARD_ST",
    "guard_report",
    "guard_step",
    "max_step_to_stop",
]

#: Clipping below this (m) is rounding, not an intervention: it is not reported.
EVENT_THRESHOLD_M = 1e-9

#: The guard's constants: the usable stroke ``lo``, ``hi`` (m), ``w_max = v_max dt`` and
#: ``delta = a_max dt^2`` (m per step), ``d_free`` (m, the distance beyond which the
#: stopping bound cannot bind).
GUARD_PAR = Layout(
    "guard constants",
    [("lo", ()), ("hi", ()), ("w_max", ()), ("delta", ()), ("d_free", ())],
)
#: One bound's part of the guard's state: ``clipped``, the bit mask of the legs it clipped
#: at the last step (as a float), ``corr``, its largest correction there (m), and the
#: :data:`~.events.TRACKER` of its interventions.
GUARD_BOUND = Layout("guard bound", [("clipped", ()), ("corr", ()), ("tracker", TRACKER)])
#: The guard's state: the guarded commanded lengths ``c`` of the last step and ``c_prev``
#: of the one before (m), then each bound's :data:`GUARD_BOUND`: ``position`` (i.e.
#: stopping), ``velocity``, ``acceleration``.
GUARD_ST = Layout(
    "guard state",
    [
        ("c", 6), ("c_prev", 6), ("position", GUARD_BOUND), ("velocity", GUARD_BOUND),
        ("acceleration", GUARD_BOUND),
    ],
)  # fmt: skip
_BOUNDS = ("position", "velocity", "acceleration")

#: One :class:`ActuatorGuard`'s buffer: its constants and its state.
GUARD = Layout("actuator guard", [("par", GUARD_PAR), ("st", GUARD_ST)])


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
def guard_step(guard, desired):
    """Guard one step of desired lengths (the kernel of :meth:`ActuatorGuard.step`).

    Parameters
    ----------
    guard : numpy.record
        The guard's record (:data:`GUARD`): its constants ``par``, and its state ``st``,
        updated: ``c`` becomes the guarded commanded lengths, ``c_prev`` the previous
        ones, each bound's ``clipped`` and ``corr`` those of this step.
    desired : numpy.ndarray, shape ``(6,)``
        Desired commanded lengths, m (anything: NaN, inf, jumps).
    """
    p, g = guard.par, guard.st
    lo, hi, wv, dA, d_free = p.lo, p.hi, p.w_max, p.delta, p.d_free
    c, c_prev = g.c, g.c_prev
    pos, vel, acc = g.position, g.velocity, g.acceleration
    for b in (pos, vel, acc):
        b.clipped = 0.0
        b.corr = 0.0
    for i in range(6):
        c1 = c[i]
        w1 = c1 - c_prev[i]
        up, kup = w1 + dA, acc
        if wv < up:
            up, kup = wv, vel
        d = hi - c1
        if d < d_free:
            s = max_step_to_stop(d, dA)
            if s < up:
                up, kup = s, pos
        dn, kdn = w1 - dA, acc
        if -wv > dn:
            dn, kdn = -wv, vel
        d = c1 - lo
        if d < d_free:
            s = -max_step_to_stop(d, dA)
            if s > dn:
                dn, kdn = s, pos
        wd = desired[i] - c1
        if not math.isfinite(wd):
            wd = 0.0
        # on an empty interval (rounding only) the upper bound wins
        bound = pos  # the binding bound (none if e = 0)
        if wd > up:
            w, bound, e = up, kup, wd - up
        elif wd < dn:
            w, bound, e = (dn if dn <= up else up), kdn, dn - wd
        else:
            w, e = wd, 0.0
        if e > EVENT_THRESHOLD_M:
            # a leg has one kind per step: adding its bit is the bitwise or
            bound.clipped += float(1 << i)
            if e > bound.corr:
                bound.corr = e
        c_prev[i] = c1
        c[i] = c1 + w


@njit
def guard_report(guard, events, step, t):
    """Start / end records of the guard's interventions at the last :func:`guard_step`.

    Parameters
    ----------
    guard : numpy.record
        The guard's record (its trackers are updated).
    events : numpy.record
        Event queue (an :data:`~.events.EVENT_QUEUE` record) the records go to (kinds
        ``guard_position``, ``guard_velocity``, ``guard_acceleration``).
    step : float
        Step index of the records.
    t : float
        Time of the step, s.
    """
    g = guard.st
    for b, kind in ((g.position, GUARD_POSITION), (g.velocity, GUARD_VELOCITY),
                    (g.acceleration, GUARD_ACCELERATION)):  # fmt: skip
        track(b.tracker, events, step, kind, t, b.clipped != 0.0, b.corr, b.clipped)


class ActuatorGuard(KernelArrays):
    """Per-leg position / velocity / acceleration guard (see the module docstring).

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.
    memory : numpy.ndarray, optional
        A :data:`GUARD` buffer to keep :attr:`par` and :attr:`st` in (a stage's part); a
        new one by default.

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
        (stopping), the velocity and the acceleration bound (a new array on each read).
    par, st : numpy.ndarray
        Constants and state of :func:`guard_step` (:data:`GUARD_PAR`, :data:`GUARD_ST`);
        read-only attributes (the arrays are updated in place, never replaced).
    record : numpy.record
        The :data:`GUARD` record of :attr:`memory`, what :func:`guard_step` takes.
    """

    def __init__(self, geom: PlatformGeometry, dt: float, memory: np.ndarray | None = None) -> None:
        if not dt > 0.0:
            raise ValueError("dt must be > 0")
        self.dt = float(dt)
        self.memory = GUARD.own(memory)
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
        self._par = GUARD.part(self.memory, "par")
        p = GUARD_PAR.view(self._par)
        p["lo"], p["hi"], p["w_max"], p["delta"] = self.lo, self.hi, self.w_max, self.delta
        p["d_free"] = self._d_free
        self._st = GUARD.part(self.memory, "st")
        self._state = GUARD_ST.view(self._st)
        self.c = self._state["c"]
        self.c_prev = self._state["c_prev"]
        self._desired = np.zeros(6)
        self._events = EVENT_QUEUE.zeros()  # for report(), the guard on its own
        self._queue = EVENT_QUEUE.record(self._events)[0]
        self._record = GUARD.record(self.memory)[0]
        self.reset(geom.neutral_lengths_m.tolist())

    @property
    def clipped(self) -> np.ndarray:
        return np.array([self._state[b]["clipped"] for b in _BOUNDS])

    def reset(self, lengths) -> None:
        """At rest at ``lengths`` (6 floats, inside the usable stroke)."""
        for i in range(6):
            x = float(lengths[i])
            if not self.lo <= x <= self.hi:
                raise ValueError(f"leg {i + 1} length {x} is outside [{self.lo}, {self.hi}]")
            self.c[i] = x
            self.c_prev[i] = x
        for bound in _BOUNDS:  # no intervention ongoing (none to end)
            self._state[bound]["tracker"] = 0.0
        self._events[:] = 0.0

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
        guard_step(self._record, desired)
        return self.c

    def report(self, t: float, events: list) -> None:
        """Start / end events of the guard's interventions at time ``t`` (see
        :mod:`.events`), for the guard used on its own; the platform stage reports them
        in its kernel (:func:`guard_report`).

        Parameters
        ----------
        t : float
            Time of the last :meth:`step`, s.
        events : list
            The :class:`~.events.Event` s are appended here.
        """
        guard_report(self._record, self._queue, 0.0, float(t))
        recs = take_records(self._events)
        if len(recs):
            events.extend(intervention_text(r) for r in EVENT.rows(recs))
