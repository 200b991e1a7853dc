"""The actuators' own limits for the coupled MPC: leg lengths, velocities, accelerations.

The coupled MPC (:mod:`washout_sim.cueing.mpc.coupled`) bounds the six legs, not six boxes
of pose. A leg's length ``l_i(q)`` of the pose ``q = (x, y, z, roll, pitch, yaw)`` is
linearised about a predicted pose ``qb`` (the previous plan shifted)::

    l(q)      ~ l(qb) + J(qb) (q - qb)
    l_dot(q)  = J(q) q_dot                   ~ J(qb) q_dot
    l_ddot(q) = J(q) q_ddot + q_dot' H(q) q_dot ~ J(qb) q_ddot

with ``J = dl/dq`` (:func:`batch_jacobian`, the analytic Jacobian of
:mod:`washout_sim.platform.kinematics`) and ``H_i`` the Hessian of leg ``i``.

How far the linearisation may err (:func:`linearisation_bound`). The plan may leave its
linearisation point by at most ``delta`` per pose component (a trust region, rows of the
QP), so by Taylor with the remainder, per leg, ``|l(q) - l(qb) - J(qb)(q - qb)| <=
1/2 sum_ab Hbar_ab delta_a delta_b`` where ``Hbar_ab`` bounds ``|H_i,ab|`` over the legs
and the workspace. Likewise the velocity's error ``|(J(q) - J(qb)) q_dot| <= sum_ab
Hbar_ab delta_a qd_b`` and the acceleration's ``sum_ab Hbar_ab (qd_a qd_b + delta_a
qdd_b)``, with ``qd``, ``qdd`` the largest pose rates and accelerations of the plan (its
per-DOF boxes, rows of the QP as well). ``Hbar`` is the largest ``|H_i,ab|`` found over a
seeded sample of poses inside the usable stroke (by central differences of the inverse
kinematics), times 1.25 for what the sample misses. The coupled MPC tightens each leg's
*length* limits by the length margin (3.4 mm on the default platform with a trust region
of 2 cm and 1.2 deg), so a planned pose on the constraint grid keeps every real leg within
its limit (``tests/test_mpc6.py`` checks it with the leg rows active). The velocity and
acceleration bounds, taken with every DOF at its single-DOF rate and acceleration at once
(far beyond what the legs allow together), would eat most of those limits: they are
stated (:class:`LinearisationBound`) but not subtracted; the guard behind the MPC holds
the legs' velocity and acceleration exactly. The limiter and the guard stay as they are:
safety never rests on this bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from washout_sim.cueing.mpc.model import guard_command_limits
from washout_sim.maths.frames import euler_to_matrix
from washout_sim.platform.geometry import PlatformGeometry
from washout_sim.platform.kinematics import ik

__all__ = ["LegLimits", "LinearisationBound", "batch_jacobian", "leg_limits", "linearisation_bound"]


@dataclass(frozen=True)
class LegLimits:
    """The planned legs' limits (m, m/s, m/s^2), before the linearisation margin.

    Attributes
    ----------
    lo, hi : numpy.ndarray, shape ``(6,)``
        Lengths: ``1 - margin`` of each side of the usable stroke from neutral (the smooth
        limiter's stroke use, :mod:`washout_sim.cueing.mpc.model`).
    rate, accel : float
        ``1 - margin`` times the guard's command limits.
    """

    lo: np.ndarray
    hi: np.ndarray
    rate: float
    accel: float


def leg_limits(geom: PlatformGeometry, dt: float, margin: float) -> LegLimits:
    """The legs' limits kept free by ``margin`` (fraction, ``[0, 1)``) at the loop step ``dt``."""
    use = 1.0 - float(margin)
    lo, hi = geom.usable_stroke_m
    L0 = geom.neutral_lengths_m
    v_cmd, a_cmd = guard_command_limits(geom, dt)
    return LegLimits(L0 - use * (L0 - lo), L0 + use * (hi - L0), use * v_cmd, use * a_cmd)


def batch_jacobian(geom: PlatformGeometry, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leg lengths and ``dl/dpose`` at each of ``poses``, shape ``(n, 6)``.

    Returns
    -------
    L : numpy.ndarray, shape ``(n, 6)``
    J : numpy.ndarray, shape ``(n, 6, 6)``
        Row ``i``: ``(u_i, (r_i x u_i)' E)``, as
        :func:`~washout_sim.platform.kinematics.pose_jacobian`.
    """
    q = np.asarray(poses, dtype=float)
    R = euler_to_matrix(q[:, 3:])
    r = np.einsum("nij,kj->nki", R, geom.platform_joints_m)
    legs = r + q[:, None, :3] - geom.base_joints_m
    L = np.sqrt(np.einsum("nki,nki->nk", legs, legs))
    u = legs / L[:, :, None]
    c = np.empty_like(u)  # r x u (np.cross is slower at this size)
    c[..., 0] = r[..., 1] * u[..., 2] - r[..., 2] * u[..., 1]
    c[..., 1] = r[..., 2] * u[..., 0] - r[..., 0] * u[..., 2]
    c[..., 2] = r[..., 0] * u[..., 1] - r[..., 1] * u[..., 0]
    th, ps = q[:, 4], q[:, 5]
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    E = np.zeros((q.shape[0], 3, 3))
    E[:, 0, 0], E[:, 1, 0], E[:, 2, 0] = cp * ct, sp * ct, -st
    E[:, 0, 1], E[:, 1, 1] = -sp, cp
    E[:, 2, 2] = 1.0
    J = np.empty((q.shape[0], 6, 6))
    J[:, :, :3] = u
    J[:, :, 3:] = np.matmul(c, E)
    return L, J


@dataclass(frozen=True)
class LinearisationBound:
    """How far the linearised legs may err, and the margins that cover it.

    Attributes
    ----------
    hessian : numpy.ndarray, shape ``(6, 6)``
        ``Hbar``: bound on ``|d^2 l_i / dq_a dq_b|`` (module docstring).
    delta : numpy.ndarray, shape ``(6,)``
        The trust region (m, rad).
    qd, qdd : numpy.ndarray, shape ``(6,)``
        Largest pose rates and accelerations of the plan.
    length, rate, accel : float
        The margins, m, m/s, m/s^2.
    """

    hessian: np.ndarray
    delta: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    length: float
    rate: float
    accel: float


def linearisation_bound(
    geom: PlatformGeometry,
    box: np.ndarray,
    delta: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    n: int = 512,
) -> LinearisationBound:
    """The margins of the module docstring.

    Parameters
    ----------
    geom : PlatformGeometry
    box : numpy.ndarray, shape ``(6, 2)``
        The pose deviations sampled (lo, hi per DOF); only the poses whose legs are within
        the usable stroke are kept (the workspace).
    delta : numpy.ndarray, shape ``(6,)``
        The trust region, m and rad.
    qd, qdd : numpy.ndarray, shape ``(6,)``
        The largest pose rates and accelerations the plan may have (its boxes).

    Deterministic: the sample of poses is seeded.
    """
    rng = np.random.default_rng(31)
    box = np.asarray(box, dtype=float)
    q0 = geom.neutral_pose
    poses = q0 + box[:, 0] + rng.random((n, 6)) * (box[:, 1] - box[:, 0])
    lo, hi = geom.usable_stroke_m
    L = ik(geom, poses[:, :3], poses[:, 3:])
    poses = np.vstack([q0, poses[((L >= lo) & (L <= hi)).all(axis=1)]])
    h = 1e-4
    Hbar = np.zeros((6, 6))
    for a in range(6):
        for b in range(a, 6):
            ea, eb = np.zeros(6), np.zeros(6)
            ea[a], eb[b] = h, h

            def f(d: np.ndarray) -> np.ndarray:
                p = poses + d
                return ik(geom, p[:, :3], p[:, 3:])

            d2 = (f(ea + eb) - f(ea - eb) - f(eb - ea) + f(-ea - eb)) / (4.0 * h * h)
            Hbar[a, b] = Hbar[b, a] = 1.25 * float(np.abs(d2).max())
    d = np.asarray(delta, dtype=float)
    qd, qdd = np.abs(np.asarray(qd, dtype=float)), np.abs(np.asarray(qdd, dtype=float))
    return LinearisationBound(
        hessian=Hbar,
        delta=d,
        qd=qd,
        qdd=qdd,
        length=0.5 * float(d @ Hbar @ d),
        rate=float(d @ Hbar @ qd),
        accel=float(qd @ Hbar @ qd + d @ Hbar @ qdd),
    )
