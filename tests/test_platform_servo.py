"""Leg servo model: exact in the linear regime, saturations honoured, no overshoot, delay."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from washout_sim.platform import ServoModel, load_platform
from washout_sim.platform.servo import oscillator_transition, servo_advance

DT = 1.0 / 120.0


@pytest.fixture(scope="module")
def geom():
    return load_platform("default")


def fine_reference(geom, u, substeps=2000):
    """The saturated servo ODE by constant-acceleration steps of dt / 2000 (ZOH input)."""
    w, z = geom.servo_omega_rad_s, geom.servo_zeta
    A, V = geom.max_acceleration_mps2, geom.max_velocity_mps
    x, v = geom.neutral_lengths_m[0], 0.0
    h = DT / substeps
    out = []
    for uk in u:
        for _ in range(substeps):
            a = min(max(w * w * (uk - x) - 2 * z * w * v, -A), A)
            vn = min(max(v + a * h, -V), V)
            x += 0.5 * (v + vn) * h
            v = vn
        out.append((x, v))
    return np.array(out)


def run(servo, u):
    rows = []
    for uk in u:
        length, vel, acc = servo.step(np.full(6, uk))
        rows.append((length[0], vel[0], acc[0]))
        np.testing.assert_array_equal(length, length[0])  # six identical legs
    return np.array(rows)


def test_default_servo_is_the_documented_one(geom):
    # REFERENCE.md (Moog): natural frequency 3-4x the highest motion frequency of interest
    assert geom.servo_omega_rad_s == pytest.approx(2 * np.pi * 4.0)
    assert geom.servo_zeta == 1.0
    assert ServoModel(geom, DT).delay_steps == 0


def test_linear_regime_equals_the_exact_zoh_discretisation(geom):
    L0 = geom.neutral_lengths_m[0]
    t = np.arange(240) * DT
    u = L0 + 0.002 * np.sin(2 * np.pi * 1.5 * t) + 0.003 * (t > 0.5)  # small: no saturation
    got = run(ServoModel(geom, DT), u)
    w, z = geom.servo_omega_rad_s, geom.servo_zeta
    M = np.zeros((3, 3))  # augmented (l - L0, v, u - L0) with a held input
    M[:2, :2] = [[0, 1], [-w * w, -2 * z * w]]
    M[1, 2] = w * w
    Phi = expm(M * DT)
    x = np.zeros(2)
    for k, uk in enumerate(u):
        x = Phi[:2, :2] @ x + Phi[:2, 2] * (uk - L0)
        assert got[k, 0] - L0 == pytest.approx(x[0], abs=1e-14)
        assert got[k, 1] == pytest.approx(x[1], abs=1e-12)


def test_saturated_regime_matches_a_fine_integration(geom):
    L0 = geom.neutral_lengths_m[0]
    t = np.arange(90) * DT
    u = L0 + 0.12 * (t > 0.05) - 0.2 * (t > 0.45)  # big steps: both saturations act
    got = run(ServoModel(geom, DT), u)
    ref = fine_reference(geom, u)
    assert np.max(np.abs(got[:, 1])) == pytest.approx(geom.max_velocity_mps)  # it saturates
    np.testing.assert_allclose(got[:, 0], ref[:, 0], atol=1e-4)
    np.testing.assert_allclose(got[:, 1], ref[:, 1], atol=2e-2)


def test_saturations_and_no_overshoot(geom):
    L0 = geom.neutral_lengths_m[0]
    for step in (0.001, 0.05, 0.2, -0.2):
        u = np.full(240, L0 + step)
        got = run(ServoModel(geom, DT), u)
        assert np.all(np.abs(got[:, 1]) <= geom.max_velocity_mps * (1 + 1e-12))
        assert np.all(np.abs(got[:, 2]) <= geom.max_acceleration_mps2 * (1 + 1e-12))
        # critically damped: it approaches the command from one side only
        assert np.all((got[:, 0] - L0) * np.sign(step) <= abs(step) + 1e-12)
        assert got[-1, 0] == pytest.approx(L0 + step, abs=1e-6)


def test_transport_delay_shifts_the_response(geom):
    L0 = geom.neutral_lengths_m[0]
    u = L0 + 0.01 * np.sin(np.arange(200) * DT * 7.0)
    base = run(ServoModel(geom, DT), u)
    delayed_geom = dataclasses.replace(geom, servo_delay_s=3 * DT)
    s = ServoModel(delayed_geom, DT)
    assert s.delay_steps == 3
    delayed = run(s, u)
    np.testing.assert_array_equal(delayed[3:], base[:-3])
    np.testing.assert_array_equal(delayed[:3, 0], L0)


def test_step_returns_its_reused_buffers_and_reset(geom):
    s = ServoModel(geom, DT)
    L0 = geom.neutral_lengths_m
    out1 = s.step(L0 + 0.01)
    out2 = s.step(L0 + 0.01)
    assert all(a is b for a, b in zip(out1, out2, strict=True))
    s.reset(L0)
    np.testing.assert_array_equal(s.length, L0)
    np.testing.assert_array_equal(s.velocity, 0.0)


def test_kernel_on_the_record_is_the_step(geom):
    """The fused loop calls servo_advance on the servo's record: the same state as step()."""
    delayed = dataclasses.replace(geom, servo_delay_s=2 * DT)
    a, b = ServoModel(delayed, DT), ServoModel(delayed, DT)
    L0 = geom.neutral_lengths_m
    rng = np.random.default_rng(3)
    for k in range(200):
        u = L0 + rng.normal(0.0, 0.05, 6) * (k % 50 < 25)  # saturating jumps, then holds
        a.step(u)
        servo_advance(b.record, u)
        np.testing.assert_array_equal(b.st, a.st)
    assert np.shares_memory(b.record.st.length, b.st) and np.shares_memory(b.pos, b.st)
    np.testing.assert_array_equal(
        b.record.st.delay_line[:3], a.st_layout.view(a.st[: a.st_layout.size])["delay_line"]
    )


@settings(max_examples=300, deadline=None)
@given(
    omega=st.floats(0.1, 400.0),
    zeta=st.one_of(st.just(1.0), st.floats(0.01, 20.0)),
    omega_h=st.floats(1e-4, 1.0),
)
def test_oscillator_transition_is_the_matrix_exponential(omega, zeta, omega_h):
    # the closed form the servo uses instead of scipy.linalg.expm (start-up time), over
    # substeps of omega h <= 1 (the servo takes omega h <= 0.25)
    h = omega_h / omega
    A = np.array([[0.0, 1.0], [-omega * omega, -2.0 * zeta * omega]])
    want = expm(A * h)
    got = oscillator_transition(omega * omega, 2.0 * zeta * omega, h)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())
