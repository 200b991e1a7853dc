"""Stewart kinematics: a published test vector, invariants, IK two ways, FK(IK) = identity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from washout_sim.maths.frames import euler_to_matrix, rotx, roty, rotz
from washout_sim.platform import (
    FKError,
    Kinematics,
    PlatformGeometry,
    fk,
    ik,
    jacobian_condition,
    leg_vectors,
    load_platform,
    pose_jacobian,
)

INCH = 0.0254


@pytest.fixture(scope="module")
def geom():
    return load_platform("default")


def random_poses(geom, n, rng, scale=1.0):
    """Poses well inside the default workspace: +-0.1 m, +-10 deg in every DOF at once."""
    q = np.empty((n, 6))
    q[:, :3] = rng.uniform(-0.1, 0.1, (n, 3)) * scale
    q[:, 2] -= geom.neutral_height_m
    q[:, 3:] = np.radians(rng.uniform(-10.0, 10.0, (n, 3))) * scale
    return q


# -- LinuxCNC genhexkins test vector (REFERENCE.md) ----------------------------------------


def linuxcnc_geometry() -> PlatformGeometry:
    """LinuxCNC genhexkins defaults (hexapod-sim config, REFERENCE.md), in our frames.

    The source frame is z up. Ours is x forward, y right, z down: the same x, and y and z
    negated -- a rotation of 180 deg about x, so still right-handed, no mirror. Inches to
    metres by 0.0254.
    """
    base_in = [(-22.95, 13.25, 0), (22.95, 13.25, 0), (22.95, 13.25, 0), (0, -26.5, 0),
               (0, -26.5, 0), (-22.95, 13.25, 0)]  # fmt: skip
    plat_in = [(-1, 11.5, 0), (1, 11.5, 0), (10.459, -4.884, 0), (9.459, -6.616, 0),
               (-9.459, -6.616, 0), (-10.459, -4.884, 0)]  # fmt: skip
    flip = np.array([1.0, -1.0, -1.0])  # z up -> z down (rotation about x by pi)
    return PlatformGeometry(
        base_joints_m=np.array(base_in) * flip * INCH,
        platform_joints_m=np.array(plat_in) * flip * INCH,
        neutral_height_m=20.0 * INCH,  # pose translation (0, 0, 20) in z up
        pilot_head_m=[0.0, 0.0, -0.5],
        min_length_m=20.0 * INCH,
        max_length_m=40.0 * INCH,
        max_velocity_mps=0.5,
        max_acceleration_mps2=5.0,
    )


def test_linuxcnc_vector_gives_the_published_leg_length():
    g = linuxcnc_geometry()
    # source pose: translation (0, 0, 20) in, z up, no rotation -> ours (0, 0, -20) in
    L = ik(g, np.array([0.0, 0.0, -20.0]) * INCH, [0.0, 0.0, 0.0])
    # Published: 29.7466 in. The joints are given to 0.001 in, which alone spreads the six
    # legs over 3.5e-4 in, so that is the tolerance.
    np.testing.assert_allclose(L / INCH, 29.7466, atol=4e-4)
    res = fk(g, L, [0.0, 0.0, -0.4, 0.05, -0.05, 0.05], raise_on_failure=True)
    np.testing.assert_allclose(res.pose, [0, 0, -20 * INCH, 0, 0, 0], atol=1e-12)


# -- invariants -------------------------------------------------------------------------------


@pytest.mark.parametrize("dz", [-0.15, -0.05, 0.0, 0.05, 0.15])
def test_pure_heave_gives_six_equal_legs(geom, dz):
    L = ik(geom, [0.0, 0.0, -geom.neutral_height_m + dz], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(L, L[0], rtol=1e-14)
    # and heave up (negative z) lengthens them
    L0 = geom.neutral_lengths_m[0]
    assert np.sign(L[0] - L0) == np.sign(-dz)


def test_ik_vectorised_equals_single(geom):
    q = random_poses(geom, 50, np.random.default_rng(1))
    L = ik(geom, q[:, :3], q[:, 3:])
    assert L.shape == (50, 6)
    for i in range(50):
        np.testing.assert_allclose(ik(geom, q[i, :3], q[i, 3:]), L[i], rtol=0, atol=1e-15)
    assert leg_vectors(geom, q[:, :3], q[:, 3:]).shape == (50, 6, 3)


def test_ik_against_scipy_rotation_and_explicit_composition(geom):
    """Two independent IKs: scipy's intrinsic 'ZYX' quaternions, and rotz @ roty @ rotx."""
    q = random_poses(geom, 300, np.random.default_rng(2), scale=2.0)
    L = ik(geom, q[:, :3], q[:, 3:])
    # scipy: intrinsic Z-Y'-X'' with angles (yaw, pitch, roll) is R = Rz Ry Rx
    rot = Rotation.from_euler("ZYX", q[:, [5, 4, 3]])
    P = np.array(geom.platform_joints_m)  # a writable copy for scipy
    for i in range(len(q)):
        top_a = rot[i].apply(P) + q[i, :3]
        R = rotz(q[i, 5]) @ roty(q[i, 4]) @ rotx(q[i, 3])
        for j in range(6):
            top_b = q[i, :3] + R @ geom.platform_joints_m[j]
            lb = math.dist(top_b, geom.base_joints_m[j])
            assert L[i, j] == pytest.approx(lb, rel=1e-14)
        np.testing.assert_allclose(
            np.linalg.norm(top_a - geom.base_joints_m, axis=1), L[i], rtol=1e-13
        )


def test_fast_kernel_equals_vectorised_ik_and_frames_rotation(geom):
    k = Kinematics(geom)
    q = random_poses(geom, 100, np.random.default_rng(3), scale=2.0)
    L = ik(geom, q[:, :3], q[:, 3:])
    for i in range(len(q)):
        np.testing.assert_allclose(k.lengths(*q[i].tolist()), L[i], rtol=1e-14)
        np.testing.assert_allclose(np.reshape(k.R, (3, 3)), euler_to_matrix(q[i, 3:]), atol=1e-15)
        top = np.reshape(k.top_B(), (6, 3))
        np.testing.assert_allclose(
            top - geom.base_joints_m, leg_vectors(geom, q[i, :3], q[i, 3:]), atol=1e-15
        )


def test_analytic_jacobian_matches_finite_differences(geom):
    rng = np.random.default_rng(4)
    for q in random_poses(geom, 20, rng, scale=2.0):
        J = pose_jacobian(geom, q)
        Jn = np.empty((6, 6))
        h = 1e-6
        for j in range(6):
            d = np.zeros(6)
            d[j] = h
            Jn[:, j] = ik(geom, (q + d)[:3], (q + d)[3:]) - ik(geom, (q - d)[:3], (q - d)[3:])
            Jn[:, j] /= 2 * h
        np.testing.assert_allclose(J, Jn, atol=1e-8)


def test_fk_of_ik_is_the_identity_over_the_workspace(geom):
    """Thousands of random poses: FK(IK(pose)) == pose to 1e-9, from a neutral start."""
    rng = np.random.default_rng(5)
    q = random_poses(geom, 2000, rng)
    L = ik(geom, q[:, :3], q[:, 3:])
    k = Kinematics(geom)
    worst = 0.0
    for i in range(len(q)):
        pose = geom.neutral_pose.copy()
        it, res, ok = k.solve(L[i].tolist(), pose, 1e-12, 30)
        assert ok and res <= 1e-12
        worst = max(worst, float(np.max(np.abs(pose - q[i]))))
    assert worst < 1e-9


def test_fk_warm_start_converges_in_one_or_two_iterations(geom):
    """A 120 Hz sequence of a brisk motion: from the last pose FK needs at most 2 updates."""
    t = np.arange(0, 2.0, 1 / 120)
    q = np.zeros((len(t), 6))
    q[:, 0] = 0.1 * np.sin(2 * np.pi * 1.0 * t)
    q[:, 2] = -geom.neutral_height_m + 0.05 * np.sin(2 * np.pi * 1.5 * t)
    q[:, 4] = 0.1 * np.sin(2 * np.pi * 0.8 * t)
    L = ik(geom, q[:, :3], q[:, 3:])
    pose = q[0].copy()
    for i in range(1, len(t)):
        r = fk(geom, L[i], pose, tol_m=1e-9)
        assert r.converged and r.iterations <= 2
        pose = r.pose
        np.testing.assert_allclose(pose, q[i], atol=1e-8)


def test_fk_failure_is_flagged_never_silent(geom):
    # lengths no pose can make: three legs at the minimum, three at twice the maximum
    L = np.array([1.0, 3.0, 1.0, 3.0, 1.0, 3.0])
    r = fk(geom, L, max_iterations=10)
    assert not r.converged
    assert r.residual > 1e-3
    with pytest.raises(FKError) as exc:
        fk(geom, L, max_iterations=10, raise_on_failure=True)
    assert exc.value.result.converged is False
    r = fk(geom, [math.nan] * 6)
    assert not r.converged and r.residual == math.inf


def test_condition_number(geom):
    c0 = jacobian_condition(geom, geom.neutral_pose)
    assert 1.0 <= c0 < 10.0
    k = Kinematics(geom)
    for q in random_poses(geom, 20, np.random.default_rng(6)):
        k.lengths(*q.tolist())
        Js = k.jacobian()
        assert k.condition() == pytest.approx(np.linalg.cond(Js), rel=1e-10)
        np.testing.assert_allclose(Js, pose_jacobian(geom, q) * [1, 1, 1, *[1 / k.rho] * 3])
    # approaching the yaw singularity of radial legs, the condition grows without bound
    conds = []
    for f in (0.3, 0.03, 0.001):
        base = geom.base_joints_m
        plat = base * 0.535
        ang = np.arctan2(plat[:, 1], plat[:, 0]) + f * np.array([1, -1, 1, -1, 1, -1])
        r = np.hypot(plat[:, 0], plat[:, 1])
        plat = np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros(6)], 1)
        g = PlatformGeometry(
            base_joints_m=base,
            platform_joints_m=plat,
            neutral_height_m=0.963,
            pilot_head_m=[0, 0, -1],
            min_length_m=0.9,
            max_length_m=1.3,
            max_velocity_mps=0.5,
            max_acceleration_mps2=5.0,
        )
        conds.append(jacobian_condition(g, g.neutral_pose))
    assert conds[0] < conds[1] < conds[2] and conds[2] > 500 * c0
