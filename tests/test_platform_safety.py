"""Safety layers: the actuator guard's limits at every step whatever comes in (hypothesis),
the smooth limiter's common scale and soft knee, and the park after a fault."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from washout_sim.maths.frames import G
from washout_sim.platform import (
    ActuatorGuard,
    PlatformStage,
    SmoothLimiter,
    ik,
    load_platform,
    max_step_to_stop,
    soft_knee,
)

DT = 1.0 / 120.0
RTOL = 1e-9


@pytest.fixture(scope="module")
def geom():
    return load_platform("default")


GEOM = load_platform("default")


def limit_violations(geom, c, dt=DT):
    """Steps where the commanded lengths ``c`` (n, 6) break the stroke, velocity or
    acceleration limit, with ``v`` and ``a`` the first and second backward differences and
    the state at rest at neutral before the first step (the guard's contract)."""
    L0 = geom.neutral_lengths_m
    full = np.vstack([L0, L0, c])
    v = np.diff(full, axis=0)[1:] / dt
    a = np.diff(full, n=2, axis=0) / (dt * dt)
    lo, hi = geom.usable_stroke_m
    bad = {
        "position": np.flatnonzero(np.any((c < lo - RTOL * lo) | (c > hi + RTOL * hi), axis=1)),
        "velocity": np.flatnonzero(np.any(np.abs(v) > geom.max_velocity_mps * (1 + RTOL), 1)),
        "acceleration": np.flatnonzero(
            np.any(np.abs(a) > geom.max_acceleration_mps2 * (1 + RTOL), axis=1)
        ),
        "nonfinite": np.flatnonzero(~np.all(np.isfinite(c), axis=1)),
    }
    return {k: v for k, v in bad.items() if len(v)}


# -- the stopping bound --------------------------------------------------------------------


@given(
    d=st.floats(0.0, 1.0),
    delta=st.floats(1e-7, 1e-2),
)
@settings(max_examples=300, deadline=None)
def test_max_step_to_stop_is_the_exact_discrete_bound(d, delta):
    def distance(w):  # step w, then brake by delta per step until stopped
        total, x = w, w - delta
        while x > 0:
            total += x
            x -= delta
        return total

    w = max_step_to_stop(d, delta)
    assert 0.0 <= w <= d
    assert distance(w) <= d * (1 + 1e-9) + 1e-15
    if d > 1e-12:
        assert distance(w * (1 + 1e-6) + 1e-12) > d
    if d > 1e4 * delta:  # continuous limit v^2 = 2 a d
        assert w == pytest.approx(math.sqrt(2 * delta * d), rel=2e-2)


# -- the guard alone --------------------------------------------------------------------------

hostile_value = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(0.5, 2.0),
    st.sampled_from([0.0, 1e300, -1e300, math.nan, math.inf, -math.inf]),
)


# desired lengths held for a while (so runs toward a stroke end happen), any values
held_segments = st.lists(
    st.tuples(st.lists(hostile_value, min_size=6, max_size=6), st.integers(1, 60)),
    min_size=1,
    max_size=10,
)


@given(held_segments)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_guard_holds_every_limit_for_any_desired_sequence(segments):
    g = ActuatorGuard(GEOM, DT)
    out = np.array([list(g.step(d)) for d, n in segments for _ in range(n)])
    assert limit_violations(GEOM, out) == {}


def test_guard_is_transparent_inside_the_limits(geom):
    t = np.arange(600) * DT
    L0 = geom.neutral_lengths_m
    # starts at rest (1 - cos), well inside the stroke, velocity and acceleration limits
    desired = L0 + 0.05 * (1 - np.cos(2 * np.pi * 0.5 * t))[:, None] * np.linspace(-1, 1, 6)
    g = ActuatorGuard(geom, DT)
    events = []
    out = []
    for i, d in enumerate(desired.tolist()):
        out.append(list(g.step(d)))
        g.report(i * DT, events)
    np.testing.assert_array_equal(out, desired)
    assert events == []


def test_guard_brakes_before_the_stroke_end_and_reports_once(geom):
    """A run at the upper end at full speed: the guard brakes to a halt exactly at hi."""
    lo, hi = geom.usable_stroke_m
    L0 = geom.neutral_lengths_m.tolist()
    g = ActuatorGuard(geom, DT)
    events = []
    c = []
    for i in range(500):
        c.append(list(g.step([10.0] * 6 if i < 300 else L0)))  # far beyond the end, then back
        g.report(i * DT, events)
        if i == 299:
            assert c[-1][0] == pytest.approx(hi, abs=1e-12)  # halted exactly at the end
            at_end = [e.kind for e in events]
    c = np.array(c)
    assert limit_violations(geom, c) == {}
    assert np.max(c) <= hi
    np.testing.assert_allclose(c[-1], L0, atol=1e-12)
    # accelerating (acceleration bound), cruising (velocity), braking for the end (position,
    # still acting while the command asks beyond it): one start event each, not one per step
    assert at_end == [
        "guard_acceleration",
        "guard_velocity",
        "guard_position",
        "guard_acceleration",
        "guard_velocity",
    ]
    kinds = [e.kind for e in events]
    for kind in ("guard_acceleration", "guard_velocity", "guard_position"):
        mine = [e.detail for e in events if e.kind == kind]
        assert len(mine) % 2 == 0 and len(mine) <= 6
        assert all(d.startswith("started" if j % 2 == 0 else "ended") for j, d in enumerate(mine))
    assert len(kinds) < 20


# -- the smooth limiter ---------------------------------------------------------------------


def test_soft_knee_is_smooth_monotone_and_below_one():
    k = 0.8
    assert soft_knee(0.5, k) == 0.5 and soft_knee(k, k) == k
    h = 1e-7
    assert (soft_knee(k + h, k) - k) / h == pytest.approx(1.0, abs=1e-6)  # C1 at the knee
    us = np.linspace(0, 50, 2001)
    out = np.array([soft_knee(u, k) for u in us])
    assert np.all(np.diff(out) >= 0) and np.all(out <= 1.0)
    assert soft_knee(1.5, k) < 1.0  # 1 is only reached in rounding, far beyond the stroke
    assert soft_knee(1e300, k) == 1.0


def test_limiter_passes_small_commands_untouched(geom):
    lim = SmoothLimiter(geom)
    q = [0.02, -0.03, -geom.neutral_height_m + 0.01, 0.02, -0.03, 0.05]
    assert lim.limit(*q) == 1.0
    assert lim.pose.tolist() == q
    np.testing.assert_allclose(lim.lengths, ik(geom, q[:3], q[3:]), rtol=1e-14)


@pytest.mark.parametrize(
    "direction",
    [[1, 0, 0, 0, 0, 0], [0, 0, -1, 0, 0, 0], [0, 0, 0, 0, 1, 0], [0.5, -0.3, 0.2, 0.1, 0.4, -0.6]],
)
def test_limiter_scales_along_the_command_with_a_soft_knee(geom, direction):
    lim = SmoothLimiter(geom)
    q0 = geom.neutral_pose
    L0 = geom.neutral_lengths_m
    lo, hi = geom.usable_stroke_m
    dev = np.array(direction, float)
    prev_use, prev_reach = 0.0, 0.0
    amps = np.linspace(0.0, 3.0, 151)[1:]
    for amp in amps:
        cmd = q0 + amp * dev
        s = lim.limit(*cmd.tolist())
        assert 0.0 < s <= 1.0
        # the limited pose is on the segment neutral -> command (no axis distorts another)
        np.testing.assert_allclose(lim.pose, q0 + s * amp * dev, atol=1e-15)
        L = ik(geom, lim.pose[:3], lim.pose[3:])
        np.testing.assert_allclose(lim.lengths, L, rtol=1e-14)
        use = max(np.max(np.where(L >= L0, (L - L0) / (hi - L0), (L0 - L) / (L0 - lo))), 0)
        knee = min(soft_knee(lim.use_command, geom.limiter_knee), 1 - 1e-9)
        assert use == pytest.approx(knee, abs=1e-10)
        assert use < 1.0 and lo < L.min() and L.max() < hi
        assert use >= prev_use - 1e-10  # monotone along the ray ...
        reach = s * amp  # ... and continuous: the limited deviation moves at most as the
        assert -1e-12 <= reach - prev_reach <= (amps[1] - amps[0]) * (1 + 1e-9)  # command does
        prev_use, prev_reach = use, reach
    assert s < 0.5  # and it really limited


def test_limiter_survives_huge_commands(geom):
    lim = SmoothLimiter(geom)
    lo, hi = geom.usable_stroke_m
    for q in (
        [1e6, 0, 0, 0, 0, 0],
        [0, 0, -1e300, 0, 0, 0],
        [0, 0, -1, 1e5, -1e5, 1e300],
        [1e308, -1e308, 1e308, 1e308, 1e308, 1e308],
    ):
        s = lim.limit(*q)
        assert 0.0 <= s < 1e-3
        assert all(math.isfinite(x) for x in lim.pose)
        assert lo <= min(lim.lengths) and max(lim.lengths) <= hi


# -- the whole stage under hostile command streams --------------------------------------------

SEGMENTS = st.lists(
    st.tuples(
        st.sampled_from(["hold", "step10g", "chirp", "jump", "huge", "nan", "inf", "stale"]),
        st.integers(1, 80),  # length in steps
        st.integers(0, 5),  # axis
        st.floats(-1.0, 1.0),  # signed size
    ),
    min_size=1,
    max_size=8,
)


def build_stream(geom, segments):
    """Commanded p_BP_B, attitude (n, 3) and fresh flags (n,) from segment descriptions."""
    rows, fresh = [], []
    q = geom.neutral_pose.copy()
    for kind, n, axis, size in segments:
        t = np.arange(n) * DT
        seg = np.tile(q, (n, 1))
        ok = np.ones(n, bool)
        if kind == "step10g":  # 10 g along one axis (or 10 g worth of angle, in rad/s^2)
            seg[:, axis] += 0.5 * 10 * G * np.sign(size or 1) * t * t
        elif kind == "chirp":  # frequency sweeping up to 30 rad/s, large amplitude
            w = 30.0 * t / max(t[-1], DT)
            seg[:, axis] += size * np.sin(w * t)
        elif kind == "jump":
            seg[:, axis] += size * 1e3
        elif kind == "huge":
            seg[:, axis] = math.copysign(1e300, size)
        elif kind == "nan":
            seg[n // 2 :, axis] = math.nan
        elif kind == "inf":
            seg[n // 2 :, axis] = math.copysign(math.inf, size)
        elif kind == "stale":
            ok[:] = False
            seg[:, axis] = math.nan  # what a stale sample holds must not matter
        rows.append(seg)
        fresh.append(ok)
        if np.all(np.isfinite(seg[-1])):
            q = seg[-1].copy()
    q = np.vstack(rows)
    return q[:, :3], q[:, 3:], np.concatenate(fresh)


@given(SEGMENTS)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_stage_limits_hold_at_every_step_for_hostile_streams(segments):
    g = GEOM
    p, e, fresh = build_stream(g, segments)
    r = PlatformStage(g, DT).run(p, e, fresh)
    assert limit_violations(g, r.commanded_length) == {}
    # the servo's achieved lengths stay inside the physical stroke
    assert np.all(r.length >= g.min_length_m) and np.all(r.length <= g.max_length_m)
    assert np.all(np.abs(r.velocity) <= g.max_velocity_mps * (1 + RTOL))
    # FK always converged here, and the achieved pose is finite
    assert np.all(r.fk_converged) and np.all(np.isfinite(r.pose))
    assert np.all(r.fk_residual <= 1e-9)
    assert np.all((r.scale >= 0) & (r.scale <= 1))
    # once parked, parked for good
    if r.parked.any():
        first = int(np.argmax(r.parked))
        assert r.parked[first:].all()
        kinds = [ev.kind for _, ev in r.events]
        assert kinds.count("fault_nonfinite") + kinds.count("fault_stale") == 1


# -- park ------------------------------------------------------------------------------------


def moving_command(geom, n):
    t = np.arange(n) * DT
    q = np.tile(geom.neutral_pose, (n, 1))
    q[:, 0] += 0.15 * np.sin(2 * np.pi * 0.4 * t)
    q[:, 2] += 0.08 * np.sin(2 * np.pi * 0.7 * t)
    q[:, 4] += 0.15 * np.sin(2 * np.pi * 0.5 * t)
    q[:, 5] += 0.1 * np.sin(2 * np.pi * 0.3 * t)
    return q


@pytest.mark.parametrize("fault", ["nan", "inf", "stale"])
def test_park_reaches_neutral_within_the_limits_and_stays(geom, fault):
    n, k_fault = 1500, 150
    q = moving_command(geom, n)  # and it keeps moving after the fault: to be ignored
    fresh = np.ones(n, bool)
    if fault == "stale":
        fresh[k_fault:] = False
    else:
        q[k_fault, 1] = math.nan if fault == "nan" else -math.inf
    stage = PlatformStage(geom, DT)
    r = stage.run(q[:, :3], q[:, 3:], fresh)
    k_park = int(np.argmax(r.parked))
    if fault == "stale":  # parks at the first step more than stale_timeout_s after the last
        last_fresh = k_fault - 1  # fresh sample
        assert (k_park - last_fresh) * DT > geom.stale_timeout_s
        assert (k_park - 1 - last_fresh) * DT <= geom.stale_timeout_s + 1e-12
    else:
        assert k_park == k_fault
    assert r.parked[k_park:].all() and not r.parked[:k_park].any()
    c = r.commanded_length
    assert limit_violations(geom, c) == {}
    # park limits on the way back (backward differences from the fault step on)
    v = np.diff(c, axis=0) / DT
    a = np.diff(c, n=2, axis=0) / DT**2
    assert np.all(np.abs(a[k_park - 1 :]) <= geom.park_acceleration_mps2 * (1 + RTOL))
    L0 = geom.neutral_lengths_m
    at_neutral = np.all(c == L0, axis=1)  # exactly
    k_done = k_park + int(np.argmax(at_neutral[k_park:]))
    assert at_neutral[k_done:].all() and k_done > k_park
    assert np.all(np.abs(v[k_done - 1 :]) <= geom.park_velocity_mps * (1 + RTOL))
    # the servo settles there too, and the achieved pose is neutral
    np.testing.assert_allclose(r.length[-1], L0, atol=1e-9)
    np.testing.assert_allclose(r.pose[-1], geom.neutral_pose, atol=1e-8)  # FK tol 1e-9 m
    assert np.all(r.scale[k_park:] == 0.0)
    kinds = [(i, ev.kind) for i, ev in r.events if ev.kind.startswith(("fault", "park"))]
    expected = "fault_stale" if fault == "stale" else "fault_nonfinite"
    assert [k for _, k in kinds] == [expected, "park", "park"]
    # the end is reported when at neutral *and* at rest: the step after arriving
    assert kinds[0][0] == k_park and kinds[2][0] == k_done + 1
    # latched: reset() is the only way out
    out = stage.step(q[0, :3] + [0.1, 0, 0], q[0, 3:])
    assert out.parked
    stage.reset()
    out = stage.step(q[0, :3] + [0.1, 0, 0], q[0, 3:])
    assert not out.parked and out.commanded_length[0] != L0[0]


def test_short_gaps_hold_the_last_command(geom):
    n = 300
    q = moving_command(geom, n)
    fresh = np.ones(n, bool)
    gap = int(geom.stale_timeout_s / DT)  # exactly the timeout: not yet stale
    fresh[100 : 100 + gap] = False
    held = q.copy()
    held[100 : 100 + gap] = q[99]
    a = PlatformStage(geom, DT).run(q[:, :3], q[:, 3:], fresh)
    b = PlatformStage(geom, DT).run(held[:, :3], held[:, 3:])
    assert not a.parked.any()
    np.testing.assert_array_equal(a.commanded_length, b.commanded_length)
