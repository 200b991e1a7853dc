"""Cue metrics on synthetic signals whose answers are known by construction.

Thresholds: Benson et al. 1986 (linear: x 0.063, y 0.057, z 0.154 m/s^2) and 1989
(angular: roll 2.04, pitch 2.07, yaw 1.5 deg/s), as quoted in REFERENCE.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from washout_sim.maths.frames import G
from washout_sim.metrics import BETTER, CueSignals, compute_metrics, metric_names
from washout_sim.metrics.cue import (
    correlation,
    delay_s,
    episodes,
    false_cue_mask,
    ls_gain,
    rms_error,
)
from washout_sim.perception import AXES

DT = 1.0 / 120.0
THR = {  # Benson 1986 / 1989
    "f_x": 0.063,
    "f_y": 0.057,
    "f_z": 0.154,
    "w_roll": math.radians(2.04),
    "w_pitch": math.radians(2.07),
    "w_yaw": math.radians(1.5),
}


def flight(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A smooth multi-axis aircraft cue history: every axis well above threshold."""
    f = np.column_stack(
        [
            0.8 * np.sin(0.7 * t) + 0.3 * np.sin(2.3 * t + 0.4),
            0.5 * np.sin(1.1 * t + 1.0) + 0.2 * np.sin(3.7 * t),
            -G + 1.2 * np.sin(0.9 * t + 0.3) + 0.4 * np.sin(4.1 * t),
        ]
    )
    w = np.column_stack(
        [
            0.20 * np.sin(0.6 * t + 0.2) + 0.05 * np.sin(2.9 * t),
            0.10 * np.sin(1.3 * t) + 0.04 * np.sin(3.3 * t + 1.0),
            0.15 * np.sin(0.5 * t + 2.0) + 0.03 * np.sin(2.1 * t),
        ]
    )
    return f, w


def make(t, f_a, w_a, f_c, w_c, **kw) -> CueSignals:
    n = t.size
    base = dict(
        tilt=np.zeros((n, 2)),
        tilt_rate=np.zeros((n, 2)),
        tilt_rate_limit=math.radians(3.0),  # SIMONA tilt rate limit (REFERENCE.md)
        leg_length=np.full((n, 6), 1.0),
        leg_length_min=0.8,
        leg_length_max=1.2,
        leg_velocity=np.zeros((n, 6)),
        leg_velocity_max=0.5,
        leg_acceleration=np.zeros((n, 6)),
        leg_acceleration_max=10.0,
        limiter_interventions=0,
        fk_residual=np.zeros(n),
    )
    base.update(kw)
    return CueSignals(t, f_a, w_a, f_c, w_c, **base)


T40 = np.arange(0.0, 40.0, DT)


def test_every_named_metric_is_produced_in_catalogue_order_with_unit_and_direction():
    f, w = flight(T40)
    ms = compute_metrics(make(T40, f, w, f, w))
    assert tuple(ms) == metric_names()
    assert len(set(ms)) == len(ms)
    for name, m in ms.items():
        assert m.better in BETTER and m.unit and m.description, name


def test_identical_signals_are_perfect_raw_and_perceived():
    f, w = flight(T40)
    ms = compute_metrics(make(T40, f, w, f.copy(), w.copy()))
    for axis in AXES:
        for d in ("", "perceived."):
            k = f"{axis}.{d}"
            assert ms.value(k + "rms_error") == 0.0
            assert ms.value(k + "correlation") == pytest.approx(1.0, abs=1e-12)
            assert ms.value(k + "gain") == pytest.approx(1.0, abs=1e-12)
            assert abs(ms.value(k + "delay_s")) < 1e-6
            assert ms.value(k + ("false_cue_time_s" if d else "raw_false_cue_time_s")) == 0.0
    assert ms.value("overall.correlation") == pytest.approx(1.0, abs=1e-12)
    assert ms.value("overall.perceived.correlation") == pytest.approx(1.0, abs=1e-12)
    assert ms.value("overall.raw_false_cue_count") == 0.0
    assert ms.value("overall.perceived.false_cue_count") == 0.0
    assert ms.value("score") == 0.0  # perfect cues, no platform motion
    assert ms.value("data.nonfinite_samples") == 0.0
    assert ms.notes == ()


@pytest.mark.parametrize("lag", [0, 5, 12, 30])
def test_delayed_copy_gives_its_delay(lag):
    f, w = flight(T40)
    f_c, w_c = flight(T40 - lag * DT)  # cab lags the aircraft by `lag` samples
    ms = compute_metrics(make(T40, f, w, f_c, w_c))
    for axis in AXES:
        assert ms.value(f"{axis}.delay_s") == pytest.approx(lag * DT, abs=DT), axis
        assert ms.value(f"{axis}.perceived.delay_s") == pytest.approx(lag * DT, abs=DT), axis


def test_a_cab_that_leads_has_no_delay():
    f, w = flight(T40)
    f_c, w_c = flight(T40 + 7 * DT)  # the cab leads by 7 samples: not physical
    ms = compute_metrics(make(T40, f, w, f_c, w_c))
    for axis in AXES:
        assert math.isnan(ms.value(f"{axis}.delay_s")), axis


def test_scaled_copy_gives_its_gain_about_the_gravity_level():
    f, w = flight(T40)
    k = 0.6
    f_c = f * k
    f_c[:, 2] = -G + k * (f[:, 2] + G)  # scale the z deviation, keep gravity
    ms = compute_metrics(make(T40, f, w, f_c, k * w))
    for axis in AXES:
        assert ms.value(f"{axis}.gain") == pytest.approx(k, rel=1e-9), axis
        # The models are linear and start in steady state: gain k survives perception.
        assert ms.value(f"{axis}.perceived.gain") == pytest.approx(k, rel=1e-6), axis
        assert ms.value(f"{axis}.correlation") == pytest.approx(1.0, abs=1e-12)
    rms_x = np.sqrt(np.mean(((1 - k) * f[:, 0]) ** 2))
    assert ms.value("f_x.rms_error") == pytest.approx(rms_x, rel=1e-12)


def test_sign_flip_is_a_false_cue_while_the_aircraft_cue_is_above_threshold():
    n = T40.size
    f_a = np.tile([0.0, 0.0, -G], (n, 1))
    f_a[(T40 >= 2.0) & (T40 < 4.0), 1] = 0.2  # 2 s and 1 s pulses, above 0.057 m/s^2
    f_a[(T40 >= 6.0) & (T40 < 7.0), 1] = -0.2
    f_c = f_a.copy()
    f_c[:, 1] *= -1.0
    w = np.zeros((n, 3))
    ms = compute_metrics(make(T40, f_a, w, f_c, w))
    # the raw, per-sample diagnostic
    assert ms.value("f_y.raw_false_cue_count") == 2
    assert ms.value("f_y.raw_false_cue_time_s") == pytest.approx(3.0, abs=2 * DT)
    assert ms.value("f_x.raw_false_cue_time_s") == 0.0
    assert ms.value("f_z.raw_false_cue_time_s") == 0.0  # gravity alone is no false cue
    assert ms.value("overall.raw_false_cue_time_s") == pytest.approx(3.0, abs=2 * DT)
    # perceived, 0.2 m/s^2 is about the 0.17 m/s^2 design threshold after the otolith
    # (gain < 1): not a perceived false cue (tests/test_metrics_false_cues.py has those)
    assert ms.value("overall.perceived.false_cue_time_s") == 0.0
    assert ms.value("f_y.gain") == pytest.approx(-1.0)
    assert ms.value("f_y.correlation") == pytest.approx(-1.0)


def test_cab_cue_while_the_aircraft_is_still_is_a_false_cue_in_every_axis():
    n = T40.size
    f_a = np.tile([0.0, 0.0, -G], (n, 1))
    w_a = np.zeros((n, 3))
    f_c, w_c = f_a.copy(), w_a.copy()

    def on(t0, t1):
        return (T40 >= t0) & (T40 < t1)

    f_c[on(1.0, 1.5), 0] = 0.1  # above 0.063: false, 0.5 s
    f_c[on(3.0, 4.0), 0] = 0.05  # below: not felt
    f_c[on(5.0, 5.25), 2] = -G - 0.2  # z deviation 0.2 > 0.154: false, 0.25 s
    f_c[on(6.0, 8.0), 2] = -G + 0.1  # z deviation below 0.154: not felt
    w_c[on(10.0, 10.75), 0] = math.radians(3.0)  # roll 3 deg/s > 2.04: false, 0.75 s
    w_c[on(12.0, 13.0), 0] = math.radians(2.0)  # below: not felt
    w_c[on(14.0, 14.5), 2] = -math.radians(2.0)  # yaw 2 deg/s > 1.5: false, 0.5 s
    ms = compute_metrics(make(T40, f_a, w_a, f_c, w_c))
    expect = {"f_x": 0.5, "f_y": 0.0, "f_z": 0.25, "w_roll": 0.75, "w_pitch": 0.0, "w_yaw": 0.5}
    for axis, time_s in expect.items():
        got = ms.value(f"{axis}.raw_false_cue_time_s")
        assert got == pytest.approx(time_s, abs=2 * DT), axis
        assert ms.value(f"{axis}.raw_false_cue_count") == (1 if time_s else 0), axis
    assert ms.value("overall.raw_false_cue_count") == 4
    assert ms.value("overall.raw_false_cue_time_s") == pytest.approx(2.0, abs=4 * DT)
    # A still aircraft has no shape to follow: correlation, gain, delay undefined, said so.
    assert math.isnan(ms.value("f_x.correlation")) and math.isnan(ms.value("w_yaw.gain"))
    assert math.isnan(ms.value("overall.correlation"))
    assert any("aircraft still" in note for note in ms.notes)


def test_platform_usage_percentages_and_counts():
    f, w = flight(T40)
    n = T40.size
    legs = np.full((n, 6), 1.0)
    legs[100, 2] = 1.15  # 0.15 of the 0.2 half-stroke from mid (1.0 m): 75 %
    legs[200, 4] = 0.82  # 0.18 of 0.2: 90 %
    vel = np.zeros((n, 6))
    vel[300, 1] = -0.4  # of 0.5 m/s: 80 %
    acc = np.zeros((n, 6))
    acc[400, 5] = 2.5  # of 10 m/s^2: 25 %
    tilt_rate = np.zeros((n, 2))
    tilt_rate[50, 1] = -0.04
    tilt = np.zeros((n, 2))
    tilt[60, 0] = 0.1
    fk = np.zeros(n)
    fk[70] = 3e-9
    sig = make(
        T40,
        f,
        w,
        f,
        w,
        leg_length=legs,
        leg_velocity=vel,
        leg_acceleration=acc,
        tilt=tilt,
        tilt_rate=tilt_rate,
        limiter_interventions=7,
        fk_residual=fk,
    )
    ms = compute_metrics(sig)
    assert ms.value("stroke.peak_use_pct") == pytest.approx(90.0)
    assert ms.value("velocity.peak_use_pct") == pytest.approx(80.0)
    assert ms.value("acceleration.peak_use_pct") == pytest.approx(25.0)
    assert ms.value("tilt_rate.peak_rad_s") == pytest.approx(0.04)
    assert ms.value("tilt_rate.peak_over_limit") == pytest.approx(0.04 / math.radians(3.0))
    assert ms.value("tilt.peak_rad") == pytest.approx(0.1)
    assert ms.value("limiter.interventions") == 7
    assert ms.value("fk.residual_max_m") == pytest.approx(3e-9)
    no_limit = compute_metrics(make(T40, f, w, f, w, tilt_rate_limit=0.0))
    assert math.isnan(no_limit.value("tilt_rate.peak_over_limit"))


def test_nan_segments_are_excluded_and_reported():
    f, w = flight(T40)
    f_c, w_c = 0.7 * f, 0.7 * w
    f_c[:, 2] = f[:, 2]
    bad = (T40 >= 10.0) & (T40 < 12.0)
    f_a = f.copy()
    f_a[bad] = np.nan  # the aircraft went NaN for 2 s
    w_c[T40 >= 35.0] = np.nan  # and the cab's rates are missing at the end (a park)
    legs = np.full((T40.size, 6), 1.0)
    legs[T40 >= 35.0] = np.nan
    sig = make(T40, f_a, w, f_c, w_c, leg_length=legs)
    ms = compute_metrics(sig)
    n_bad = int(np.count_nonzero(bad | (T40 >= 35.0)))
    assert ms.value("data.nonfinite_samples") == n_bad
    assert any(f"{n_bad} of {T40.size}" in note for note in ms.notes)
    assert any("leg_length" in note for note in ms.notes)
    for name, m in ms.items():
        if name.endswith(("rms_error", "correlation", "gain", "false_cue_time_s")):
            assert math.isfinite(m.value), name
    ok = ~bad
    expect = np.sqrt(np.mean((f_c[ok, 0] - f[ok, 0]) ** 2))
    assert ms.value("f_x.rms_error") == pytest.approx(expect, rel=1e-12)
    assert ms.value("f_x.gain") == pytest.approx(0.7, rel=1e-9)
    assert ms.value("w_roll.gain") == pytest.approx(0.7, rel=1e-9)
    assert ms.value("w_roll.delay_s") == pytest.approx(0.0, abs=DT)
    assert ms.value("stroke.peak_use_pct") == 0.0


def test_signals_are_validated():
    f, w = flight(T40)
    with pytest.raises(ValueError, match="f_cab"):
        make(T40, f, w, f[:, :2], w)
    with pytest.raises(ValueError, match="uniformly"):
        make(T40 * np.linspace(1.0, 1.1, T40.size), f, w, f, w)
    with pytest.raises(ValueError, match="leg_length_max"):
        make(T40, f, w, f, w, leg_length_min=1.3)
    with pytest.raises(ValueError, match="limiter_interventions"):
        make(T40, f, w, f, w, limiter_interventions=-1)
    sig = make(T40, f, w, f, w)
    with pytest.raises(ValueError):
        sig.f_cab[0, 0] = 1.0  # read-only copies


def test_primitives_on_edge_cases():
    assert math.isnan(rms_error(np.array([np.nan]), np.array([1.0])))
    assert math.isnan(correlation(np.ones(10), np.arange(10.0)))  # constant: undefined
    assert math.isnan(ls_gain(np.zeros(5), np.ones(5)))
    assert math.isnan(delay_s(np.zeros(50), np.ones(50), DT, 1.0))
    assert episodes(np.array([True, True, False, True, False, False, True])) == 3
    assert episodes(np.array([], dtype=bool)) == 0
    a = np.array([0.1, 0.1, 0.0, -0.1, np.nan])
    c = np.array([0.1, -0.1, 0.1, -0.05, 1.0])
    np.testing.assert_array_equal(false_cue_mask(a, c, 0.063), [False, True, True, False, False])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    lag=st.integers(-60, 60),
    scale=st.floats(-5.0, 5.0).filter(lambda k: abs(k) > 1e-3),
)
def test_properties_on_random_signals(seed, lag, scale):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.normal(size=1200 + 200))  # a random walk: broadband, low-pass
    a = x[100:1300]
    c = x[100 - lag : 1300 - lag]
    d = delay_s(a, c, DT, 1.0)
    if lag >= 0:
        assert d == pytest.approx(lag * DT, abs=DT)
    else:  # the cab leads: no delay, never a negative one
        assert math.isnan(d)
    assert ls_gain(a, scale * a) == pytest.approx(scale, rel=1e-9)
    r = correlation(a, c + rng.normal(size=a.size))
    assert -1.0 <= r <= 1.0
    assert correlation(a, scale * a) == pytest.approx(math.copysign(1.0, scale), abs=1e-9)
    assert rms_error(a, c) >= 0.0


@settings(max_examples=300, deadline=None)
@given(n=st.integers(1, 10**8))
def test_fft_length_is_scipys_fast_real_length(n):
    from scipy.fft import next_fast_len

    from washout_sim.metrics.cue import _fast_len

    assert _fast_len(n) == next_fast_len(n, real=True)
