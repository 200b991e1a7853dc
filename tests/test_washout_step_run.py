"""step() and run() agree (ARCHITECTURE sec. 4), on random and hostile input streams.

Also the two building blocks that make them agree: the bank stepper (lfilter's arithmetic)
and the smooth input limit (one scalar formula for both paths).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import signal

from washout_sim.cueing.classical import OUTPUT_FIELDS, PRESETS, ClassicalWashout
from washout_sim.cueing.classical.softlimit import KNEE_FRACTION, soft_limit, soft_limit_scalar
from washout_sim.cueing.classical.washout import WASHOUT, washout_apply_limit, washout_step
from washout_sim.maths.frames import G
from washout_sim.maths.lti import BankStepper, ContinuousTF, FilterBank

DT = 1.0 / 120.0
LEVEL = np.array([0.0, 0.0, -G])

# Samples: mostly ordinary flight, some 10 g steps, some NaN/inf, some absurd rates.
_value = st.one_of(
    st.floats(-30.0, 30.0),
    st.sampled_from([10 * G, -10 * G, math.nan, math.inf, -math.inf, 1e6, -1e300]),
)
_rate = st.one_of(st.floats(-2.0, 2.0), st.sampled_from([math.nan, math.inf, 500.0, -4.0]))


@st.composite
def streams(draw):
    n = draw(st.integers(1, 240))
    base = draw(hnp.arrays(float, (n, 3), elements=st.floats(-3.0, 3.0)))
    f = LEVEL + base
    w = draw(hnp.arrays(float, (n, 3), elements=st.floats(-0.5, 0.5)))
    for _ in range(draw(st.integers(0, 6))):  # hostile samples, and held steps
        i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, 2))
        hold = draw(st.integers(1, 60))
        f[i : i + hold, j] = draw(_value)
        w[i : i + draw(st.integers(1, 3)), draw(st.integers(0, 2))] = draw(_rate)
    cuts = sorted(draw(st.lists(st.integers(0, n), max_size=4)))
    limits = draw(st.lists(st.floats(0.0, 1.0), min_size=len(cuts), max_size=len(cuts)))
    return f, w, cuts, limits


def rows(obj) -> np.ndarray:
    return np.concatenate([np.atleast_2d(getattr(obj, name)) for name, _ in OUTPUT_FIELDS], axis=1)


@pytest.mark.parametrize("preset", sorted(PRESETS))
@settings(max_examples=60, deadline=None)
@given(data=streams())
def test_step_equals_run_on_any_stream(preset: str, data) -> None:
    """Stepping sample by sample equals run() over segments, apply_limit between them."""
    f, w, cuts, limits = data
    stepped = ClassicalWashout(PRESETS[preset], DT)
    batched = ClassicalWashout(PRESETS[preset], DT)
    a_rows, a_fault, b_rows, b_fault = [], [], [], []
    bounds = [0, *cuts, len(f)]
    for seg, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        for k in range(lo, hi):
            out = stepped.step(f[k], w[k])
            a_rows.append(rows(out)[0])
            a_fault.append(out.input_fault)
        res = batched.run(f[lo:hi], w[lo:hi])
        b_rows.extend(rows(res))
        b_fault.extend(res.input_fault.tolist())
        if seg < len(limits):
            stepped.apply_limit(limits[seg])
            batched.apply_limit(limits[seg])
    a, b = np.array(a_rows), np.array(b_rows)
    assert np.isfinite(a).all()
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert a_fault == b_fault
    bad = ~(np.isfinite(f).all(axis=1) & np.isfinite(w).all(axis=1))
    assert (np.array(a_fault)[bad]).all()
    np.testing.assert_allclose(rows(stepped.output), rows(batched.output), rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(data=streams())
def test_kernels_on_the_buffer_are_the_stage(data) -> None:
    """What a fused loop does -- the kernels on the record of ``buffer`` -- equals the
    methods bit for bit, and leaves the object's own state (run() continues from it)."""
    f, w, cuts, limits = data
    by_method = ClassicalWashout(PRESETS["paper"], DT)
    by_kernel = ClassicalWashout(PRESETS["paper"], DT)
    a = WASHOUT.record(by_kernel.buffer)[0]
    assert np.shares_memory(by_kernel.flat, by_kernel.buffer)
    scale = dict(zip(cuts, limits, strict=True))
    for k in range(len(f)):
        out = by_method.step(f[k], w[k])
        fault = washout_step(a, f[k], w[k])
        assert fault == out.input_fault
        np.testing.assert_array_equal(rows(by_kernel.output)[0], rows(out)[0])
        if k in scale:
            by_method.apply_limit(scale[k])
            washout_apply_limit(a, scale[k])
    half = len(f) // 2
    np.testing.assert_array_equal(  # run() filters from the state the kernels left
        rows(by_kernel.run(f[:half], w[:half])), rows(by_method.run(f[:half], w[:half]))
    )
    by_kernel.reset()
    by_method.reset()
    assert not a.ind.st.any() and not a.trans.st.any() and not a.st.attitude.any()
    np.testing.assert_array_equal(
        rows(by_kernel.step(f[0], w[0])), rows(by_method.step(f[0], w[0]))
    )


@settings(max_examples=100, deadline=None)
@given(
    hnp.arrays(float, st.integers(1, 80), elements=st.floats(-1e6, 1e6)),
    st.floats(0.05, 50.0),
)
def test_soft_limit_properties(x: np.ndarray, limit: float) -> None:
    y = soft_limit(x, limit)
    scalar = np.array([soft_limit_scalar(v, limit) for v in x.tolist()])
    np.testing.assert_array_equal(y, scalar)  # one formula for step and run
    assert (np.abs(y) <= limit).all()  # bounded (reaches the asymptote only in rounding)
    small = np.abs(x) <= KNEE_FRACTION * limit
    np.testing.assert_array_equal(y[small], x[small])  # exactly linear below the knee
    np.testing.assert_array_equal(soft_limit(-x, limit), -y)  # odd
    order = np.argsort(x)
    assert (np.diff(y[order]) >= 0.0).all()  # monotonic


def test_soft_limit_is_smooth_at_the_knee() -> None:
    """Value, slope and curvature continuous at the knee: no corner felt as a bump."""
    limit = 6.0
    knee = KNEE_FRACTION * limit
    h = 1e-4
    f = lambda v: soft_limit_scalar(v, limit)  # noqa: E731
    slope_out = (f(knee + h) - f(knee)) / h
    assert slope_out == pytest.approx(1.0, abs=1e-3)
    curvature = (f(knee + h) - 2 * f(knee) + f(knee - h)) / h**2
    assert abs(curvature) < 1e-2
    assert f(1e12) <= limit and f(1e12) == pytest.approx(limit)
    assert soft_limit_scalar(math.inf, limit) == pytest.approx(limit)


def _mixed_bank() -> FilterBank:
    return FilterBank(
        [
            ContinuousTF((1.0, 0.0), (1.0, 0.5), 0.5),  # first order
            ContinuousTF((4.0,), (1.0, 2.8, 4.0), 2.0),  # second-order low-pass
            ContinuousTF((1.0, 0.0, 0.0, 0.0), (1.0, 5.4, 7.28, 1.69), 2.6),  # third order
            ContinuousTF((0.5,), (1.0,)),  # static gain
        ],
        DT,
    )


@settings(max_examples=50, deadline=None)
@given(hnp.arrays(float, st.tuples(st.integers(1, 300), st.just(4)), elements=st.floats(-1e3, 1e3)))
def test_bank_stepper_is_lfilter_bit_for_bit(u: np.ndarray) -> None:
    bank = _mixed_bank()
    stepper = BankStepper(bank)
    half = len(u) // 2
    stepped = []
    for row in u[:half]:
        stepper.u[:] = row
        stepped.append(stepper.step().copy())
    rest = bank.run(u[half:])  # continue from the stepped state
    ref = np.column_stack(
        [signal.lfilter(bank.b[i], bank.a[i], u[:, i]) for i in range(bank.n_channels)]
    )
    np.testing.assert_array_equal(np.vstack([*stepped, rest]) if stepped else rest, ref)


def test_bank_stepper_writes_into_the_given_buffer() -> None:
    bank = _mixed_bank()
    buf = np.zeros(10)
    stepper = BankStepper(bank, out=buf[3:7])
    stepper.u[:] = 1.0
    y = stepper.step()
    assert np.shares_memory(y, buf) and buf[3:7].any() and not buf[:3].any()
    with pytest.raises(ValueError):
        BankStepper(bank, out=np.zeros(3))
