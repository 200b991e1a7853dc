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

Compiled kernel (see :mod:`washout_sim._jit`): :func:`servo_advance` ``(par, st, l_cmd)``,
with ``ServoModel.kernel_args == (par, st)``.

``par`` (13): ``[0] k = omega^2``, ``[1] c = 2 zeta omega``, ``[2] h`` (s), ``[3] A``,
``[4] V``, ``[5:9] Phi`` (the exact substep, row by row), ``[9] A h``, ``[10] 1 / dt``,
``[11] N`` substeps, ``[12] D + 1`` rows of the delay line.

``st`` (19 + 6 (D + 1)): ``[0:6] length`` (m), ``[6:12] velocity`` (m/s), ``[12:18]
acceleration`` (m/s^2), ``[18] head`` (the delay line's next row), ``[19:]`` the delay
line, ``D + 1`` rows of 6 commanded lengths.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import expm

from washout_sim._jit import njit

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["ServoModel", "servo_advance"]

# offsets into par and st (module docstring)
_K, _CD, _H, _A, _V, _PHI, _DV_MAX, _INV_DT, _N_SUB, _N_BUF = 0, 1, 2, 3, 4, 5, 9, 10, 11, 12
_POS, _VEL, _ACC, _HEAD, _BUF = 0, 6, 12, 18, 19


@njit
def servo_advance(par, st, l_cmd):
    """One loop step of the six servos (the kernel of :meth:`ServoModel.advance`).

    Parameters
    ----------
    par : numpy.ndarray, shape ``(13,)``
        Constants (module docstring).
    st : numpy.ndarray, shape ``(19 + 6 (D + 1),)``
        State, updated: ``st[0:18]`` becomes the length, velocity and mean acceleration
        at the end of the step.
    l_cmd : numpy.ndarray, shape ``(6,)``
        Commanded lengths this step, m.
    """
    n_buf = int(par[_N_BUF])
    head = int(st[_HEAD])
    row = _BUF + 6 * head
    for i in range(6):
        st[row + i] = l_cmd[i]
    head = (head + 1) % n_buf
    st[_HEAD] = head
    row = _BUF + 6 * head  # the oldest entry: D steps ago (this step's if D = 0)
    k, c, h, A, V = par[_K], par[_CD], par[_H], par[_A], par[_V]
    p11, p12, p21, p22 = par[_PHI], par[_PHI + 1], par[_PHI + 2], par[_PHI + 3]
    dv_max = par[_DV_MAX]
    inv_dt = par[_INV_DT]
    n = int(par[_N_SUB])
    for i in range(6):
        ui, li, vi = st[row + i], st[_POS + i], st[_VEL + i]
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
        st[_POS + i], st[_VEL + i], st[_ACC + i] = li, vi, (vi - v0) * inv_dt


class ServoModel:
    """Six leg servos (see the module docstring).

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.

    Attributes
    ----------
    pos, vel, acc : numpy.ndarray, shape ``(6,)``
        State after the last :meth:`advance` or :meth:`step` (m, m/s, m/s^2); views of
        :attr:`st`.
    length, velocity, acceleration : numpy.ndarray, shape ``(6,)``
        The same arrays as ``pos``, ``vel``, ``acc`` (what :meth:`step` returns).
    delay_steps : int
        Transport delay in loop steps.
    substeps : int
    par, st : numpy.ndarray
        Constants and state of :func:`servo_advance` (module docstring).
    kernel_args : tuple
        ``(par, st)``, the leading arguments of :func:`servo_advance`.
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
        n_buf = self.delay_steps + 1
        self.par = np.array(
            [
                self._k, self._c, self.h, self.a_max, self.v_max, *self._phi,
                self.a_max * self.h, 1.0 / self.dt, self.substeps, n_buf,
            ]
        )  # fmt: skip
        self.st = np.zeros(_BUF + 6 * n_buf)
        self.kernel_args = (self.par, self.st)
        self.pos = self.length = self.st[_POS : _POS + 6]
        self.vel = self.velocity = self.st[_VEL : _VEL + 6]
        self.acc = self.acceleration = self.st[_ACC : _ACC + 6]
        self._buf = self.st[_BUF:].reshape(n_buf, 6)
        self._cmd = np.zeros(6)
        self.reset(geom.neutral_lengths_m.tolist())

    def reset(self, lengths) -> None:
        """At rest at ``lengths`` (6 floats); the delay line is filled with them."""
        self.pos[:] = [float(x) for x in lengths]
        self.vel[:] = 0.0
        self.acc[:] = 0.0
        self._buf[:] = self.pos
        self.st[_HEAD] = 0.0

    def advance(self, l_cmd) -> None:
        """One loop step (the state is left in :attr:`pos`, :attr:`vel`, :attr:`acc`).

        Parameters
        ----------
        l_cmd : array_like, shape ``(6,)``
            Commanded lengths this step, m.
        """
        if type(l_cmd) is not np.ndarray or l_cmd.dtype != np.float64:
            self._cmd[:] = l_cmd
            l_cmd = self._cmd
        servo_advance(self.par, self.st, l_cmd)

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
        self.advance(l_cmd)
        return self.length, self.velocity, self.acceleration
