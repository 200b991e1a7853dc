"""What the pilot in the cab feels, from the achieved platform pose history.

Specific force at the pilot's head in the cab frame {P}, and the cab's angular velocity
in {P} (body rates), by central differences of the last three achieved poses:

    head_B = p_BP_B + R_BP r_head_P
    a_B    = (head_B[k] - 2 head_B[k-1] + head_B[k-2]) / dt^2
    f_P    = R_BP[k-1]^T (a_B - g_B),   g_B = (0, 0, +G)
    w_P    = seed eq. 3 at euler[k-1], euler_dot = (euler[k] - euler[k-2]) / (2 dt)

Both are second-order accurate estimates at the *previous* step ``t[k-1]``: the cues lag
the achieved pose by one loop step (8.3 ms at 120 Hz), the price of not differentiating
one-sidedly. At rest at neutral ``f_P = (0, 0, -G)`` and ``w_P = 0``; pitched up by
``theta`` at rest, ``f_x = +G sin(theta)``. Euler differences are wrapped to ``(-pi, pi]``.
The fast path uses Python floats; eq. 3 is the same as
:func:`washout_sim.frames.euler_rates_to_body_rates` (tested against it).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from washout_sim.frames import G

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["CabCues"]

_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    return a - _TWO_PI * math.floor((a + math.pi) / _TWO_PI)


class CabCues:
    """Cab specific force and angular velocity from the achieved pose history.

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.

    Attributes
    ----------
    f_P : list of float, 3
        Specific force at the pilot's head in {P}, m/s^2 (after :meth:`update`).
    w_P : list of float, 3
        Angular velocity of the cab in {P}, rad/s.
    """

    def __init__(self, geom: PlatformGeometry, dt: float) -> None:
        self.dt = float(dt)
        self.r_head = tuple(float(v) for v in geom.pilot_head_m)
        self.f_P = [0.0, 0.0, -G]
        self.w_P = [0.0, 0.0, 0.0]
        self._head = [[0.0] * 3 for _ in range(3)]  # k-2, k-1, k
        self._euler = [[0.0] * 3 for _ in range(3)]
        self._R = [[0.0] * 9 for _ in range(3)]
        self.reset(geom.neutral_pose.tolist())

    def _head_of(self, pose, R) -> list[float]:
        hx, hy, hz = self.r_head
        return [
            pose[0] + R[0] * hx + R[1] * hy + R[2] * hz,
            pose[1] + R[3] * hx + R[4] * hy + R[5] * hz,
            pose[2] + R[6] * hx + R[7] * hy + R[8] * hz,
        ]

    def reset(self, pose) -> None:
        """At rest at ``pose`` (6 floats) for all history."""
        phi, theta, psi = pose[3], pose[4], pose[5]
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        R = [
            cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
            sp * ct, cp * cf + sp * st * sf, sp * st * cf - cp * sf,
            -st, ct * sf, ct * cf,
        ]  # fmt: skip
        head = self._head_of(pose, R)
        for j in range(3):
            self._head[j][:] = head
            self._euler[j][:] = pose[3:6]
            self._R[j][:] = R
        self._compute()

    def update(self, pose, R) -> None:
        """Add the achieved pose of this step and recompute the cues.

        Parameters
        ----------
        pose : sequence of float, 6
            ``(x, y, z, roll, pitch, yaw)`` achieved.
        R : sequence of float, 9
            Its ``R_BP``, row by row.
        """
        h, e, r = self._head, self._euler, self._R
        h[0], h[1], h[2] = h[1], h[2], h[0]  # rotate the history; reuse the oldest lists
        e[0], e[1], e[2] = e[1], e[2], e[0]
        r[0], r[1], r[2] = r[1], r[2], r[0]
        h[2][:] = self._head_of(pose, R)
        e[2][:] = pose[3:6]
        r[2][:] = R
        self._compute()

    def _compute(self) -> None:
        h0, h1, h2 = self._head
        inv2 = 1.0 / (self.dt * self.dt)
        ax = (h2[0] - 2.0 * h1[0] + h0[0]) * inv2
        ay = (h2[1] - 2.0 * h1[1] + h0[1]) * inv2
        az = (h2[2] - 2.0 * h1[2] + h0[2]) * inv2 - G  # a_B - g_B
        R = self._R[1]
        f = self.f_P
        f[0] = R[0] * ax + R[3] * ay + R[6] * az  # R^T (a - g)
        f[1] = R[1] * ax + R[4] * ay + R[7] * az
        f[2] = R[2] * ax + R[5] * ay + R[8] * az
        e0, e1, e2 = self._euler
        k = 0.5 / self.dt
        dphi = _wrap(e2[0] - e0[0]) * k
        dth = _wrap(e2[1] - e0[1]) * k
        dpsi = _wrap(e2[2] - e0[2]) * k
        phi, theta = e1[0], e1[1]
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        w = self.w_P  # seed eq. 3
        w[0] = dphi - st * dpsi
        w[1] = cf * dth + sf * ct * dpsi
        w[2] = -sf * dth + cf * ct * dpsi
