"""Events of the safety layers: what intervened, when it started and ended.

An intervention (the smooth limiter scaling, the guard clipping a leg's position,
velocity or acceleration) is reported twice, not at every step: once when it starts, and
once when it has been over for ``hold_s`` (0.25 s), with its duration and peak. The hold
stops an intervention that flickers on and off from flooding the recording. Faults and
the park are reported once each (they latch until ``reset()``). Rounding-size
interventions are not reported: guard corrections below 1e-9 m, limiter scales above
``1 - 1e-4``.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Event", "EVENT_KINDS", "InterventionTracker", "legs_text"]

#: Every event kind the platform stage reports.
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


class Event(NamedTuple):
    """One event: ``kind`` (one of :data:`EVENT_KINDS`) and a one-line ``detail``."""

    kind: str
    detail: str


def legs_text(mask: int) -> str:
    """``"legs 1, 4"`` for a bit mask of legs (bit ``i`` = leg ``i + 1``)."""
    legs = [str(i + 1) for i in range(6) if mask >> i & 1]
    return ("leg " if len(legs) == 1 else "legs ") + ", ".join(legs)


class InterventionTracker:
    """Start / end reporting of one kind of intervention.

    Parameters
    ----------
    kind : str
        Event kind.
    hold_s : float
        The end is reported once the intervention has been inactive this long.
    describe : callable ``(peak, legs_mask) -> str``
        Text of the peak for the end event (and of the current value for the start).
    """

    __slots__ = ("kind", "hold_s", "describe", "active", "t_start", "t_last", "peak", "legs")

    def __init__(self, kind: str, describe, hold_s: float = 0.25) -> None:
        self.kind = kind
        self.hold_s = hold_s
        self.describe = describe
        self.reset()

    def reset(self) -> None:
        """Forget any ongoing intervention (no end event)."""
        self.active = False
        self.t_start = 0.0
        self.t_last = 0.0
        self.peak = 0.0
        self.legs = 0

    def update(self, t: float, on: bool, value: float, legs: int, events: list) -> None:
        """Account for one step.

        Parameters
        ----------
        t : float
            Time of the step, s.
        on : bool
            Whether the intervention acts at this step.
        value : float
            Its size at this step (larger = stronger); the peak is the maximum.
        legs : int
            Bit mask of the legs involved (0 if not leg-specific).
        events : list
            :class:`Event` s are appended here.
        """
        if on:
            if not self.active:
                self.active = True
                self.t_start = t
                self.peak = value
                self.legs = legs
                events.append(Event(self.kind, f"started: {self.describe(value, legs)}"))
            else:
                if value > self.peak:
                    self.peak = value
                self.legs |= legs
            self.t_last = t
        elif self.active and t - self.t_last >= self.hold_s:
            self.active = False
            dur = self.t_last - self.t_start
            events.append(
                Event(
                    self.kind,
                    f"ended after {dur:.3f} s (last active at t = {self.t_last:.3f} s); peak "
                    f"{self.describe(self.peak, self.legs)}",
                )
            )
