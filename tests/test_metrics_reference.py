"""The aircraft's side of the cue metrics computed once (``prepare_reference``).

For any cab following the same aircraft cues, ``compute_metrics(sig, reference=ref)`` must
give the metrics of ``compute_metrics(sig)`` bit for bit (every value's float64 bits, NaN
where NaN, the same notes): a tuning study's objective must be the one ``replay`` computes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_metrics_cue import DT, flight, make

from washout_sim.maths.frames import G
from washout_sim.metrics import MetricOptions, compute_metrics, prepare_reference
from washout_sim.metrics import cue as cue_module

T30 = np.arange(0.0, 30.0, DT)
T95 = np.arange(0.0, 95.0, DT)  # 11400 samples: reductions longer than numpy's 8192 buffer


def _bits(ms) -> tuple[dict[str, bytes], tuple[str, ...]]:
    return {k: np.float64(m.value).tobytes() for k, m in ms.items()}, ms.notes


def _cabs(t: np.ndarray, f: np.ndarray, w: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cabs a washout could give: delayed, scaled, with a false cue, parked (NaN), still."""
    f_late, w_late = flight(t - 9 * DT)
    scaled = f * 0.5
    scaled[:, 2] = -G + 0.5 * (f[:, 2] + G)
    false_cue = f_late.copy()
    false_cue[len(t) // 3 : len(t) // 3 + 240, 1] += 0.4  # 2 s of sway the aircraft lacks
    parked_f, parked_w = f_late.copy(), w_late.copy()
    parked_f[len(t) // 2 :, :] = np.nan  # a fault parks the cab: no cue from there on
    parked_w[len(t) // 2 :, 0] = np.nan
    still_f = np.tile([0.0, 0.0, -G], (len(t), 1))
    return [
        (f_late, w_late),
        (scaled, 0.7 * w),
        (false_cue, w_late),
        (parked_f, parked_w),
        (still_f, np.zeros_like(w)),
    ]


@pytest.mark.parametrize("t", [T30, T95], ids=["30s", "95s"])
def test_the_reference_gives_the_metrics_bit_for_bit_for_every_cab(t):
    f, w = flight(t)
    f[:, 2] = -G  # a still axis in the aircraft: correlation, gain and delay undefined there
    cabs = _cabs(t, f, w)
    ref = prepare_reference(make(t, f, w, *cabs[0]))
    for f_c, w_c in cabs:
        sig = make(t, f, w, f_c, w_c)
        assert _bits(compute_metrics(sig, reference=ref)) == _bits(compute_metrics(sig))


def test_an_aircraft_with_non_finite_samples_is_served_too():
    f, w = flight(T30)
    f[1000:1100, 0] = np.nan
    w[2000:2010, :] = np.inf
    ref = prepare_reference(make(T30, f, w, f, w))
    for f_c, w_c in _cabs(T30, *flight(T30)):
        sig = make(T30, f, w, f_c, w_c)
        assert _bits(compute_metrics(sig, reference=ref)) == _bits(compute_metrics(sig))


def test_options_other_than_the_defaults_are_served_by_a_reference_made_with_them():
    f, w = flight(T30)
    opt = MetricOptions(max_lag_s=0.5, min_peak_correlation=0.8, activity_floor=0.5)
    ref = prepare_reference(make(T30, f, w, f, w), opt)
    for f_c, w_c in _cabs(T30, f, w):
        sig = make(T30, f, w, f_c, w_c)
        assert _bits(compute_metrics(sig, opt, reference=ref)) == _bits(compute_metrics(sig, opt))


def test_the_reference_is_used_the_aircraft_side_is_not_recomputed(monkeypatch):
    f, w = flight(T30)
    cabs = _cabs(T30, f, w)
    ref = prepare_reference(make(T30, f, w, *cabs[0]))
    # _centred: the first step of an axis's aircraft side of the delay search, once per axis
    calls = {"perceived": 0, "centred": 0}
    for name in calls:
        real = getattr(cue_module, f"_{name}")

        def counted(*args, _real=real, _name=name):
            calls[_name] += 1
            return _real(*args)

        monkeypatch.setattr(cue_module, f"_{name}", counted)
    compute_metrics(make(T30, f, w, *cabs[0]), reference=ref)
    assert calls == {"perceived": 1, "centred": 0}  # the cab's perception only
    compute_metrics(make(T30, f, w, *cabs[0]))
    assert calls == {"perceived": 3, "centred": 12}  # both sides, every axis
    # a cab that is not finite where the aircraft is: those axes fall back to computing it
    compute_metrics(make(T30, f, w, *cabs[3]), reference=ref)
    assert calls["perceived"] == 4 and calls["centred"] == 12 + 4 * 2


def test_a_reference_of_other_aircraft_cues_sample_time_or_options_is_refused():
    f, w = flight(T30)
    w[0, 0] = 0.0
    sig = make(T30, f, w, f, w)
    ref = prepare_reference(sig)
    nudged = f.copy()
    nudged[5, 0] += 1e-12
    negative_zero = w.copy()
    negative_zero[0, 0] = -0.0  # equal as a number, not as bits: the metrics could move
    for f_a, w_a in ((nudged, w), (f, negative_zero)):
        with pytest.raises(ValueError, match="other aircraft cues"):
            compute_metrics(make(T30, f_a, w_a, f, w), reference=ref)
    with pytest.raises(ValueError, match="dt = "):
        compute_metrics(dataclasses.replace(sig, t=T30 * 1.01), reference=ref)
    with pytest.raises(ValueError, match="other metric options"):
        compute_metrics(sig, MetricOptions(max_lag_s=1.0), reference=ref)


def test_the_reference_shares_the_aircraft_arrays_and_is_read_only():
    f, w = flight(T30)
    sig = make(T30, f, w, f, w)
    ref = prepare_reference(sig)
    assert ref.f_aircraft is sig.f_aircraft and ref.w_aircraft is sig.w_aircraft
    for domain in (ref.raw, ref.perceived):
        assert domain.A.shape == (T30.size, 6) and not domain.A.flags.writeable
