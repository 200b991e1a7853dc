"""The park: after a fault, bring the legs back to their neutral lengths and stay there.

Two phases, both within the park limits (``park_velocity_mps``, ``park_acceleration_mps2``,
at most the leg limits), and both passed through the actuator guard like any command:

1. brake: every leg still moving is decelerated to rest at the park acceleration;
2. return: from rest, all legs move together along the straight line (in leg space) to
   neutral, ``c = c_neutral + sigma (c_start - c_neutral)``, with one progress variable
   ``sigma`` going from 1 to 0 on a discrete time-optimal profile (accelerate, cruise,
   brake; the same stopping rule as the guard's, :func:`.guard.max_step_to_stop`). Its
   limits are those of the leg that has the farthest to go, so no leg exceeds them and
   they all arrive at the same step, exactly at neutral.

Then it holds neutral until ``reset()``.

Compiled kernels (see :mod:`washout_sim.infra.jit`): :func:`park_step` ``(park, c, c_prev,
desired)`` and :func:`park_start` ``(park)``, on the park's record
(:attr:`ParkPlanner.record`, laid out as :data:`PARK`: :data:`PARK_PAR` and
:data:`PARK_ST`), read by name.
"""

from __future__ import annotations

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import KernelArrays, Layout
from washout_sim.platform.guard import max_step_to_stop

__all__ = ["ParkPlanner", "PARK", "PARK_PAR", "PARK_ST", "PHASE_CODE", "park_start", "park_step"]

BRAKE, RETURN, DONE = "brake", "return", "done"

#: The phase names and their codes in the state's ``phase``.
PHASE_CODE = {DONE: 0.0, BRAKE: 1.0, RETURN: 2.0}
_PHASE_NAME = {v: k for k, v in PHASE_CODE.items()}
_DONE, _BRAKE, _RETURN = PHASE_CODE[DONE], PHASE_CODE[BRAKE], PHASE_CODE[RETURN]

#: The park's constants: the neutral leg lengths (m), ``w_max = v dt`` and ``delta = a
#: dt^2`` (m per step, the park limits).
PARK_PAR = Layout("park constants", [("neutral", 6), ("w_max", ()), ("delta", ())])
#: The park's state: the ``phase`` (:data:`PHASE_CODE`), the lengths the return started
#: from (m), ``e_max`` (the largest distance of a leg from neutral there, m), the progress
#: ``sigma`` and its last step ``w_sigma``.
PARK_ST = Layout(
    "park state",
    [("phase", ()), ("start", 6), ("e_max", ()), ("sigma", ()), ("w_sigma", ())],
)

#: One :class:`ParkPlanner`'s buffer: its constants and its state.
PARK = Layout("park", [("par", PARK_PAR), ("st", PARK_ST)])


@njit
def park_start(park):
    """Begin a park from whatever state the legs are in (the kernel of ``start()``), on
    the park's record (:data:`PARK`)."""
    park.st.phase = _BRAKE


@njit
def _begin_return(p, s, start):
    for i in range(6):
        s.start[i] = start[i]
    # max() of a sequence: the first element, replaced only by a larger one
    e_max = abs(start[0] - p.neutral[0])
    for i in range(1, 6):
        e = abs(start[i] - p.neutral[i])
        if e > e_max:
            e_max = e
    s.e_max = e_max
    s.sigma = 1.0
    s.w_sigma = 0.0
    s.phase = _RETURN if e_max > 0.0 else _DONE


@njit
def park_step(park, c, c_prev, desired):
    """Desired lengths of this step (the kernel of :meth:`ParkPlanner.step`).

    Parameters
    ----------
    park : numpy.record
        The park's record (:data:`PARK`): its constants ``par`` and state ``st``, updated.
    c, c_prev : numpy.ndarray, shape ``(6,)``
        The guard's last two commanded lengths, m.
    desired : numpy.ndarray, shape ``(6,)``
        Output: the desired lengths, m.
    """
    p, s = park.par, park.st
    delta = p.delta
    phase = s.phase
    if phase == _BRAKE:
        moving = False
        for i in range(6):
            w = c[i] - c_prev[i]
            if w > delta:
                w -= delta
                moving = True
            elif w < -delta:
                w += delta
                moving = True
            else:
                w = 0.0
            desired[i] = c[i] + w
        if not moving:  # at rest after this step: plan the return from there
            _begin_return(p, s, desired)
        return
    if phase == _RETURN:
        e_max, sigma0 = s.e_max, s.sigma
        dn = delta / e_max
        # min() and max() of Python: the first argument unless another is smaller (larger)
        w = s.w_sigma + dn
        b = p.w_max / e_max
        if b < w:
            w = b
        b = max_step_to_stop(sigma0, dn)
        if b < w:
            w = b
        if 0.0 > w:
            w = 0.0
        sigma = sigma0 - w
        if sigma <= 0.0:
            sigma = 0.0
            w = sigma0
        s.sigma, s.w_sigma = sigma, w
        for i in range(6):
            n = p.neutral[i]
            desired[i] = n + sigma * (s.start[i] - n)
        if sigma == 0.0 and w == 0.0:
            s.phase = _DONE
        return
    for i in range(6):
        desired[i] = p.neutral[i]


class ParkPlanner(KernelArrays):
    """Desired leg lengths of a park.

    Parameters
    ----------
    neutral : sequence of float, 6
        Neutral leg lengths, m.
    velocity_mps, acceleration_mps2 : float
        Park limits per leg.
    dt : float
        Loop step, s.
    memory : numpy.ndarray, optional
        A :data:`PARK` buffer to keep :attr:`par` and :attr:`st` in (a stage's part); a new
        one by default.

    Attributes
    ----------
    phase : str
        ``"brake"``, ``"return"`` or ``"done"`` (at neutral, at rest); settable. Stored as
        its :data:`PHASE_CODE` in the state's ``phase``.
    desired : numpy.ndarray, shape ``(6,)``
        The desired lengths of the last :meth:`step`, m.
    par, st : numpy.ndarray
        Constants and state of :func:`park_step` (:data:`PARK_PAR`, :data:`PARK_ST`;
        read-only attributes: the arrays are updated in place, never replaced).
    record : numpy.record
        The :data:`PARK` record of :attr:`memory`, what :func:`park_step` and
        :func:`park_start` take.
    """

    def __init__(
        self,
        neutral,
        velocity_mps: float,
        acceleration_mps2: float,
        dt: float,
        memory: np.ndarray | None = None,
    ) -> None:
        self.memory = PARK.own(memory)
        self.neutral = [float(x) for x in neutral]
        self.w_max = velocity_mps * dt
        self.delta = acceleration_mps2 * dt * dt
        self._par = PARK.part(self.memory, "par")
        p = PARK_PAR.view(self._par)
        p["neutral"], p["w_max"], p["delta"] = self.neutral, self.w_max, self.delta
        self._st = PARK.part(self.memory, "st")
        self._state = PARK_ST.view(self._st)
        self._record = PARK.record(self.memory)[0]
        self.desired = np.zeros(6)
        self._c = np.zeros(6)
        self._c_prev = np.zeros(6)
        self.phase = DONE

    @property
    def phase(self) -> str:
        return _PHASE_NAME[float(self._state["phase"])]

    @phase.setter
    def phase(self, name: str) -> None:
        self._state["phase"] = PHASE_CODE[name]

    def start(self) -> None:
        """Begin a park from whatever state the legs are in."""
        park_start(self._record)

    def step(self, c, c_prev) -> np.ndarray:
        """Desired lengths for this step, from the guarded state of the last step.

        Parameters
        ----------
        c, c_prev : array_like, shape ``(6,)``
            The guard's last two commanded lengths.

        Returns
        -------
        numpy.ndarray, shape ``(6,)``
            :attr:`desired`.
        """
        if type(c) is not np.ndarray or c.dtype != np.float64:
            self._c[:] = c
            c = self._c
        if type(c_prev) is not np.ndarray or c_prev.dtype != np.float64:
            self._c_prev[:] = c_prev
            c_prev = self._c_prev
        park_step(self._record, c, c_prev, self.desired)
        return self.desired

    def _begin_return(self, start) -> None:
        _begin_return(self._par, self._st, np.asarray(start, dtype=np.float64))
