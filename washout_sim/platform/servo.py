"""Actuator servo model: what each leg really does with its commanded length.

Per leg, a second-order position loop with saturations and an optional transport delay:

    a = sat_A(omega^2 (u - l) - 2 zeta omega v),   dv/dt = a,  |v| <= V,   dl/dt = v

with ``u`` the commanded length ``D`` loop steps ago (ring buffer; ``D = round(servo_delay_s
/ dt)``), held over the step (zero-order hold, as a host set-point is), ``omega`` and
``zeta`` from the geometry (defaults and their source there), ``A`` and ``V`` the leg
limits.

Discretisation, per substep ``h = dt / N`` (``N`` the smallest with ``omega h <= 0.25``,
1 at 120 Hz with the default servo): while neither saturation acts, the exact
zero-order-hold solution (the matrix exponential of the linear loop, computed once), so
the linear servo has no discretisation error at all; when the exact step would need more
than ``A`` of mean acceleration or end above ``V``, constant-acceleration kinematics with
the demanded acceleration clipped to ``A`` and the velocity to ``V``. Why not the exact form
alone: with saturations the model is nonlinear and the exact form holds only while neither
acts; why not a plain integrator (Euler, RK): their error in the linear regime, where the
servo spends nearly all its time, would be of order ``omega h`` (1 % at 3 substeps for
semi-implicit Euler), the exact step has none. ``tests/test_platform_servo`` checks both
regimes against a tight ODE solution.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import expm

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["ServoModel"]


class ServoModel:
    """Six leg servos (see the module docstring).

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.

    Attributes
    ----------
    length, velocity, acceleration : numpy.ndarray, shape ``(6,)``
        State after the last :meth:`step` (m, m/s, m/s^2); reused buffers.
    pos, vel, acc : list of float, 6
        The same state after :meth:`advance` (the fast path, no arrays).
    delay_steps : int
        Transport delay in loop steps.
    substeps : int
    """

    def __init__(self, geom: PlatformGeometry, dt: float) -> None:
        if not dt > 0.0:
            raise ValueError("dt must be > 0")
        self.dt = float(dt)
        w, z = geom.servo_omega_rad_s, geom.servo_zeta
        self.substeps = max(1, math.ceil(w * self.dt / 0.25 - 1e-12))
        self.h = self.dt / self.substeps
        self._k = w * w
        self._c = 2.0 * z * w
        # exact substep of the error dynamics (e = l - u, v): d/dt (e, v) = A (e, v)
        Phi = expm(np.array([[0.0, 1.0], [-self._k, -self._c]]) * self.h)
        self._phi = tuple(float(x) for x in Phi.ravel())
        self.a_max = geom.max_acceleration_mps2
        self.v_max = geom.max_velocity_mps
        self.delay_steps = int(round(geom.servo_delay_s / self.dt))
        self.length = np.zeros(6)
        self.velocity = np.zeros(6)
        self.acceleration = np.zeros(6)
        self.pos = [0.0] * 6
        self.vel = [0.0] * 6
        self.acc = [0.0] * 6
        self._buf = [[0.0] * 6 for _ in range(self.delay_steps + 1)]
        self._head = 0
        self.reset(geom.neutral_lengths_m.tolist())

    def reset(self, lengths) -> None:
        """At rest at ``lengths`` (6 floats); the delay line is filled with them."""
        self.pos[:] = [float(x) for x in lengths]
        self.vel[:] = [0.0] * 6
        self.acc[:] = [0.0] * 6
        for row in self._buf:
            row[:] = self.pos
        self._head = 0
        self._publish()

    def _publish(self) -> None:
        self.length[:] = self.pos
        self.velocity[:] = self.vel
        self.acceleration[:] = self.acc

    def advance(self, l_cmd) -> None:
        """One loop step on Python floats (the loop's fast path; no array is touched).

        Parameters
        ----------
        l_cmd : sequence of float, 6
            Commanded lengths this step, m.
        """
        buf = self._buf
        buf[self._head][:] = l_cmd
        self._head = (self._head + 1) % len(buf)
        u = buf[self._head]  # the oldest entry: D steps ago (this step's if D = 0)
        k, c, h, A, V = self._k, self._c, self.h, self.a_max, self.v_max
        p11, p12, p21, p22 = self._phi
        dv_max = A * h
        inv_dt = 1.0 / self.dt
        ls, vs, acc = self.pos, self.vel, self.acc
        n = self.substeps
        for i in range(6):
            ui, li, vi = u[i], ls[i], vs[i]
            v0 = vi
            for _ in range(n):
                e = li - ui
                v = p21 * e + p22 * vi
                if -V <= v <= V and -dv_max <= v - vi <= dv_max:  # linear: exact
                    li = ui + p11 * e + p12 * vi
                else:  # saturated: constant clipped acceleration over the substep
                    a = -k * e - c * vi
                    a = A if a > A else (-A if a < -A else a)
                    v = vi + a * h
                    v = V if v > V else (-V if v < -V else v)
                    li += 0.5 * (vi + v) * h
                vi = v
            ls[i], vs[i], acc[i] = li, vi, (vi - v0) * inv_dt

    def step(self, l_cmd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One loop step.

        Parameters
        ----------
        l_cmd : array_like, shape ``(6,)``
            Commanded lengths, m.

        Returns
        -------
        length, velocity, acceleration : numpy.ndarray, shape ``(6,)``
            The state at the end of the step (the reused :attr:`length` ... buffers); the
            acceleration is the mean over the step, ``(v_k - v_{k-1}) / dt``.
        """
        self.advance(l_cmd if isinstance(l_cmd, list) else np.asarray(l_cmd, float).tolist())
        self._publish()
        return self.length, self.velocity, self.acceleration
