"""Single-DOF motion envelope from the leg stroke limits, and a published one to compare.

The excursion of a DOF is how far the platform can move from neutral along that DOF
alone (the other five held at neutral) before a leg reaches its minimum or maximum
length; each way separately, since a hexapod is not symmetric in every DOF.
Displacements are in {B} as everywhere (x forward, y right, z down: heave + is down).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from washout_sim.platform.kinematics import Kinematics, ik

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["DOFS", "MOOG_6DOF2000E", "envelope", "format_envelope", "rate_limits"]

#: DOF names, in pose-vector order: surge x, sway y, heave z (+ down), roll, pitch, yaw.
DOFS: tuple[str, ...] = ("surge", "sway", "heave", "roll", "pitch", "yaw")

_D = math.radians
#: Moog 6DOF2000E single-DOF excursions (REFERENCE.md, "A real platform envelope"), as
#: signed ``(negative, positive)`` limits in SI (m, rad). Surge is the only asymmetric one:
#: +0.259 m (forward) / -0.241 m.
MOOG_6DOF2000E: Mapping[str, tuple[float, float]] = MappingProxyType(
    {
        "surge": (-0.241, 0.259),
        "sway": (-0.259, 0.259),
        "heave": (-0.178, 0.178),
        "roll": (-_D(21.0), _D(21.0)),
        "pitch": (-_D(22.0), _D(22.0)),
        "yaw": (-_D(22.0), _D(22.0)),
    }
)


def _inside(k: Kinematics, q: np.ndarray, lo: float, hi: float) -> bool:
    L = k.lengths(*q.tolist())
    return lo <= min(L) and max(L) <= hi


def envelope(
    geom: PlatformGeometry, *, margin_m: float = 0.0, resolution: float = 1e-9
) -> dict[str, tuple[float, float]]:
    """Single-DOF excursion each way in each DOF, from the stroke limits.

    For each DOF and sign, a scan over the range (200 points, vectorised IK) finds the
    first pose with a leg outside ``[min_length_m + margin_m, max_length_m - margin_m]``;
    bisection then narrows the crossing to ``resolution`` (m or rad). A DOF that reaches
    the end of the scan range without a leg at its limit reports that end (translations
    ``max_length_m + |base joint| + |platform joint|``, which no leg can span; roll and yaw
    pi; pitch just short of pi/2, where the Z-Y-X angles are singular).

    Parameters
    ----------
    geom : PlatformGeometry
    margin_m : float
        Shrink the stroke by this much at both ends (``geom.guard_margin_m`` gives the
        envelope the safety guard allows).
    resolution : float
        Bisection tolerance.

    Returns
    -------
    dict
        DOF name (:data:`DOFS`) -> ``(negative, positive)`` signed limits, m or rad, with
        ``negative <= 0 <= positive``. Heave is along +z = down: its negative limit is the
        upward excursion.
    """
    lo, hi = geom.min_length_m + margin_m, geom.max_length_m - margin_m
    reach = geom.max_length_m + float(
        np.max(np.linalg.norm(geom.base_joints_m, axis=1))
        + np.max(np.linalg.norm(geom.platform_joints_m, axis=1))
    )
    spans = (reach, reach, reach, math.pi, math.pi / 2.0 - 1e-6, math.pi)
    q0 = geom.neutral_pose
    k = Kinematics(geom)
    if not _inside(k, q0, lo, hi):
        raise ValueError("the neutral pose is outside the stroke limits")
    n = 200
    out: dict[str, tuple[float, float]] = {}
    for d, name in enumerate(DOFS):
        limits = []
        for sign in (-1.0, 1.0):
            grid = np.linspace(0.0, spans[d], n + 1)
            q = np.tile(q0, (n + 1, 1))
            q[:, d] += sign * grid
            L = ik(geom, q[:, :3], q[:, 3:])
            bad = np.any((L < lo) | (L > hi), axis=1)
            if not bad.any():
                limits.append(sign * float(spans[d]))
                continue
            i = int(np.argmax(bad))
            a, b = float(grid[i - 1]), float(grid[i])  # inside at a, outside at b
            qq = q0.copy()
            while b - a > resolution:
                m = 0.5 * (a + b)
                qq[d] = q0[d] + sign * m
                if _inside(k, qq, lo, hi):
                    a = m
                else:
                    b = m
            limits.append(sign * a)
        out[name] = (limits[0], limits[1])
    return out


def _fmt(dof: str, v: float) -> str:
    return f"{v:+.3f} m" if dof in DOFS[:3] else f"{math.degrees(v):+.1f} deg"


def rate_limits(geom: PlatformGeometry) -> dict[str, tuple[float, float]]:
    """Single-DOF velocity and acceleration at neutral that the leg limits allow.

    At neutral the leg rates are ``J qdot`` (``J`` the pose Jacobian, :func:`pose_jacobian`;
    the Euler rates are the body rates there), and at rest the leg accelerations ``J
    qddot``: moving DOF ``d`` alone, the fastest leg moves ``max_i |J[i, d]|`` times the
    DOF's rate. So the DOF's largest velocity is ``max_velocity_mps / max_i |J[i, d]|`` and
    its largest acceleration (from rest) ``max_acceleration_mps2 / max_i |J[i, d]|``.

    Returns
    -------
    dict
        DOF name -> ``(velocity, acceleration)``, m/s and m/s^2 or rad/s and rad/s^2.
    """
    from washout_sim.platform.kinematics import pose_jacobian

    J = np.abs(pose_jacobian(geom, geom.neutral_pose)).max(axis=0)
    return {d: (geom.max_velocity_mps / J[i], geom.max_acceleration_mps2 / J[i])
            for i, d in enumerate(DOFS)}  # fmt: skip


def _rate(dof: str, v: float, per: str) -> str:
    return f"{v:.3f} m/{per}" if dof in DOFS[:3] else f"{math.degrees(v):.1f} deg/{per}"


def format_envelope(
    geom: PlatformGeometry,
    reference: Mapping[str, tuple[float, float]] | None = MOOG_6DOF2000E,
    *,
    reference_name: str = "Moog 6DOF2000E",
    margin_m: float = 0.0,
    rates: bool = False,
) -> str:
    """The envelope as a text table, beside a reference envelope with the ratios.

    Parameters
    ----------
    geom : PlatformGeometry
    reference : mapping, optional
        DOF -> ``(negative, positive)`` in SI, like :func:`envelope`'s result; default
        :data:`MOOG_6DOF2000E`; ``None`` prints the computed envelope alone.
    reference_name : str
        Column label of the reference.
    margin_m : float
        The stroke shrunk by this at both ends (``geom.guard_margin_m``: the guarded stroke,
        what the guard ever commands).
    rates : bool
        Add each DOF's velocity and acceleration at neutral (:func:`rate_limits`).

    Returns
    -------
    str
    """
    env = envelope(geom, margin_m=margin_m)
    lim = rate_limits(geom) if rates else None
    label = {"surge": "surge (x, + fwd)", "sway": "sway (y, + right)", "heave": "heave (z, + down)"}
    head = f"{'DOF':<18} {'negative':>11} {'positive':>11}"
    if lim is not None:
        head += f"   {'velocity':>13} {'acceleration':>14}"
    if reference is not None:
        head += f"   {reference_name + ' -':>16} {'+':>11}   {'ratio -':>7} {'+':>6}"
    lo, hi = geom.min_length_m + margin_m, geom.max_length_m - margin_m
    which = "the guarded stroke" if margin_m > 0 else "the stroke limits"
    lines = [
        f"platform {geom.name or '(unnamed)'}: single-DOF envelope from {which} "
        f"[{lo:.4g}, {hi:.4g}] m",
        head,
    ]
    for dof in DOFS:
        neg, pos = env[dof]
        row = f"{label.get(dof, dof):<18} {_fmt(dof, neg):>11} {_fmt(dof, pos):>11}"
        if lim is not None:
            row += f"   {_rate(dof, lim[dof][0], 's'):>13} {_rate(dof, lim[dof][1], 's^2'):>14}"
        if reference is not None and dof in reference:
            rn, rp = reference[dof]
            row += f"   {_fmt(dof, rn):>16} {_fmt(dof, rp):>11}   {neg / rn:>7.3f} {pos / rp:>6.3f}"
        lines.append(row)
    return "\n".join(lines)
