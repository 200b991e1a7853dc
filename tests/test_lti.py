"""LTI core: Tustin with pre-warp, FilterBank step/run/reset (washout_sim/maths/lti.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import signal

from washout_sim.maths.lti import BankStepper, ContinuousTF, FilterBank, bank_step, tustin

DT = 1.0 / 120.0

# Designs of the kinds the washout and the perception models use.
HP2 = ContinuousTF((1.0, 0.0, 0.0), (1.0, 2.0 * 2.6, 2.6**2), 2.6)  # seed eq. 5, 2nd order
HP3 = HP2 * ContinuousTF((1.0, 0.0), (1.0, 0.5))  # times s/(s + w_b)
LP2 = ContinuousTF((25.0,), (1.0, 10.0, 25.0), 5.0)  # seed eq. 6 low-pass, Table 1
OTOLITH = ContinuousTF(  # Young & Meiry 1968: 0.4 (13.2 s + 1)/((5.33 s + 1)(0.66 s + 1))
    (0.4 * 13.2, 0.4), tuple(np.polymul([5.33, 1.0], [0.66, 1.0])), 1.0
)
LAG1 = ContinuousTF((1.0,), (1.0, 1.0), 1.0)
DESIGNS = [HP2, HP3, LP2, OTOLITH, LAG1]


def discrete_response(tf: ContinuousTF, omega: np.ndarray, dt: float = DT) -> np.ndarray:
    b, a = tustin(tf, dt)
    return signal.freqz(b, a, worN=np.atleast_1d(omega) * dt)[1]


@pytest.mark.parametrize("tf", DESIGNS)
@pytest.mark.parametrize("dt", [1 / 60, 1 / 120, 1 / 1000])
def test_tustin_is_exact_at_the_warp_frequency(tf: ContinuousTF, dt: float) -> None:
    w = tf.omega_warp
    # rtol: the polynomial coefficients of a third order at 1 kHz are ill-conditioned
    # (poles within 3e-3 of z = 1); without pre-warp the error would be 1e-6 or more.
    np.testing.assert_allclose(discrete_response(tf, w, dt), tf.freqresp([w]), rtol=1e-7)


def test_without_prewarp_the_warp_frequency_is_not_exact() -> None:
    """The pre-warp test above can fail: plain bilinear misses at 10 rad/s and 60 Hz."""
    tf = ContinuousTF((100.0,), (1.0, 2.0, 100.0), 0.0)  # resonance at 10 rad/s
    h_plain = discrete_response(tf, 10.0, 1 / 60)
    h_warp = discrete_response(ContinuousTF(tf.num, tf.den, 10.0), 10.0, 1 / 60)
    want = tf.freqresp([10.0])
    assert abs(h_plain / want - 1) > 1e-3
    assert abs(h_warp / want - 1) < 1e-11
    b, a = tustin(tf, 1 / 60)  # no pre-warp: scipy's bilinear at fs
    b_ref, a_ref = signal.bilinear([0.0, 0.0, 100.0], [1.0, 2.0, 100.0], fs=60.0)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12)
    np.testing.assert_allclose(a, a_ref, rtol=1e-12)


@pytest.mark.parametrize("tf", DESIGNS)
def test_tustin_keeps_stability_and_dc_gain(tf: ContinuousTF) -> None:
    b, a = tustin(tf, DT)
    assert a[0] == 1.0 and len(b) == len(a) == len(tf.den)
    assert (np.abs(np.roots(a)) < 1.0).all()
    assert b.sum() / a.sum() == pytest.approx(tf.freqresp([0.0])[0].real, abs=1e-9)


def test_tustin_rejects_bad_sample_times_and_warps() -> None:
    with pytest.raises(ValueError):
        tustin(LP2, 0.0)
    with pytest.raises(ValueError):
        tustin(ContinuousTF((1.0,), (1.0, 1.0), math.pi / DT), DT)  # warp at Nyquist


def test_continuous_tf_validation_and_product() -> None:
    with pytest.raises(ValueError):
        ContinuousTF((1.0, 0.0, 0.0), (1.0, 1.0))  # improper
    with pytest.raises(ValueError):
        ContinuousTF((1.0,), (0.0, 1.0))  # leading zero
    w = np.array([0.3, 3.0])
    np.testing.assert_allclose(
        HP3.freqresp(w), HP2.freqresp(w) * (1j * w) / (1j * w + 0.5), rtol=1e-14
    )
    assert HP3.omega_warp == 2.6  # the left factor's warp is kept


def _mixed_bank() -> FilterBank:
    return FilterBank([LAG1, LP2, HP3, ContinuousTF((2.0,), (1.0,))], DT)


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(float, st.tuples(st.integers(1, 300), st.just(4)), elements=st.floats(-1e3, 1e3)),
    st.integers(0, 300),
)
def test_step_equals_run(u: np.ndarray, cut: int) -> None:
    """Mixed orders (1, 2, 3 and a static gain); run continues from a stepped state."""
    cut = min(cut, len(u))
    stepped, mixed = _mixed_bank(), _mixed_bank()
    y_step = np.array([stepped.step(row).copy() for row in u])
    head = np.array([mixed.step(row).copy() for row in u[:cut]]).reshape(-1, 4)
    y_mixed = np.vstack([head, mixed.run(u[cut:])]) if cut < len(u) else head
    np.testing.assert_allclose(y_mixed, y_step, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(mixed.z, stepped.z, rtol=1e-13, atol=1e-12)


def test_bank_channels_are_independent_single_filters() -> None:
    rng = np.random.default_rng(0)
    u = rng.normal(size=(500, 4))
    bank = _mixed_bank()
    y = bank.run(u)
    for i, tf in enumerate(bank.tfs):
        b, a = tustin(tf, DT)
        np.testing.assert_allclose(y[:, i], signal.lfilter(b, a, u[:, i]), rtol=1e-12, atol=1e-14)
    out = np.empty(4)
    assert bank.step(u[0], out=out) is out  # writes where it is told


@pytest.mark.parametrize("u0", [np.array([1.0, -2.0, 3.0, 0.5]), np.zeros(4)])
def test_reset_to_steady_state(u0: np.ndarray) -> None:
    """reset(u0): a constant input u0 keeps every output at its DC value from sample 0."""
    bank = _mixed_bank()
    bank.reset(u0)
    dc = np.array([tf.freqresp([0.0])[0].real for tf in bank.tfs])
    y = bank.run(np.tile(u0, (200, 1)))
    # atol: lfilter_zi of the third-order high-pass (poles near z = 1) is good to ~1e-10.
    np.testing.assert_allclose(y, np.tile(dc * u0, (200, 1)), atol=1e-9)
    bank.reset()
    assert not bank.z.any()


def test_high_pass_washes_a_step_out_and_low_pass_passes_it() -> None:
    bank = FilterBank([HP3, LP2], DT)
    y = bank.run(np.ones((int(30 / DT), 2)))
    assert y[0, 0] == pytest.approx(1.0, abs=0.05) and abs(y[-1, 0]) < 1e-6
    assert y[-1, 1] == pytest.approx(1.0, abs=1e-9)


def test_run_on_an_empty_array_leaves_the_state_alone() -> None:
    bank = FilterBank([HP3, LP2], DT)
    bank.run(np.ones((10, 2)))
    z = bank.z.copy()
    assert bank.run(np.empty((0, 2))).shape == (0, 2)
    np.testing.assert_array_equal(bank.z, z)


def test_stepper_kernel_works_on_the_banks_own_state() -> None:
    """The stepper's st is the bank's z (flat): reset(u0), run() and stepping share it."""
    bank = _mixed_bank()
    stepper = BankStepper(bank)
    assert np.shares_memory(stepper.st, bank.z) and stepper.st.size == bank.z.size
    u0 = np.array([1.0, -2.0, 3.0, 0.5])
    bank.reset(u0)  # steady state for u0, written by lfilter_zi into z
    dc = np.array([tf.freqresp([0.0])[0].real for tf in bank.tfs])
    for _ in range(50):  # the kernel starts from that state: the output holds its DC value
        stepper.u[:] = u0
        np.testing.assert_allclose(stepper.step(), dc * u0, atol=1e-9)
    twin = _mixed_bank()
    twin.z[:] = bank.z
    u = np.array([0.3, -7.0, 2.0, 1.0])
    y = np.empty(4)
    bank_step(stepper.par, bank.z_flat, u, y)  # the kernel itself, on the bank's memory
    np.testing.assert_array_equal(y, twin.run(u[None, :])[0])  # lfilter from the same state
    np.testing.assert_array_equal(bank.z, twin.z)  # ... and bank.z moved on with it


@pytest.mark.parametrize("tf", DESIGNS)
def test_a_zero_numerator_is_the_zero_filter(tf: ContinuousTF) -> None:
    """A gain of 0 (a channel switched off): b = 0 over the design's own denominator."""
    zero = ContinuousTF(tuple(0.0 * c for c in tf.num), tf.den, tf.omega_warp)
    b, a = tustin(zero, DT)
    assert len(b) == len(a) == len(tf.den) and not b.any()
    np.testing.assert_array_equal(a, tustin(tf, DT)[1])
    bank = FilterBank([zero, tf], DT)
    y = bank.run(np.random.default_rng(1).normal(size=(50, 2)))
    assert not y[:, 0].any() and y[:, 1].any()
