"""The pacer: absolute deadlines on a monotonic clock, late steps counted, never skipped.

A fake clock stands in for the wall clock, so the tests assert deadlines and counts, never
how fast this machine is.
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from washout_sim.realtime.pacer import Pacer


class FakeClock:
    """A monotonic clock in ns that moves only when slept on or worked on."""

    def __init__(self, t0: int = 1_000_000_000, overshoot_ns: int = 0) -> None:
        self.now = t0
        self.overshoot_ns = overshoot_ns

    def __call__(self) -> int:
        self.now += 1000  # every reading costs a microsecond: a spin loop ends
        return self.now

    def sleep(self, s: float) -> None:
        self.now += round(s * 1e9) + self.overshoot_ns


def test_steps_go_out_at_absolute_deadlines_without_drift():
    clk = FakeClock()
    p = Pacer(120.0, clock=clk, sleep=clk.sleep)
    out = []
    for _ in range(1200):
        p.wait()
        out.append(clk.now)
        clk.now += 3_000_000  # 3 ms of work per step
    # step k leaves at (just after) t0 + k / 120 s: no error accumulates over 10 s
    for k, t in enumerate(out):
        assert 0 <= t - p.deadline_ns(k) < 10_000
        assert p.deadline_ns(k) == p.t0_ns + round(k * 1e9 / 120)
    s = p.stats()
    assert s.steps == 1200 and s.overruns == 0
    assert s.max_s < 1e-5


def test_a_late_step_is_counted_not_skipped_and_the_schedule_holds():
    clk = FakeClock()
    p = Pacer(100.0, clock=clk, sleep=clk.sleep)  # 10 ms period
    t = []
    for k in range(10):
        p.wait()
        t.append(clk.now)
        clk.now += 25_000_000 if k == 3 else 1_000_000  # step 3 works 25 ms
    due = [p.t0_ns + k * 10_000_000 for k in range(10)]
    # steps 4 and 5 were due while step 3 worked: they go out at once, late, not skipped
    assert p.overruns == 2
    # step 3 ended 15 ms after step 4 was due, step 4 (1 ms) 6 ms after step 5 was
    assert t[4] - due[4] == pytest.approx(15_000_000, abs=5000)
    assert t[5] - due[5] == pytest.approx(6_000_000, abs=5000)
    # from step 6 on, the original schedule again (absolute deadlines, no re-basing)
    for k in range(6, 10):
        assert 0 <= t[k] - due[k] < 5000
    s = p.stats()
    assert s.steps == 10
    assert s.max_s == pytest.approx(15e-3, abs=5e-6)


def test_sleep_overshoot_shows_as_lateness():
    clk = FakeClock(overshoot_ns=300_000)  # the OS wakes us 0.3 ms later than asked
    p = Pacer(120.0, clock=clk, sleep=clk.sleep)
    for _ in range(50):
        p.wait()
        clk.now += 1_000_000
    s = p.stats()
    assert s.overruns == 0
    # the pacer asks to wake 0.2 ms early, then spins: 0.1 ms of the 0.3 ms shows
    assert s.p50_s == pytest.approx(1e-4, abs=5e-6)


@given(st.lists(st.integers(0, 30_000_000), min_size=1, max_size=200))
def test_every_step_is_paced_and_none_leaves_before_its_deadline(work):
    clk = FakeClock()
    p = Pacer(120.0, clock=clk, sleep=clk.sleep)
    for w in work:
        p.wait()
        assert clk.now >= p.deadline_ns(p.k - 1)
        clk.now += w
    s = p.stats()
    assert s.steps == len(work)
    assert 0 <= s.overruns < len(work)
    assert 0.0 <= s.p50_s <= s.p99_s <= s.max_s


def test_rate_must_be_positive():
    with pytest.raises(ValueError):
        Pacer(0.0)
