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
Eq. 3 is the same as :func:`washout_sim.maths.frames.euler_rates_to_body_rates` (tested
against it).

Compiled kernels (see :mod:`washout_sim.infra.jit`): :func:`cues_advance` ``(cues, pose, R)``
and :func:`cues_reset` ``(cues, pose)``, on the cab cues' record (:attr:`CabCues.record`,
laid out as :data:`CUES`: :data:`CUES_PAR` and :data:`CUES_ST`), read by name;
:func:`cues_run` ``(memory, pose, R, out)`` steps it over rows of poses (``omct``'s ideal
cab).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import KernelArrays, Layout
from washout_sim.maths.frames import G

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["CUES", "CUES_PAR", "CUES_ST", "CabCues", "cues_advance", "cues_reset", "cues_run"]

_TWO_PI = 2.0 * math.pi

#: The cab cues' constants: the pilot's head in {P} (m), ``1 / dt^2``, ``0.5 / dt`` and
#: ``dt`` (s).
CUES_PAR = Layout(
    "cab cue constants",
    [("r_head_P", 3), ("inv_dt2", ()), ("half_inv_dt", ()), ("dt", ())],
)
#: The cab cues' state: per step ``k-2, k-1, k`` the head position in {B} (m), the Euler
#: angles (rad) and ``R_BP`` (row by row); then the cues, ``f_P`` (m/s^2) and ``w_P``
#: (rad/s).
CUES_ST = Layout(
    "cab cue state",
    [("head_B", (3, 3)), ("euler", (3, 3)), ("R_BP", (3, 9)), ("f_P", 3), ("w_P", 3)],
)

#: One :class:`CabCues`' buffer: its constants and its state.
CUES = Layout("cab cues", [("par", CUES_PAR), ("st", CUES_ST)])

_CUES = CUES.record_dtype  # what the kernels view


@njit
def _wrap(a):
    # np.floor keeps the float: the same value as Python's int-valued math.floor for any
    # finite a (for a non-finite one math.floor would raise; here the result is NaN)
    return a - _TWO_PI * np.floor((a + math.pi) / _TWO_PI)


@njit
def _set_newest(p, s, pose, R):
    """Write the pose (6,), its R (9,) and its head position into the slot of step k."""
    hx, hy, hz = p.r_head_P[0], p.r_head_P[1], p.r_head_P[2]
    head = s.head_B[2]
    head[0] = pose[0] + R[0] * hx + R[1] * hy + R[2] * hz
    head[1] = pose[1] + R[3] * hx + R[4] * hy + R[5] * hz
    head[2] = pose[2] + R[6] * hx + R[7] * hy + R[8] * hz
    for i in range(3):
        s.euler[2, i] = pose[3 + i]
    for i in range(9):
        s.R_BP[2, i] = R[i]


@njit
def _compute(p, s):
    h0, h1, h2 = s.head_B[0], s.head_B[1], s.head_B[2]  # steps k-2, k-1, k
    inv2 = p.inv_dt2
    ax = (h2[0] - 2.0 * h1[0] + h0[0]) * inv2
    ay = (h2[1] - 2.0 * h1[1] + h0[1]) * inv2
    az = (h2[2] - 2.0 * h1[2] + h0[2]) * inv2 - G  # a_B - g_B
    r, f = s.R_BP[1], s.f_P  # R of step k-1
    f[0] = r[0] * ax + r[3] * ay + r[6] * az  # R^T (a - g)
    f[1] = r[1] * ax + r[4] * ay + r[7] * az
    f[2] = r[2] * ax + r[5] * ay + r[8] * az
    e0, e1, e2 = s.euler[0], s.euler[1], s.euler[2]
    k = p.half_inv_dt
    dphi = _wrap(e2[0] - e0[0]) * k
    dth = _wrap(e2[1] - e0[1]) * k
    dpsi = _wrap(e2[2] - e0[2]) * k
    phi, theta = e1[0], e1[1]
    sf, cf = math.sin(phi), math.cos(phi)
    s_t, ct = math.sin(theta), math.cos(theta)
    # seed eq. 3
    w = s.w_P
    w[0] = dphi - s_t * dpsi
    w[1] = cf * dth + sf * ct * dpsi
    w[2] = -sf * dth + cf * ct * dpsi


@njit
def cues_reset(cues, pose):
    """At rest at ``pose`` (6,) for all history (the kernel of :meth:`CabCues.reset`), on
    the cab cues' record (:data:`CUES`)."""
    p, s = cues.par, cues.st
    phi, theta, psi = pose[3], pose[4], pose[5]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, s_t = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    r = s.R_BP[2]  # R_BP = Rz Ry Rx, into the slot of step k
    r[0], r[1], r[2] = cp * ct, cp * s_t * sf - sp * cf, cp * s_t * cf + sp * sf
    r[3], r[4], r[5] = sp * ct, cp * cf + sp * s_t * sf, sp * s_t * cf - cp * sf
    r[6], r[7], r[8] = -s_t, ct * sf, ct * cf
    _set_newest(p, s, pose, r)
    for j in range(2):
        for i in range(3):
            s.head_B[j, i] = s.head_B[2, i]
            s.euler[j, i] = s.euler[2, i]
        for i in range(9):
            s.R_BP[j, i] = s.R_BP[2, i]
    _compute(p, s)


@njit
def cues_run(memory, pose, R, out):
    """:func:`cues_advance` over the rows of ``pose`` (n, 6) and ``R`` (n, 9), from the
    state in ``memory`` (:attr:`CabCues.memory`, laid out as :data:`CUES`); row ``k`` of
    ``out`` (n, 6) gets that step's ``f_P`` and ``w_P``."""
    cues = memory.view(_CUES)[0]
    f, w = cues.st.f_P, cues.st.w_P
    for k in range(pose.shape[0]):
        cues_advance(cues, pose[k], R[k])
        for i in range(3):
            out[k, i] = f[i]
            out[k, 3 + i] = w[i]


@njit
def cues_advance(cues, pose, R):
    """Add the achieved pose of this step and recompute the cues (:meth:`CabCues.update`).

    Parameters
    ----------
    cues : numpy.record
        The cab cues' record (:data:`CUES`): its constants ``par``, and its state ``st``,
        updated: its ``f_P`` and ``w_P`` are the cues.
    pose : numpy.ndarray, shape ``(6,)``
        ``(x, y, z, roll, pitch, yaw)`` achieved.
    R : numpy.ndarray, shape ``(9,)``
        Its ``R_BP``, row by row.
    """
    _advance(cues.par, cues.st, pose, R)


@njit
def _advance(p, s, pose, R):
    for j in range(2):  # shift the history by one step
        for i in range(3):
            s.head_B[j, i] = s.head_B[j + 1, i]
            s.euler[j, i] = s.euler[j + 1, i]
    for j in range(2):
        for i in range(9):
            s.R_BP[j, i] = s.R_BP[j + 1, i]
    _set_newest(p, s, pose, R)
    _compute(p, s)


class CabCues(KernelArrays):
    """Cab specific force and angular velocity from the achieved pose history.

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.
    memory : numpy.ndarray, optional
        A :data:`CUES` buffer to keep :attr:`par` and :attr:`st` in (a stage's part); a new
        one by default.

    Attributes
    ----------
    f_P : numpy.ndarray, shape ``(3,)``
        Specific force at the pilot's head in {P}, m/s^2 (after :meth:`update`; a view of
        :attr:`st`).
    w_P : numpy.ndarray, shape ``(3,)``
        Angular velocity of the cab in {P}, rad/s.
    par, st : numpy.ndarray
        Constants and state (:data:`CUES_PAR`, :data:`CUES_ST`;
        read-only attributes: the arrays are updated in place, never replaced).
    record : numpy.record
        The :data:`CUES` record of :attr:`memory`, what :func:`cues_advance` and
        :func:`cues_reset` take.
    """

    def __init__(self, geom: PlatformGeometry, dt: float, memory: np.ndarray | None = None) -> None:
        self.memory = CUES.own(memory)
        self.dt = float(dt)
        self.r_head = tuple(float(v) for v in geom.pilot_head_m)
        self._par = CUES.part(self.memory, "par")
        p = CUES_PAR.view(self._par)
        p["r_head_P"], p["dt"] = self.r_head, self.dt
        p["inv_dt2"], p["half_inv_dt"] = 1.0 / (self.dt * self.dt), 0.5 / self.dt
        self._st = CUES.part(self.memory, "st")
        self._record = CUES.record(self.memory)[0]
        st = CUES_ST.view(self._st)
        self.f_P = st["f_P"]
        self.w_P = st["w_P"]
        self._pose = np.zeros(6)
        self._Rk = np.zeros(9)
        self.reset(geom.neutral_pose.tolist())

    def reset(self, pose) -> None:
        """At rest at ``pose`` (6 floats) for all history."""
        if type(pose) is not np.ndarray or pose.dtype != np.float64:
            self._pose[:] = pose
            pose = self._pose
        cues_reset(self._record, pose)

    def update(self, pose, R) -> None:
        """Add the achieved pose of this step and recompute the cues.

        Parameters
        ----------
        pose : array_like, shape ``(6,)``
            ``(x, y, z, roll, pitch, yaw)`` achieved.
        R : array_like, shape ``(9,)``
            Its ``R_BP``, row by row.
        """
        if type(pose) is not np.ndarray or pose.dtype != np.float64:
            self._pose[:] = pose
            pose = self._pose
        if type(R) is not np.ndarray or R.dtype != np.float64:
            self._Rk[:] = R
            R = self._Rk
        cues_advance(self._record, pose, R)
