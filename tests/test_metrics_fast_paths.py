"""compute_metrics shares work between axes (one selection of the joint samples, the delay
search's transforms batched per axis in shared buffers, the mask's spectrum once); every
number must still be, bit for bit, what the public primitives give for that axis alone."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_metrics_cue import DT, flight, make

from washout_sim.maths.frames import G
from washout_sim.metrics import MetricOptions, compute_metrics, prepare_reference
from washout_sim.metrics import cue as cue_module
from washout_sim.metrics.cue import (
    correlation,
    delay_s,
    false_cue_episodes,
    false_cue_mask,
    ls_gain,
    rms_error,
)
from washout_sim.perception import AXES, perceive

T20 = np.arange(0.0, 20.0, DT)


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _signals(seed: int, lag: int, gaps: bool):
    """A flight, and a cab that follows it late, scaled and noisy; with ``gaps``,
    non-finite stretches in both (a park after a fault, a hostile stream)."""
    rng = np.random.default_rng(seed)
    f, w = flight(T20)
    f_c = np.roll(f, lag, axis=0) * rng.uniform(0.5, 1.2) + rng.normal(scale=0.05, size=f.shape)
    w_c = np.roll(w, lag, axis=0) * rng.uniform(0.5, 1.2) + rng.normal(scale=0.01, size=w.shape)
    f_c[:, 2] += G * 0.2 * rng.uniform()  # off the gravity level: a gain about it to find
    if gaps:
        k = int(rng.integers(0, T20.size - 200))
        f_c[k : k + int(rng.integers(1, 200)), int(rng.integers(0, 3))] = np.nan
        w[int(rng.integers(0, T20.size)), int(rng.integers(0, 3))] = np.inf
    return f, w, f_c, w_c


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), lag=st.integers(0, 40), gaps=st.booleans())
def test_every_axis_metric_is_its_primitive_bit_for_bit(seed, lag, gaps):
    f, w, f_c, w_c = _signals(seed, lag, gaps)
    sig = make(T20, f, w, f_c, w_c)
    ms = compute_metrics(sig)
    dt = sig.dt  # the median step of t: DT to rounding
    opt = MetricOptions()
    peak = opt.min_peak_correlation
    ep = {"min_duration_s": opt.false_cue_min_s, "release": opt.false_cue_release}
    for domain, rest, (A, C) in (
        ("", (0.0, 0.0, -G), (np.hstack([f, w]), np.hstack([f_c, w_c]))),
        (
            "perceived.",
            (0.0, 0.0, -G * opt.otolith.dc_gain),
            (np.hstack(perceive(T20, f, w, dt)), np.hstack(perceive(T20, f_c, w_c, dt))),
        ),
    ):
        thresholds = (opt.scoring if domain else opt.thresholds).as_tuple()
        for i, axis in enumerate(AXES):
            a, c = A[:, i], C[:, i]
            r = rest[i] if i < 3 else 0.0
            key = f"{axis}.{domain}"
            assert _bits(ms.value(key + "rms_error")) == _bits(rms_error(a, c))
            assert _bits(ms.value(key + "correlation")) == _bits(correlation(a, c))
            assert _bits(ms.value(key + "gain")) == _bits(ls_gain(a - r, c - r))
            assert _bits(ms.value(key + "delay_s")) == _bits(delay_s(a, c, dt, opt.max_lag_s, peak))
            joint = np.isfinite(a) & np.isfinite(c)
            a_m, c_dev = np.where(joint, a - r, np.nan), c - r
            if domain:
                false = false_cue_episodes(a_m, c_dev, thresholds[i], dt, **ep)
                missing = false_cue_episodes(c_dev, a_m, thresholds[i], dt, **ep)
                assert ms.value(key + "false_cue_count") == false.shape[0]
                assert ms.value(key + "missing_cue_count") == missing.shape[0]
                for name, e in (("false_cue_time_s", false), ("missing_cue_time_s", missing)):
                    assert ms.value(key + name) == float(np.sum(e[:, 1] - e[:, 0])) * dt
            else:
                mask = false_cue_mask(a_m, c_dev, thresholds[i])
                assert ms.value(key + "raw_false_cue_time_s") == float(np.count_nonzero(mask)) * dt
    assert ms.value("data.nonfinite_samples") == float(gaps and np.count_nonzero(
        ~np.isfinite(np.hstack([f, w, f_c, w_c])).all(axis=1)
    ))  # fmt: skip
    assert any(math.isfinite(ms.value(f"{a}.delay_s")) for a in AXES)  # the search ran


@pytest.mark.parametrize("gaps", [False, True])
def test_a_run_too_long_for_the_shared_buffers_gives_the_same_numbers(monkeypatch, gaps):
    f, w, f_c, w_c = _signals(7, 12, gaps)
    sig = make(T20, f, w, f_c, w_c)
    shared = compute_metrics(sig)
    ref_shared = compute_metrics(sig, reference=prepare_reference(sig))
    monkeypatch.setattr(cue_module, "_WORK_BYTES", 0)  # every run "too long": one by one
    alone = compute_metrics(sig)
    ref_alone = compute_metrics(sig, reference=prepare_reference(sig))
    for ms in (ref_shared, alone, ref_alone):
        assert [_bits(m.value) for m in ms.values()] == [_bits(m.value) for m in shared.values()]
        assert ms.notes == shared.notes


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, width=64)
        | st.sampled_from([0.0, -0.0, 1.0]),  # ties, signed zeros
        min_size=1,
        max_size=40,
    ),
    st.booleans(),
)
def test_the_median_of_a_runs_steps_is_numpys_bit_for_bit(values, steps_like):
    """``finite_median`` (no ``numpy.ma`` import) gives ``np.median``'s value for finite
    input, odd and even lengths, ties and extremes; and a run's steps, nearly equal."""
    from washout_sim.metrics.signals import finite_median

    x = np.array(values)
    if steps_like:
        x = 1 / 120 + x * 1e-310  # a run's sample steps: equal but for the last bits
    got, want = finite_median(x), float(np.median(x))
    assert struct.pack("<d", got) == struct.pack("<d", want), (got, want)
