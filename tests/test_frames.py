"""Frames: conventions defined by composition, inverses, signs (ARCHITECTURE sec. 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from washout_sim.maths.frames import (
    FT,
    KT,
    G,
    body_rates_to_euler_rates,
    euler_rates_to_body_rates,
    euler_to_matrix,
    g_B,
    matrix_to_euler,
    rotx,
    roty,
    rotz,
    specific_force_body,
)

angle = st.floats(-math.pi, math.pi, exclude_min=True)  # (-pi, pi]: matrix_to_euler range
# Pitch away from +-90 deg, where Z-Y-X Euler angles are singular (gimbal lock).
pitch = st.floats(-1.5, 1.5)
eulers = st.tuples(angle, pitch, angle).map(np.array)
vec3 = hnp.arrays(float, 3, elements=st.floats(-10.0, 10.0))
SETTINGS = settings(max_examples=200, deadline=None)


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def test_constants() -> None:
    assert G == 9.80665  # standard gravity, CGPM 1901
    assert FT == 0.3048  # international foot, 1959
    assert KT == pytest.approx(0.514444, abs=1e-6)  # 1852 m per hour
    np.testing.assert_array_equal(g_B(), [0.0, 0.0, G])  # z down: gravity is +z


def test_elementary_rotations_are_right_handed() -> None:
    """A positive rotation about x turns y towards z, about y turns z towards x, ..."""
    q = math.pi / 2
    np.testing.assert_allclose(rotx(q) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(roty(q) @ [0, 0, 1], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(rotz(q) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


@SETTINGS
@given(eulers)
def test_euler_to_matrix_is_z_y_x_composition(e: np.ndarray) -> None:
    """The convention, by composition: R = Rz(psi) Ry(theta) Rx(phi) (seed eq. 1)."""
    phi, theta, psi = e
    np.testing.assert_allclose(euler_to_matrix(e), rotz(psi) @ roty(theta) @ rotx(phi), atol=1e-15)


@SETTINGS
@given(eulers)
def test_matrix_is_a_rotation(e: np.ndarray) -> None:
    R = euler_to_matrix(e)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


@SETTINGS
@given(eulers)
def test_matrix_to_euler_inverts(e: np.ndarray) -> None:
    np.testing.assert_allclose(matrix_to_euler(euler_to_matrix(e)), e, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(hnp.arrays(float, st.tuples(st.integers(1, 20), st.just(3)), elements=st.floats(-1.5, 1.5)))
def test_vectorised_forms_equal_the_single_ones(E: np.ndarray) -> None:
    Rs = euler_to_matrix(E)
    for e, R in zip(E, Rs, strict=True):
        np.testing.assert_array_equal(R, euler_to_matrix(e))
    np.testing.assert_allclose(matrix_to_euler(Rs), E, atol=1e-9)
    W = np.ones_like(E)
    for e, d in zip(E, body_rates_to_euler_rates(E, W), strict=True):
        np.testing.assert_array_equal(d, body_rates_to_euler_rates(e, np.ones(3)))


@SETTINGS
@given(eulers, vec3)
def test_eq3_and_eq4_are_inverse(e: np.ndarray, w: np.ndarray) -> None:
    d = body_rates_to_euler_rates(e, w)
    np.testing.assert_allclose(euler_rates_to_body_rates(e, d), w, atol=1e-9 * (1 + abs(d).max()))


@SETTINGS
@given(eulers, vec3)
def test_body_rates_are_the_kinematics_of_R(e: np.ndarray, d: np.ndarray) -> None:
    """Defines eq. 3 independently: R^T dR/dt = skew(w_body) for Euler rates d.

    This also pins the corrected first row of eq. 4 (sin phi, not sin theta; REFERENCE.md),
    since eq. 4 is eq. 3's inverse.
    """
    h = 1e-6
    dR = (euler_to_matrix(e + h * d) - euler_to_matrix(e - h * d)) / (2 * h)
    W = euler_to_matrix(e).T @ dR
    w = euler_rates_to_body_rates(e, d)
    np.testing.assert_allclose(W, skew(w), atol=1e-6 * (1 + abs(d).max()))


def test_eq4_first_row_uses_sin_phi() -> None:
    """Seed eq. 4 misprint: phi_dot = p + sin(phi) tan(theta) q + cos(phi) tan(theta) r."""
    phi, theta = 0.3, 0.6
    d = body_rates_to_euler_rates(np.array([phi, theta, 0.0]), np.array([0.0, 1.0, 0.0]))
    assert d[0] == pytest.approx(math.sin(phi) * math.tan(theta), rel=1e-14)
    assert d[0] != pytest.approx(math.sin(theta) * math.tan(theta), rel=1e-3)


def test_specific_force_signs() -> None:
    """Level rest reads (0, 0, -G); nose up theta: f_x = +g sin(theta); roll right phi:
    f_y = -g sin(phi) (ARCHITECTURE sec. 2)."""
    np.testing.assert_allclose(specific_force_body(np.zeros(3), np.zeros(3)), [0, 0, -G])
    theta, phi = 0.2, 0.3
    f = specific_force_body(np.array([0.0, theta, 0.0]), np.zeros(3))
    assert f[0] == pytest.approx(G * math.sin(theta)) and f[1] == 0.0
    f = specific_force_body(np.array([phi, 0.0, 0.0]), np.zeros(3))
    assert f[1] == pytest.approx(-G * math.sin(phi)) and f[0] == 0.0
    # Forward acceleration when level: f_x > 0; a 1.2 g pull-up: f_z = -1.2 g.
    assert specific_force_body(np.zeros(3), np.array([2.0, 0.0, 0.0]))[0] == pytest.approx(2.0)
    f = specific_force_body(np.zeros(3), np.array([0.0, 0.0, -0.2 * G]))
    assert f[2] == pytest.approx(-1.2 * G)


@SETTINGS
@given(eulers, vec3)
def test_specific_force_is_R_transpose_of_a_minus_g(e: np.ndarray, a: np.ndarray) -> None:
    f = specific_force_body(e, a)
    np.testing.assert_allclose(euler_to_matrix(e) @ f + g_B(), a, atol=1e-12)
    assert np.linalg.norm(specific_force_body(e, np.zeros(3))) == pytest.approx(G)
