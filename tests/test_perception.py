"""Vestibular models: discrete filters against their continuous designs and known physics.

Sources: otolith, Young & Meiry 1968 (K = 0.4, tau_A = 13.2 s, tau_L = 5.33 s,
tau_S = 0.66 s); canals, Telban & Cardullo 2005, NASA CR-2005-213747, *unverified*
(tau_L = 5.73 s, tau_a = 80 s, tau_S = 0.005 s, lead 0.06 s); test frequencies, ICAO 9625
OMCT (*unverified*), all as quoted in REFERENCE.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from washout_sim.maths.frames import G
from washout_sim.perception import (
    CanalParams,
    Otolith,
    OtolithParams,
    SemicircularCanals,
    perceive,
)

DT = 1.0 / 120.0  # the loop rate (ARCHITECTURE section 1)
#: ICAO 9625 OMCT test frequencies up to 10 rad/s (REFERENCE.md, *unverified*).
OMCT_RAD_S = (0.100, 0.158, 0.251, 0.398, 0.631, 1.000, 1.585, 2.512, 3.981, 6.310, 10.00)


def _measured_response(model, omega: float, settle_s: float) -> complex:
    """Complex gain of ``model`` at ``omega`` from a sine fed through ``run()``, least-squares
    fitted over whole cycles after the transient has decayed."""
    period = 2.0 * math.pi / omega
    n_cycles = max(3, math.ceil(20.0 / period))
    t_fit0 = settle_s
    t = np.arange(0.0, t_fit0 + n_cycles * period, DT)
    u = np.sin(omega * t)
    model.reset()
    y = model.run(np.repeat(u[:, None], 3, axis=1))
    sel = t >= t_fit0
    basis = np.column_stack([np.sin(omega * t[sel]), np.cos(omega * t[sel]), np.ones(sel.sum())])
    h = []
    for ch in range(3):
        (a, b, _), *_ = np.linalg.lstsq(basis, y[sel, ch], rcond=None)
        h.append(complex(a, b))  # y = |H| sin(wt + phase) = Re(H) sin + Im(H) cos
    assert max(abs(x - h[0]) for x in h) <= 1e-12 * abs(h[0])  # three identical axes
    return h[0]


@pytest.mark.parametrize(
    ("model", "settle_s"),
    [
        (Otolith(DT), 15.0 * 5.33),  # slowest pole: tau_L = 5.33 s
        (SemicircularCanals(DT), 13.0 * 80.0),  # slowest pole: adaptation tau_a = 80 s
    ],
    ids=["otolith", "canals"],
)
def test_frequency_response_matches_continuous_design_at_omct_frequencies(model, settle_s):
    tf = model.params.transfer_function()
    for omega in OMCT_RAD_S:
        h_meas = _measured_response(model, omega, settle_s)
        h_cont = complex(tf.freqresp(np.array([omega]))[0])
        gain_err = abs(h_meas) / abs(h_cont) - 1.0
        phase_err = math.degrees(np.angle(h_meas / h_cont))
        assert abs(gain_err) < 0.01, (omega, gain_err)
        assert abs(phase_err) < 2.0, (omega, phase_err)


def test_transfer_functions_are_the_published_forms():
    w = np.array(OMCT_RAD_S)
    s = 1j * w
    # Young & Meiry 1968: K (tau_A s + 1) / ((tau_L s + 1)(tau_S s + 1)).
    oto = 0.4 * (13.2 * s + 1) / ((5.33 * s + 1) * (0.66 * s + 1))
    np.testing.assert_allclose(OtolithParams().transfer_function().freqresp(w), oto, rtol=1e-12)
    # Telban & Cardullo 2005 (unverified): tau_L tau_a s^2 (0.06 s + 1) /
    # ((tau_L s + 1)(tau_a s + 1)(tau_S s + 1)).
    scc = 5.73 * 80 * s**2 * (0.06 * s + 1) / ((5.73 * s + 1) * (80 * s + 1) * (0.005 * s + 1))
    np.testing.assert_allclose(CanalParams().transfer_function().freqresp(w), scc, rtol=1e-12)


def test_otolith_static_gain_is_K_and_band_gain_about_twice_that():
    # Static gain K = 0.4; mid band K tau_A / tau_L = 0.99 (Young & Meiry 1968).
    oto = Otolith(DT)
    t = np.arange(0.0, 120.0, DT)
    y = oto.run(np.ones((t.size, 3)))
    assert y[-1] == pytest.approx(np.full(3, 0.4), abs=1e-6)
    # Between the breaks (0.19 and 1.5 rad/s) the gain rises towards, never past, the
    # asymptote K tau_A / tau_L = 0.99: about twice the static gain in the manoeuvre band.
    mag = np.abs(OtolithParams().transfer_function().freqresp(np.logspace(-3, 3, 600)))
    assert mag.max() < 0.4 * 13.2 / 5.33
    assert mag.max() > 2.0 * 0.4


def test_otolith_step_response_matches_closed_form():
    # Step response of K (ta s + 1)/((t1 s + 1)(t2 s + 1)):
    # K [1 - (t1 - ta)/(t1 - t2) e^(-t/t1) - (t2 - ta)/(t2 - t1) e^(-t/t2)].
    k, ta, t1, t2 = 0.4, 13.2, 5.33, 0.66
    # Tustin (trapezoidal) reads a sampled step as one that began half a sample earlier.
    t = np.arange(0.0, 40.0, DT)
    te = t + DT / 2.0
    expected = k * (
        1.0 - (t1 - ta) / (t1 - t2) * np.exp(-te / t1) - (t2 - ta) / (t2 - t1) * np.exp(-te / t2)
    )
    y = Otolith(DT).run(np.ones((t.size, 3)))[:, 0]
    np.testing.assert_allclose(y, expected, atol=2e-4 * k)
    assert y.max() > 1.9 * k  # the transient is felt at about unit gain before settling to K


def test_canals_wash_out_a_sustained_rotation():
    # A step of 10 deg/s: cupula and adaptation high-passes (tau_L = 5.73 s, tau_a = 80 s)
    # give w [tau_a e^(-t/tau_L) - tau_L e^(-t/tau_a)] / (tau_a - tau_L), plus the small
    # effect of the 0.06 s lead, and nothing is perceived in the end.
    w0 = math.radians(10.0)
    tl, tad = 5.73, 80.0
    t = np.arange(0.0, 700.0, DT)
    y = SemicircularCanals(DT).run(np.full((t.size, 3), w0))[:, 2]
    hp2 = w0 * (tad * np.exp(-t / tl) - tl * np.exp(-t / tad)) / (tad - tl)
    for ts in (0.5, 2.0, 10.0, 30.0, 100.0, 300.0):
        i = int(round(ts / DT))
        assert y[i] == pytest.approx(hp2[i], abs=0.02 * w0), ts
    assert abs(y[-1]) < 1e-3 * w0
    assert y.min() < -0.03 * w0  # the after-effect: adaptation makes the perception reverse


@pytest.mark.parametrize("cls", [Otolith, SemicircularCanals])
def test_step_equals_run(cls):
    rng = np.random.default_rng(7)
    u = rng.normal(size=(600, 3)) * np.array([1.0, 2.0, 5.0])
    u0 = np.array([0.1, -0.2, -G])
    a, b = cls(DT), cls(DT)
    a.reset(u0)
    b.reset(u0)
    y_run = a.run(u)
    out = np.empty(3)
    y_step = np.array([b.step(u[k], out).copy() for k in range(u.shape[0])])
    np.testing.assert_allclose(y_step, y_run, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.bank.z, a.bank.z, rtol=1e-12, atol=1e-12)


def test_perceive_starts_in_steady_state():
    n = 2400
    t = np.arange(n) * DT
    f = np.tile([0.3, -0.1, -G], (n, 1))
    w = np.tile([0.05, -0.02, 0.1], (n, 1))
    f_p, w_p = perceive(t, f, w, DT)
    np.testing.assert_allclose(f_p, 0.4 * f, rtol=1e-9)  # K times a constant, no transient
    np.testing.assert_allclose(w_p, 0.0, atol=1e-6 * 0.1)  # canals: static gain zero


def test_perceive_bridges_nan_gaps_without_poisoning_the_state():
    n = 3000
    t = np.arange(n) * DT
    f = np.tile([0.0, 0.0, -G], (n, 1))
    w = np.zeros((n, 3))
    f[1000:1100] = np.nan
    w[1000:1100, 1] = np.nan
    w[:10] = np.nan  # leading NaN too
    f_p, w_p = perceive(t, f, w, DT)
    assert np.isnan(f_p[1000:1100]).all() and np.isnan(w_p[1000:1100, 1]).all()
    assert np.isnan(w_p[:10]).all()
    ok = np.isfinite(f)
    np.testing.assert_allclose(f_p[ok], 0.4 * f[ok], rtol=1e-9)
    assert np.isfinite(w_p[10:1000]).all() and np.isfinite(w_p[1100:]).all()
    np.testing.assert_allclose(w_p[1100:], 0.0, atol=1e-9)


def test_perceive_is_linear():
    rng = np.random.default_rng(3)
    n = 1500
    t = np.arange(n) * DT
    x1, x2 = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    f1, w1 = perceive(t, x1, x2, DT)
    f2, w2 = perceive(t, x2, x1, DT)
    f3, w3 = perceive(t, 2.0 * x1 - 3.0 * x2, 2.0 * x2 - 3.0 * x1, DT)
    np.testing.assert_allclose(f3, 2.0 * f1 - 3.0 * f2, atol=1e-9)
    np.testing.assert_allclose(w3, 2.0 * w1 - 3.0 * w2, atol=1e-9)


def test_bad_inputs_raise():
    t = np.arange(10) * DT
    with pytest.raises(ValueError, match="expected t"):
        perceive(t, np.zeros((10, 2)), np.zeros((10, 3)), DT)
    with pytest.raises(ValueError, match="positive"):
        OtolithParams(tau_short=0.0)
    with pytest.raises(ValueError, match="positive"):
        CanalParams(tau_adapt=float("nan"))
