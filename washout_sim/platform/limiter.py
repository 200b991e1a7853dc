"""Smooth limiter in the platform frame: scale the whole commanded deviation, softly.

Limiting one actuator alone distorts the motion into false cues (REFERENCE.md,
"Actuators and protection"); this limiter instead scales the commanded deviation from
neutral -- position and attitude together -- by one factor ``s`` in ``[0, 1]``:

    p = p_neutral + s (p_cmd - p_neutral),   euler = s euler_cmd

so the direction of the motion is kept and no axis distorts another. How much: the
*stroke use* of a pose is ``u = max_i u_i`` over the legs, with ``u_i = (l_i - l0_i) /
(hi - l0_i)`` for a leg longer than neutral and ``(l0_i - l_i) / (l0_i - lo)`` for a
shorter one (``[lo, hi]`` the usable stroke, ``l0`` neutral): 0 at neutral, 1 at the usable
stroke end. Below the knee ``u_k`` (``limiter_knee``) the command passes untouched; above
it the limited pose is the one, along the scaled line, whose use is

    u_out = u_k + (1 - u_k) tanh((u - u_k) / (1 - u_k))

a soft knee: continuous with its first derivative at ``u_k``, approaching 1 (capped at
``1 - 1e-9``, which ``tanh`` would reach by rounding for commands far beyond the stroke).
``s`` solves
``u(s) = u_out`` by Newton's method on ``s`` (analytic derivative from the active leg),
safeguarded by bisection, to 1e-10 in ``u``. The factor is returned so the washout can
apply anti-windup (``Washout.apply_limit``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from washout_sim.platform.kinematics import Kinematics

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["SmoothLimiter", "soft_knee"]

# Solve tolerance on the stroke use: 1e-10 of the half stroke is ~1e-11 m of leg, the FK
# tolerance of the stage, so the limited pose is as smooth as the achieved one is exact.
_TOL_U = 1e-10
_U_MAX = 1.0 - 1e-9  # the limited pose stays strictly inside the usable stroke


def soft_knee(u: float, knee: float) -> float:
    """Stroke use after the soft knee (see the module docstring); ``u >= 0``."""
    if u <= knee:
        return u
    return knee + (1.0 - knee) * math.tanh((u - knee) / (1.0 - knee))


class SmoothLimiter:
    """The platform-frame smooth limiter (see the module docstring).

    Parameters
    ----------
    geom : PlatformGeometry
    kin : Kinematics, optional
        Workspace to use (shared with the stage); a new one by default.

    Attributes (after :meth:`limit`)
    ----------
    scale : float
        The common factor ``s``.
    pose : list of float, 6
        Limited pose ``(x, y, z, roll, pitch, yaw)``.
    lengths : list of float, 6
        Its leg lengths.
    use_command, use : float
        Stroke use of the command and of the limited pose.
    """

    def __init__(self, geom: PlatformGeometry, kin: Kinematics | None = None) -> None:
        self.k = kin if kin is not None else Kinematics(geom)
        lo, hi = geom.usable_stroke_m
        L0 = geom.neutral_lengths_m.tolist()
        self.L0 = L0
        self.inv_up = [1.0 / (hi - x) for x in L0]
        self.inv_dn = [1.0 / (x - lo) for x in L0]
        self.knee = geom.limiter_knee
        self.z0 = -geom.neutral_height_m
        self.scale = 1.0
        self._scale_prev = 1.0
        self.pose = geom.neutral_pose.tolist()
        self.lengths = list(L0)
        self.use_command = 0.0
        self.use = 0.0
        self._dev = [0.0] * 6

    def _use(self, s: float) -> tuple[float, int]:
        d = self._dev
        L = self.k.lengths(s * d[0], s * d[1], self.z0 + s * d[2], s * d[3], s * d[4], s * d[5])
        u, imax = -1.0, 0
        L0, iu, idn = self.L0, self.inv_up, self.inv_dn
        for i in range(6):
            x = L[i] - L0[i]
            ui = x * iu[i] if x >= 0.0 else -x * idn[i]
            if not ui <= u:  # NaN wins: it must not hide
                u, imax = ui, i
        return u, imax

    def _dudS(self, s: float, i: int) -> float:
        """d(use of leg i)/ds along the scaled line, at the pose of the last ``_use``."""
        k, d = self.k, self._dev
        rx, ry, rz, lx, ly, lz = k.legs[i]
        inv = 1.0 / k.L[i]
        ux, uy, uz = lx * inv, ly * inv, lz * inv
        theta, psi = s * d[4], s * d[5]
        ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
        # omega_B = E(euler) euler_dot with euler_dot = d(euler)/ds = d[3:6]
        wx = cp * ct * d[3] - sp * d[4]
        wy = sp * ct * d[3] + cp * d[4]
        wz = -st * d[3] + d[5]
        vx = d[0] + wy * rz - wz * ry  # dp/ds + omega x r
        vy = d[1] + wz * rx - wx * rz
        vz = d[2] + wx * ry - wy * rx
        dl = ux * vx + uy * vy + uz * vz
        side = self.inv_up[i] if k.L[i] >= self.L0[i] else -self.inv_dn[i]
        return dl * side

    def limit(self, x: float, y: float, z: float, phi: float, theta: float, psi: float) -> float:
        """Limit one commanded pose (finite values; the stage checks that first).

        Parameters
        ----------
        x, y, z : float
            Commanded ``p_BP_B``, m.
        phi, theta, psi : float
            Commanded roll, pitch, yaw, rad.

        Returns
        -------
        float
            The scale ``s`` (also :attr:`scale`); :attr:`pose` and :attr:`lengths` hold the
            limited pose and its legs.
        """
        d = self._dev
        d[0], d[1], d[2], d[3], d[4], d[5] = x, y, z - self.z0, phi, theta, psi
        u0, i = self._use(1.0)
        self.use_command = u0
        s = 1.0
        if not u0 <= self.knee:
            target = min(soft_knee(u0, self.knee), _U_MAX)
            s = self._solve(u0, target)
        self._scale_prev = self.scale
        self.scale = s
        p = self.pose
        p[0], p[1], p[2] = s * d[0], s * d[1], self.z0 + s * d[2]
        p[3], p[4], p[5] = s * d[3], s * d[4], s * d[5]
        self.lengths[:] = self.k.L
        return s

    def _solve(self, u0: float, target: float) -> float:
        a, b = 0.0, 1.0  # u(a) < target < u(b)
        # while limiting, extrapolate the last two steps' scales (the command moves little
        # per step); else start from the linear estimate
        s1, s2 = self.scale, self._scale_prev
        if 0.0 < s1 < 1.0 and 0.0 < s2 < 1.0:
            s = min(max(2.0 * s1 - s2, 1e-12), 1.0 - 1e-12)
        else:
            s = target / u0 if u0 < math.inf else 0.5
        g = math.inf
        for _ in range(60):
            u, i = self._use(s)
            g = u - target
            if abs(g) <= _TOL_U:
                break
            if g < 0.0:
                a = s
            else:
                b = s
            if b - a <= 1e-15:
                break
            slope = self._dudS(s, i)
            s_new = s - g / slope if slope > 0.0 else -1.0
            s = s_new if a < s_new < b else 0.5 * (a + b)
        if not abs(g) <= _TOL_U:  # not converged (or not evaluated at s): the safe side
            s = a
            self._use(s)
        return s
