"""False-cue episodes, causal delay and the cue-fidelity score, on constructed signals.

Scoring thresholds (perceived signals): design values attributed to Reid & Nahon
(*unverified*, REFERENCE.md): 0.17 m/s^2 (x, y), 0.28 m/s^2 (z); roll 3.0, pitch 3.6,
yaw 2.6 deg/s. Minimum episode 0.5 s and release 0.8 x threshold are project choices
(MetricOptions).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_metrics_cue import DT, flight, make

from washout_sim.frames import G
from washout_sim.metrics import MetricOptions, compute_metrics
from washout_sim.metrics.cue import delay_s, false_cue_episodes
from washout_sim.perception import AXES, PerceptionThresholds, scoring_thresholds
from washout_sim.washout.presets import PRESETS

T = np.arange(0.0, 30.0, DT)


def box(t0: float, t1: float) -> np.ndarray:
    return ((T >= t0) & (T < t1)).astype(float)


def test_an_episode_shorter_than_the_minimum_is_not_counted():
    a = np.zeros(T.size)
    c = 1.0 * box(1.0, 1.4) + 1.0 * box(5.0, 5.6) + 1.0 * box(9.0, 11.0)
    ep = false_cue_episodes(a, c, 0.5, DT, min_duration_s=0.5)
    np.testing.assert_array_equal(ep, [[600, 672], [1080, 1320]])  # the 0.4 s one is dropped
    assert false_cue_episodes(a, c, 0.5, DT, min_duration_s=0.0).shape == (3, 2)


def test_hysteresis_keeps_an_episode_through_a_shallow_dip_only():
    a = np.zeros(T.size)
    shallow = 1.0 * box(1.0, 2.0) + 0.9 * box(2.0, 2.2) + 1.0 * box(2.2, 3.0)
    deep = 1.0 * box(1.0, 2.0) + 0.7 * box(2.0, 2.2) + 1.0 * box(2.2, 3.0)
    # threshold 0.95: 0.9 is below it but above the release level 0.8 * 0.95 = 0.76
    ep = false_cue_episodes(a, shallow, 0.95, DT, min_duration_s=0.5, release=0.8)
    np.testing.assert_array_equal(ep, [[120, 360]])
    ep = false_cue_episodes(a, deep, 0.95, DT, min_duration_s=0.5, release=0.8)
    np.testing.assert_array_equal(ep, [[120, 240], [264, 360]])
    # an episode never starts below the threshold, however long the cue stays above release
    assert false_cue_episodes(a, 0.9 * np.ones(T.size), 0.95, DT).shape == (0, 2)


def test_wrong_sign_is_false_same_sign_above_threshold_is_not_nan_ends_an_episode():
    a = 2.0 * box(1.0, 5.0)
    ep = false_cue_episodes(a, -a, 1.0, DT)
    np.testing.assert_array_equal(ep, [[120, 600]])
    assert false_cue_episodes(a, 0.5 * a + 0.1, 0.5, DT).shape == (0, 2)  # same sign: cue given
    c = -a.copy()
    c[300] = np.nan  # splits 4 s into two 2 s episodes
    np.testing.assert_array_equal(false_cue_episodes(a, c, 1.0, DT), [[120, 300], [301, 600]])


def rotation(t0: float, t1: float, rate: float, ramp_s: float = 0.2) -> np.ndarray:
    """A rate that ramps up to `rate` in `ramp_s`, holds, ramps down: rad/s."""
    up = np.clip((T - t0) / ramp_s, 0.0, 1.0)
    down = np.clip((t1 - T) / ramp_s, 0.0, 1.0)
    return rate * np.minimum(up, down)


def test_overall_false_cue_time_counts_overlapping_axes_once():
    n = T.size
    f_a = np.tile([0.0, 0.0, -G], (n, 1))
    w_a = np.zeros((n, 3))
    w_c = np.zeros((n, 3))
    # Rates and durations chosen so that the canals' perceived rate stays above the release
    # level during the rotation (it decays with tau_L = 5.73 s) and the after-effect of the
    # stop, R (1 - exp(-3 / 5.73)), stays below the threshold.
    w_c[:, 0] = rotation(2.0, 5.0, math.radians(6.0))  # roll, 2-5 s (threshold 3 deg/s)
    w_c[:, 2] = rotation(4.0, 7.0, math.radians(5.0))  # yaw, 4-7 s (2.6 deg/s): overlaps 1 s
    ms = compute_metrics(make(T, f_a, w_a, f_a.copy(), w_c))
    roll = ms.value("w_roll.perceived.false_cue_time_s")
    yaw = ms.value("w_yaw.perceived.false_cue_time_s")
    total = ms.value("overall.perceived.false_cue_time_s")
    assert roll == pytest.approx(3.0, abs=0.3) and yaw == pytest.approx(3.0, abs=0.3)
    assert total == pytest.approx(5.0, abs=0.3)  # 2-7 s, not 3 + 3
    assert total < roll + yaw - 0.7
    assert ms.value("overall.perceived.false_cue_count") == 1
    # the score's term: the share of the six channels' time with a false cue
    assert ms.value("score.false_cue_fraction") == pytest.approx((roll + yaw) / (6 * 30.0))
    # the aircraft is still, so it has no cue for the cab to miss
    assert ms.value("overall.perceived.missing_cue_time_s") == 0.0
    assert ms.value("score.missing_cue_fraction") == 0.0


def test_a_cue_the_cab_does_not_give_is_a_missing_cue():
    """The roles of a false cue exchanged: the aircraft rolls, the cab does not (or the
    other way round); a reversed cab cue is both a missing and a false cue."""
    n = T.size
    f_a = np.tile([0.0, 0.0, -G], (n, 1))
    w_a = np.zeros((n, 3))
    w_a[:, 0] = rotation(2.0, 5.0, math.radians(6.0))  # roll 2-5 s, twice the threshold
    still = compute_metrics(make(T, f_a, w_a, f_a.copy(), np.zeros((n, 3))))
    missing = still.value("w_roll.perceived.missing_cue_time_s")
    assert missing == pytest.approx(3.0, abs=0.3)
    assert still.value("overall.perceived.missing_cue_time_s") == missing
    assert still.value("overall.perceived.false_cue_time_s") == 0.0
    # only w_roll moves: the term is its share of the run
    assert still.value("score.missing_cue_fraction") == pytest.approx(missing / 30.0)
    exact = compute_metrics(make(T, f_a, w_a, f_a.copy(), w_a.copy()))
    assert exact.value("overall.perceived.missing_cue_time_s") == 0.0
    assert exact.value("score") == 0.0 < still.value("score")
    reversed_ = compute_metrics(make(T, f_a, w_a, f_a.copy(), -w_a))
    assert reversed_.value("w_roll.perceived.missing_cue_time_s") == pytest.approx(missing)
    assert reversed_.value("w_roll.perceived.false_cue_time_s") == pytest.approx(missing)
    assert reversed_.value("score") > still.value("score")
    # under the measured threshold (2.04 deg/s) the same roll is missed as long or longer
    assert still.value("score.measured.missing_cue_fraction") >= missing / 30.0 - 1e-9


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_a_preset_tilting_at_its_rate_limit_is_not_scored_a_false_cue(preset):
    """Tilt coordination at the preset's tilt-rate limit, the aircraft not rotating: the
    scoring thresholds (roll 3.0, pitch 3.6 deg/s) are at or above the limit."""
    limit = math.radians(PRESETS[preset].tilt.rate_limit_deg_s)
    thr = scoring_thresholds()
    assert limit <= thr.w_roll + 1e-12 and limit <= thr.w_pitch
    n = T.size
    f_a = np.tile([0.0, 0.0, -G], (n, 1))
    w = np.zeros((n, 3))
    for axis, col in (("w_roll", 0), ("w_pitch", 1)):
        w_c = np.zeros((n, 3))
        w_c[:, col] = rotation(2.0, 12.0, limit, ramp_s=0.05)  # an abrupt onset
        ms = compute_metrics(make(T, f_a, w, f_a.copy(), w_c))
        assert ms.value(f"{axis}.perceived.false_cue_time_s") == 0.0, axis
        # the same rotation 50 % faster is one (it fades below threshold with tau_L 5.73 s)
        w_c[:, col] *= 1.5
        ms = compute_metrics(make(T, f_a, w, f_a.copy(), w_c))
        assert ms.value(f"{axis}.perceived.false_cue_time_s") > 1.0, axis


@pytest.mark.parametrize("d_s", [0.0, 0.05, 0.25, 0.6])
def test_a_pure_delay_is_reported_as_itself(d_s):
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=T.size + 200))
    lag = int(round(d_s / DT))
    a = x[100 : 100 + T.size]
    c = x[100 - lag : 100 - lag + T.size]
    assert delay_s(a, c, DT, 2.0) == pytest.approx(d_s, abs=0.5 * DT)


def test_delay_is_null_when_undefined():
    rng = np.random.default_rng(4)
    x = np.cumsum(rng.normal(size=T.size + 800))
    a = x[400 : 400 + T.size]
    assert math.isnan(delay_s(a, x[430 : 430 + T.size], DT, 2.0))  # the cab leads 0.25 s
    assert math.isnan(delay_s(a, np.full(T.size, 3.0), DT, 2.0))  # flat cab
    assert math.isnan(delay_s(a, rng.normal(size=T.size), DT, 2.0))  # unrelated: no clear peak
    # a lag of 3 s searched within 2 s: the peak would sit on the edge, so none
    assert math.isnan(delay_s(a, x[40 : 40 + T.size], DT, 2.0))
    assert delay_s(a, x[40 : 40 + T.size], DT, 4.0) == pytest.approx(3.0, abs=DT)


def test_score_formula_on_known_parts():
    f, w = flight(T)
    k = 0.5
    f_c = f * k
    f_c[:, 2] = -G + k * (f[:, 2] + G)
    n = T.size
    legs = np.full((n, 6), 1.0)
    legs[10, 0] = 1.1  # 50 % of the 0.2 m half-stroke
    ms = compute_metrics(make(T, f, w, f_c, k * w, leg_length=legs))
    thr = scoring_thresholds()
    err = np.mean([ms.value(f"{a}.perceived.rms_error") / getattr(thr, a) for a in AXES])
    assert ms.value("score.error_thr") == pytest.approx(err, rel=1e-12)
    measured = PerceptionThresholds()
    err_m = np.mean([ms.value(f"{a}.perceived.rms_error") / getattr(measured, a) for a in AXES])
    assert ms.value("score.measured.error_thr") == pytest.approx(err_m, rel=1e-12)
    for s in ("score", "score.measured"):
        parts = [f"{s}.{t}" for t in ("error_thr", "false_cue_fraction", "missing_cue_fraction")]
        assert ms.value(s) == pytest.approx(sum(ms.value(p) for p in parts), rel=1e-12)
    # the platform's use is not a term: the same cues from a drive at its limits score the same
    far = legs.copy()
    far[:, 0] = 1.19  # 95 % of the half-stroke throughout
    at_limits = compute_metrics(make(T, f, w, f_c, k * w, leg_length=far))
    assert at_limits.value("stroke.peak_use_pct") > 90.0
    assert at_limits.value("score") == ms.value("score")
    # a better drive (closer gain) scores lower
    better = compute_metrics(make(T, f, w, 0.5 * (f + f_c), (1 + k) / 2 * w, leg_length=legs))
    assert better.value("score") < ms.value("score")


def test_options_are_validated():
    with pytest.raises(ValueError, match="false_cue_min_s"):
        MetricOptions(false_cue_min_s=-1.0)
    with pytest.raises(ValueError, match="false_cue_release"):
        MetricOptions(false_cue_release=1.5)
    with pytest.raises(ValueError, match="min_peak_correlation"):
        MetricOptions(min_peak_correlation=2.0)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    min_s=st.floats(0.0, 1.0),
    release=st.floats(0.3, 1.0),
    nan_frac=st.floats(0.0, 0.2),
)
def test_episode_properties_on_hostile_signals(seed, min_s, release, nan_frac):
    rng = np.random.default_rng(seed)
    n = 1500
    a = np.cumsum(rng.normal(scale=0.1, size=n))
    c = np.cumsum(rng.normal(scale=0.1, size=n)) * rng.choice([1.0, -1.0, 1e6])
    c[rng.random(n) < nan_frac] = np.nan
    a[rng.random(n) < nan_frac / 2] = np.inf
    thr = 0.5
    ep = false_cue_episodes(a, c, thr, DT, min_duration_s=min_s, release=release)
    assert ep.ndim == 2 and ep.shape[1] == 2
    if ep.size:
        lo, hi = ep[:, 0], ep[:, 1]
        assert (lo >= 0).all() and (hi <= n).all() and (hi > lo).all()
        assert ((hi - lo) * DT >= min_s - 1e-9).all()  # never shorter than the minimum
        assert (lo[1:] >= hi[:-1]).all()  # disjoint, in time order
        for s, e in ep:
            seg_a, seg_c = a[s:e], c[s:e]
            assert np.isfinite(seg_a).all() and np.isfinite(seg_c).all()
            assert abs(seg_c[0]) > thr and abs(seg_c[-1]) > thr  # starts and ends above
            assert (np.abs(seg_c) > release * thr).all()  # never below the release level
            assert ((np.abs(seg_a) <= thr) | (seg_a * seg_c < 0)).all()  # never a given cue
