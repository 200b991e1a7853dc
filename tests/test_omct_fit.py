"""The first-harmonic fit: exact on a sine with offset and drift, residual as a
nonlinearity indicator."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from washout_sim.omct.fit import first_harmonic

T = np.arange(2400) / 120.0  # 20 s


@settings(max_examples=50, deadline=None)
@given(
    amp=st.floats(1e-6, 1e3),
    phase=st.floats(-np.pi, np.pi),
    offset=st.floats(-1e3, 1e3),
    drift=st.floats(-1.0, 1.0),
    periods=st.integers(1, 20),
)
def test_recovers_amplitude_and_phase(amp, phase, offset, drift, periods):
    w = 2 * np.pi * periods / 20.0
    y = amp * np.sin(w * T + phase) + offset + drift * T
    Y, res = first_harmonic(T, y, w)
    assert abs(abs(Y) - amp) <= 1e-8 * (amp + abs(offset) + 20)
    assert abs(np.angle(Y * np.exp(-1j * phase))) < 1e-7 * (1 + (abs(offset) + 20) / amp)
    assert res < 1e-6 * (1 + (abs(offset) + 20) / amp)


def test_clipped_sine_has_a_large_residual():
    w = 2 * np.pi / 4.0
    y = np.clip(np.sin(w * T), -0.5, 0.5)
    _, res = first_harmonic(T, y, w)
    assert res > 0.05
    _, res_lin = first_harmonic(T, 0.5 * np.sin(w * T), w)
    assert res_lin < 1e-12


def test_non_finite_output_is_nan():
    y = np.sin(T)
    y[5] = np.nan
    Y, res = first_harmonic(T, y, 1.0)
    assert np.isnan(Y) and np.isnan(res)
