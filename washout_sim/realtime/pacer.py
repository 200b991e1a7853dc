"""Pace a loop to the wall clock: absolute deadlines, no drift, late steps counted."""

from __future__ import annotations

import time
from array import array
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Pacer", "PacingStats"]

# Below this much time left, spin instead of sleeping: the kernel's sleep overshoots by tens
# of microseconds, more on a busy machine.
_SPIN_NS = 200_000


@dataclass(frozen=True)
class PacingStats:
    """Lateness of the steps of a paced loop.

    Attributes
    ----------
    steps : int
        Steps paced.
    overruns : int
        Steps whose work was not done by their deadline (run late, never skipped).
    p50_s, p99_s, max_s : float
        Lateness: how long after its deadline each step went out, s.
    """

    steps: int
    overruns: int
    p50_s: float
    p99_s: float
    max_s: float

    def text(self) -> str:
        """One line for a run's summary."""
        return (
            f"pacing: {self.steps} steps, lateness p50 {self.p50_s * 1e3:.3f} ms, "
            f"p99 {self.p99_s * 1e3:.3f} ms, max {self.max_s * 1e3:.3f} ms; "
            f"{self.overruns} overruns"
        )


class Pacer:
    """Step ``k`` goes out at ``t0 + k / rate_hz`` on a monotonic clock.

    Deadlines are absolute, taken from the first :meth:`wait`, so errors never accumulate:
    a late step is followed by the next one at its own deadline (at once if that passed too).
    No step is ever skipped; one that was not ready by its deadline counts as an overrun.

    Parameters
    ----------
    rate_hz : float
    clock : callable, optional
        Monotonic clock in ns (default :func:`time.monotonic_ns`).
    sleep : callable, optional
        Sleep for a number of seconds (default :func:`time.sleep`).
    """

    def __init__(
        self,
        rate_hz: float,
        *,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.period_ns = 1e9 / rate_hz
        self.clock, self.sleep = clock, sleep
        self.t0_ns: int | None = None
        self.k = 0
        self.overruns = 0
        self._late_ns = array("q")

    def deadline_ns(self, k: int) -> int:
        """Deadline of step ``k`` on the clock (after the first :meth:`wait`)."""
        assert self.t0_ns is not None
        return self.t0_ns + round(k * self.period_ns)

    def wait(self) -> int:
        """Wait for the next step's deadline; returns its lateness, ns (>= 0).

        The first call starts the clock (lateness 0).
        """
        now = self.clock()
        if self.t0_ns is None:
            self.t0_ns = now
        due = self.deadline_ns(self.k)
        if now > due:
            self.overruns += 1
        else:
            left = due - now
            if left > _SPIN_NS:
                self.sleep((left - _SPIN_NS) / 1e9)
            while (now := self.clock()) < due:
                pass
        late = now - due
        self._late_ns.append(late)
        self.k += 1
        return late

    def stats(self) -> PacingStats:
        """Lateness percentiles and overruns so far."""
        late = np.frombuffer(self._late_ns, dtype=np.int64) / 1e9 if self._late_ns else None
        if late is None:
            return PacingStats(0, 0, 0.0, 0.0, 0.0)
        p50, p99 = np.percentile(late, [50.0, 99.0])
        return PacingStats(late.size, self.overruns, float(p50), float(p99), float(late.max()))
