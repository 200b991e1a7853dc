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

Compiled kernels (see :mod:`washout_sim.infra.jit`): :func:`cues_update` ``(par, st, pose, R)``
and :func:`cues_reset` ``(par, st, pose)``, with ``CabCues.kernel_args == (par, st)``, laid
out as :data:`CUES_PAR` and :data:`CUES_ST`.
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

__all__ = ["CUES", "CUES_PAR", "CUES_ST", "CabCues", "cues_reset", "cues_update"]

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
CUES = Layout("cab cues", [("par", CUES_PAR.size), ("st", CUES_ST.size)])

_R_HEAD, _INV_DT2 = CUES_PAR.at("r_head_P"), CUES_PAR.at("inv_dt2")
_HALF_INV_DT, _DT = CUES_PAR.at("half_inv_dt"), CUES_PAR.at("dt")
_HEAD, _EULER, _ROT = CUES_ST.at("head_B"), CUES_ST.at("euler"), CUES_ST.at("R_BP")
_F, _W = CUES_ST.at("f_P"), CUES_ST.at("w_P")


@njit
def _wrap(a):
    # np.floor keeps the float: the same value as Python's int-valued math.floor for any
    # finite a (for a non-finite one math.floor would raise; here the result is NaN)
    return a - _TWO_PI * np.floor((a + math.pi) / _TWO_PI)


@njit
def _set_newest(par, st, pose, R):
    """Write the pose (6,), its R (9,) and its head position into the slot of step k."""
    hx, hy, hz = par[_R_HEAD], par[_R_HEAD + 1], par[_R_HEAD + 2]
    j = _HEAD + 6
    st[j] = pose[0] + R[0] * hx + R[1] * hy + R[2] * hz
    st[j + 1] = pose[1] + R[3] * hx + R[4] * hy + R[5] * hz
    st[j + 2] = pose[2] + R[6] * hx + R[7] * hy + R[8] * hz
    for i in range(3):
        st[_EULER + 6 + i] = pose[3 + i]
    for i in range(9):
        st[_ROT + 18 + i] = R[i]


@njit
def _compute(par, st):
    h0, h1, h2 = _HEAD, _HEAD + 3, _HEAD + 6
    inv2 = par[_INV_DT2]
    ax = (st[h2] - 2.0 * st[h1] + st[h0]) * inv2
    ay = (st[h2 + 1] - 2.0 * st[h1 + 1] + st[h0 + 1]) * inv2
    az = (st[h2 + 2] - 2.0 * st[h1 + 2] + st[h0 + 2]) * inv2 - G  # a_B - g_B
    r = _ROT + 9  # R of step k-1
    st[_F] = st[r] * ax + st[r + 3] * ay + st[r + 6] * az  # R^T (a - g)
    st[_F + 1] = st[r + 1] * ax + st[r + 4] * ay + st[r + 7] * az
    st[_F + 2] = st[r + 2] * ax + st[r + 5] * ay + st[r + 8] * az
    e0, e1, e2 = _EULER, _EULER + 3, _EULER + 6
    k = par[_HALF_INV_DT]
    dphi = _wrap(st[e2] - st[e0]) * k
    dth = _wrap(st[e2 + 1] - st[e0 + 1]) * k
    dpsi = _wrap(st[e2 + 2] - st[e0 + 2]) * k
    phi, theta = st[e1], st[e1 + 1]
    sf, cf = math.sin(phi), math.cos(phi)
    s_t, ct = math.sin(theta), math.cos(theta)
    # seed eq. 3
    st[_W] = dphi - s_t * dpsi
    st[_W + 1] = cf * dth + sf * ct * dpsi
    st[_W + 2] = -sf * dth + cf * ct * dpsi


@njit
def cues_reset(par, st, pose):
    """At rest at ``pose`` (6,) for all history (the kernel of :meth:`CabCues.reset`)."""
    phi, theta, psi = pose[3], pose[4], pose[5]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, s_t = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    r = _ROT + 18  # R_BP = Rz Ry Rx, into the slot of step k
    st[r], st[r + 1], st[r + 2] = cp * ct, cp * s_t * sf - sp * cf, cp * s_t * cf + sp * sf
    st[r + 3], st[r + 4], st[r + 5] = sp * ct, cp * cf + sp * s_t * sf, sp * s_t * cf - cp * sf
    st[r + 6], st[r + 7], st[r + 8] = -s_t, ct * sf, ct * cf
    _set_newest(par, st, pose, st[r : r + 9])
    for j in range(2):
        for i in range(3):
            st[_HEAD + 3 * j + i] = st[_HEAD + 6 + i]
            st[_EULER + 3 * j + i] = st[_EULER + 6 + i]
        for i in range(9):
            st[_ROT + 9 * j + i] = st[_ROT + 18 + i]
    _compute(par, st)


@njit
def cues_update(par, st, pose, R):
    """Add the achieved pose of this step and recompute the cues (:meth:`CabCues.update`).

    Parameters
    ----------
    par : numpy.ndarray, shape ``(CUES_PAR.size,)``
        Constants.
    st : numpy.ndarray, shape ``(CUES_ST.size,)``
        State, updated: its ``f_P`` and ``w_P`` are the cues.
    pose : numpy.ndarray, shape ``(6,)``
        ``(x, y, z, roll, pitch, yaw)`` achieved.
    R : numpy.ndarray, shape ``(9,)``
        Its ``R_BP``, row by row.
    """
    for i in range(6):  # shift the history by one step
        st[_HEAD + i] = st[_HEAD + 3 + i]
        st[_EULER + i] = st[_EULER + 3 + i]
    for i in range(18):
        st[_ROT + i] = st[_ROT + 9 + i]
    _set_newest(par, st, pose, R)
    _compute(par, st)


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
        Constants and state of :func:`cues_update` (:data:`CUES_PAR`, :data:`CUES_ST`;
        read-only attributes: the arrays are updated in place, never replaced).
    kernel_args : tuple
        ``(par, st)``, the leading arguments of :func:`cues_update` and :func:`cues_reset`.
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
        self._kernel_args = (self._par, self._st)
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
        cues_reset(self._par, self._st, pose)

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
        cues_update(self._par, self._st, pose, R)
