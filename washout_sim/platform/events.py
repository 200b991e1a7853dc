"""Events of the safety layers: what intervened, when it started and ended.

An intervention (the smooth limiter scaling, the guard clipping a leg's position,
velocity or acceleration) is reported twice, not at every step: once when it starts, and
once when it has been over for :data:`HOLD_S` (0.25 s), with its duration and peak. The
hold stops an intervention that flickers on and off from flooding the recording. Faults
and the park are reported once each (they latch until ``reset()``). Rounding-size
interventions are not reported: guard corrections below 1e-9 m, limiter scales above
``1 - 1e-4``.

The compiled kernels report, Python words it. A kernel appends fixed records
(:data:`EVENT`: step, kind, phase and the numbers the text quotes) to an event queue, a
flat buffer of :data:`EVENT_QUEUE` layout that is one of the stage's kernel arrays; the
start / end tracking of an intervention (:func:`track`, its state a :data:`TRACKER`) runs
in the kernel too, so a compiled loop need not return to Python while one is ongoing.
After a block of steps the Python side takes the records (:func:`take_records`) and
formats them (:func:`intervention_text` for the tracked kinds; the stage words its faults
and park).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout

__all__ = [
    "Event",
    "EVENT_KINDS",
    "EVENT",
    "EVENT_QUEUE",
    "EVENT_CAPACITY",
    "TRACKER",
    "event_at",
    "HOLD_S",
    "ONCE",
    "STARTED",
    "ENDED",
    "event_push",
    "track",
    "take_records",
    "intervention_text",
    "legs_text",
]

#: Every event kind the platform stage reports; a kind's code in a record is its index.
EVENT_KINDS: tuple[str, ...] = (
    "limiter_scale",
    "guard_position",
    "guard_velocity",
    "guard_acceleration",
    "park",
    "fault_nonfinite",
    "fault_stale",
    "fault_fk",
)
# the kind codes, for the kernels
LIMITER_SCALE = float(EVENT_KINDS.index("limiter_scale"))
GUARD_POSITION = float(EVENT_KINDS.index("guard_position"))
GUARD_VELOCITY = float(EVENT_KINDS.index("guard_velocity"))
GUARD_ACCELERATION = float(EVENT_KINDS.index("guard_acceleration"))
PARK = float(EVENT_KINDS.index("park"))
FAULT_NONFINITE = float(EVENT_KINDS.index("fault_nonfinite"))
FAULT_STALE = float(EVENT_KINDS.index("fault_stale"))
FAULT_FK = float(EVENT_KINDS.index("fault_fk"))

#: Phase codes of a record: a one-off event (a fault), the start or the end of an
#: intervention (or of a park).
ONCE, STARTED, ENDED = 0.0, 1.0, 2.0

#: The end of an intervention is reported once it has been inactive this long, s.
HOLD_S = 0.25

#: One event record. ``value``: an intervention's size at its start, its peak at its end
#: (the limiter: ``1 - scale``; the guard: the correction, m), the FK residual of
#: ``fault_fk`` (m); ``legs``: bit mask of the legs involved (bit ``i`` = leg ``i + 1``);
#: ``t_start``, ``t_last``: an ended intervention's first and last active step (s), a
#: park's end: the time of the fault and of this step; ``count``: ``fault_stale`` the steps
#: without a fresh command, ``fault_fk`` the Newton iterations; ``cause``: a park's start,
#: the kind code of the fault; ``command``: ``fault_nonfinite``, the command it was given.
EVENT = Layout(
    "event record",
    [
        ("step", ()),  # step index since the stage's reset (0-based)
        ("kind", ()),  # index in EVENT_KINDS
        ("phase", ()),  # ONCE, STARTED, ENDED
        ("value", ()),
        ("legs", ()),
        ("t_start", ()),
        ("t_last", ()),
        ("count", ()),
        ("cause", ()),
        ("command", 6),
    ],
)

#: Records an event queue holds. A caller that runs many steps in compiled code takes the
#: records before fewer than a step's worth of free records remain (the stage's
#: ``MAX_EVENTS_PER_STEP``); a record that does not fit is counted as lost, never written.
EVENT_CAPACITY = 256

#: An event queue: the number of pending records, the number lost to a full queue, and
#: the records.
EVENT_QUEUE = Layout(
    "event queue",
    [("pending", ()), ("lost", ()), ("records", (EVENT_CAPACITY, EVENT.size))],
)

#: The start / end tracking of one kind of intervention: whether it is ongoing, the times
#: of its first and last active step (s), its peak and the legs involved so far.
TRACKER = Layout(
    "intervention tracker",
    [("active", ()), ("t_start", ()), ("t_last", ()), ("peak", ()), ("legs", ())],
)

_EVENT = EVENT.record_dtype  # what event_at views a queue's row as


class Event(NamedTuple):
    """One event: ``kind`` (one of :data:`EVENT_KINDS`) and a one-line ``detail``."""

    kind: str
    detail: str


@njit
def event_at(q, i):
    """Record ``i`` of the event queue ``q`` (an :data:`EVENT_QUEUE` record), by name: an
    :data:`EVENT` record that shares ``q``'s memory."""
    return q.records[i].view(_EVENT)[0]


@njit
def event_push(q, step, kind, phase):
    """Append a record to the event queue ``q`` (an :data:`EVENT_QUEUE` record); returns
    its index, or -1.

    The record is zeroed but for ``step``, ``kind`` and ``phase``; the caller writes the
    rest by name, ``event_at(q, i).value = ...``. A full queue counts the record as lost
    (-1).
    """
    n = int(q.pending)
    if n >= EVENT_CAPACITY:
        q.lost += 1.0
        return -1
    q.pending = n + 1.0
    row = q.records[n]
    for c in range(row.shape[0]):
        row[c] = 0.0
    e = row.view(_EVENT)[0]
    e.step = step
    e.kind = kind
    e.phase = phase
    return n


@njit
def track(tr, q, step, kind, t, on, value, legs):
    """Account for one step of an intervention (``tr``: its :data:`TRACKER` state).

    Parameters
    ----------
    tr : numpy.record
        The tracker's state (a :data:`TRACKER` record), updated.
    q : numpy.record
        Event queue (an :data:`EVENT_QUEUE` record): a ``STARTED`` record when the
        intervention starts, an ``ENDED`` one when it has been inactive for
        :data:`HOLD_S`.
    step : float
        Step index of the record.
    kind : float
        Kind code.
    t : float
        Time of the step, s.
    on : bool
        Whether the intervention acts at this step.
    value : float
        Its size at this step (larger = stronger); the peak is the maximum.
    legs : float
        Bit mask of the legs involved (0 if not leg-specific).
    """
    r = tr
    if on:
        if r.active == 0.0:
            r.active = 1.0
            r.t_start = t
            r.peak = value
            r.legs = legs
            i = event_push(q, step, kind, STARTED)
            if i >= 0:
                e = event_at(q, i)
                e.value = value
                e.legs = legs
        else:
            if value > r.peak:
                r.peak = value
            r.legs = float(int(r.legs) | int(legs))
        r.t_last = t
    elif r.active != 0.0 and t - r.t_last >= HOLD_S:
        r.active = 0.0
        i = event_push(q, step, kind, ENDED)
        if i >= 0:
            e = event_at(q, i)
            e.value = r.peak
            e.legs = r.legs
            e.t_start = r.t_start
            e.t_last = r.t_last


def take_records(q: np.ndarray) -> np.ndarray:
    """The pending records of the event queue ``q`` (a copy, shape ``(n, EVENT.size)``,
    for ``EVENT.rows``); empties the queue.

    Raises
    ------
    RuntimeError
        If records were lost to a full queue (a compiled caller did not take them in
        time: a bug, not a run-time condition).
    """
    v = EVENT_QUEUE.view(q)
    n = int(v["pending"])
    if v["lost"]:
        lost = int(v["lost"])
        q[:] = 0.0
        raise RuntimeError(f"{lost} event records lost to a full queue (taken too late)")
    rows = v["records"][:n].copy()
    v["pending"] = 0.0
    return rows


def legs_text(mask: int) -> str:
    """``"legs 1, 4"`` for a bit mask of legs (bit ``i`` = leg ``i + 1``)."""
    legs = [str(i + 1) for i in range(6) if mask >> i & 1]
    return ("leg " if len(legs) == 1 else "legs ") + ", ".join(legs)


def _describe_scale(v: float, legs: int) -> str:
    return f"commanded deviation scaled by {1.0 - v:.4f}"


def _describe_corr(peak: float, legs: int) -> str:
    return f"{legs_text(legs)}, command corrected by {peak * 1e3:.3f} mm per step"


def _describe_brake(peak: float, legs: int) -> str:
    return f"{legs_text(legs)} braked for the stroke end, by {peak * 1e3:.3f} mm per step"


# the size of a tracked intervention in words, by kind
_DESCRIBE = {
    "limiter_scale": _describe_scale,
    "guard_position": _describe_brake,
    "guard_velocity": _describe_corr,
    "guard_acceleration": _describe_corr,
}


def intervention_text(rec: np.void, t0_s: float = 0.0) -> Event:
    """The :class:`Event` of a record of a tracked intervention (a ``STARTED`` or ``ENDED``
    record of ``limiter_scale`` or a ``guard_*`` kind), ``rec`` an ``EVENT.rows`` row;
    ``t0_s`` (s) is added to its times (the stage's clock restarts at a reset)."""
    kind = EVENT_KINDS[int(rec["kind"])]
    describe = _DESCRIBE[kind]
    value, legs = float(rec["value"]), int(rec["legs"])
    if rec["phase"] == STARTED:
        return Event(kind, f"started: {describe(value, legs)}")
    t_last = float(rec["t_last"]) + t0_s
    dur = float(rec["t_last"]) - float(rec["t_start"])
    return Event(
        kind,
        f"ended after {dur:.3f} s (last active at t = {t_last:.3f} s); peak "
        f"{describe(value, legs)}",
    )
