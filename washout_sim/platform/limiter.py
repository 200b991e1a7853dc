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

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout
from washout_sim.platform.kinematics import KIN, Kinematics, kin_lengths

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["LIMITER", "LIMITER_PAR", "LIMITER_ST", "SmoothLimiter", "limiter_limit", "soft_knee"]

# Solve tolerance on the stroke use: 1e-10 of the half stroke is ~1e-11 m of leg, the FK
# tolerance of the stage, so the limited pose is as smooth as the achieved one is exact.
_TOL_U = 1e-10
_U_MAX = 1.0 - 1e-9  # the limited pose stays strictly inside the usable stroke


@njit
def soft_knee(u: float, knee: float) -> float:
    """Stroke use after the soft knee (see the module docstring); ``u >= 0``."""
    if u <= knee:
        return u
    return knee + (1.0 - knee) * math.tanh((u - knee) / (1.0 - knee))


#: The limiter's constants: the neutral leg lengths ``L0``, ``1 / (hi - L0)`` and
#: ``1 / (L0 - lo)`` per leg, the knee and the neutral ``z0`` of ``p_BP_B`` (m).
LIMITER_PAR = Layout(
    "limiter constants",
    [("L0", 6), ("inv_up", 6), ("inv_down", 6), ("knee", ()), ("z0", ())],
)
#: The limiter's state: the last two scales, the stroke use of the command, the deviation
#: ``d`` of the command from neutral, the limited pose and its leg lengths (m).
LIMITER_ST = Layout(
    "limiter state",
    [
        ("scale", ()), ("scale_prev", ()), ("use_command", ()), ("deviation", 6),
        ("pose", 6), ("lengths", 6),
    ],
)  # fmt: skip

#: One :class:`SmoothLimiter`'s buffer: its constants, its state and its kinematics'.
LIMITER = Layout("limiter", [("par", LIMITER_PAR), ("st", LIMITER_ST), ("kin", KIN)])


@njit
def _use(p, ls, kin, s):
    """Stroke use of the pose at scale ``s`` and its most used leg; legs left in ``kin``."""
    d = ls.deviation
    kin_lengths(kin, s * d[0], s * d[1], p.z0 + s * d[2], s * d[3], s * d[4], s * d[5])
    L = kin.ws.L
    u, imax = -1.0, 0
    for i in range(6):
        x = L[i] - p.L0[i]
        ui = x * p.inv_up[i] if x >= 0.0 else -x * p.inv_down[i]
        if not ui <= u:  # NaN wins: it must not hide
            u, imax = ui, i
    return u, imax


@njit
def _dudS(p, ls, kin, s, i):
    """d(use of leg i)/ds along the scaled line, at the pose of the last ``_use``."""
    d = ls.deviation
    kw = kin.ws
    leg = kw.legs[i]
    rx, ry, rz, lx, ly, lz = leg[0], leg[1], leg[2], leg[3], leg[4], leg[5]
    Li = kw.L[i]
    inv = 1.0 / Li
    ux, uy, uz = lx * inv, ly * inv, lz * inv
    theta, psi = s * d[4], s * d[5]
    ct, st_, cp, sp = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    # omega_B = E(euler) euler_dot with euler_dot = d(euler)/ds = d[3:6]
    wx = cp * ct * d[3] - sp * d[4]
    wy = sp * ct * d[3] + cp * d[4]
    wz = -st_ * d[3] + d[5]
    vx = d[0] + wy * rz - wz * ry  # dp/ds + omega x r
    vy = d[1] + wz * rx - wx * rz
    vz = d[2] + wx * ry - wy * rx
    dl = ux * vx + uy * vy + uz * vz
    side = p.inv_up[i] if Li >= p.L0[i] else -p.inv_down[i]
    return dl * side


@njit
def _solve(p, ls, kin, u0, target):
    a, b = 0.0, 1.0  # u(a) < target < u(b)
    # while limiting, extrapolate the last two steps' scales (the command moves little
    # per step); else start from the linear estimate
    s1, s2 = ls.scale, ls.scale_prev
    if 0.0 < s1 < 1.0 and 0.0 < s2 < 1.0:
        s = min(max(2.0 * s1 - s2, 1e-12), 1.0 - 1e-12)
    else:
        s = target / u0 if u0 < math.inf else 0.5
    g = math.inf
    for _ in range(60):
        u, i = _use(p, ls, kin, s)
        g = u - target
        if abs(g) <= _TOL_U:
            break
        if g < 0.0:
            a = s
        else:
            b = s
        if b - a <= 1e-15:
            break
        slope = _dudS(p, ls, kin, s, i)
        s_new = s - g / slope if slope > 0.0 else -1.0
        s = s_new if a < s_new < b else 0.5 * (a + b)
    if not abs(g) <= _TOL_U:  # not converged (or not evaluated at s): the safe side
        s = a
        _use(p, ls, kin, s)
    return s


@njit
def limiter_limit(limiter, x, y, z, phi, theta, psi):
    """Limit one commanded pose (finite values); see :meth:`SmoothLimiter.limit`.

    ``limiter`` is the limiter's record (:data:`LIMITER`: constants, state and its own
    kinematics' record ``kin``). Returns the scale.
    """
    p, ls, kin = limiter.par, limiter.st, limiter.kin
    d = ls.deviation
    d[0], d[1], d[2], d[3], d[4], d[5] = x, y, z - p.z0, phi, theta, psi
    u0, _ = _use(p, ls, kin, 1.0)
    ls.use_command = u0
    s = 1.0
    knee = p.knee
    if not u0 <= knee:
        target = min(soft_knee(u0, knee), _U_MAX)
        s = _solve(p, ls, kin, u0, target)
    ls.scale_prev = ls.scale
    ls.scale = s
    q = ls.pose
    q[0], q[1], q[2] = s * d[0], s * d[1], p.z0 + s * d[2]
    q[3], q[4], q[5] = s * d[3], s * d[4], s * d[5]
    L = kin.ws.L
    for i in range(6):
        ls.lengths[i] = L[i]
    return s


class SmoothLimiter:
    """The platform-frame smooth limiter (see the module docstring).

    The work is done by the compiled kernel :func:`limiter_limit` on the limiter's record
    (:attr:`record`: :data:`LIMITER`, its constants :attr:`par`, state :attr:`st` and the
    record of its :class:`Kinematics` workspace ``k``, read by name).

    Parameters
    ----------
    geom : PlatformGeometry
    memory : numpy.ndarray, optional
        A :data:`LIMITER` buffer to keep the arrays in (a stage's part); a new one by
        default. The limiter's :class:`Kinematics` workspace ``k`` is part of it.

    Attributes (after :meth:`limit`)
    ----------
    scale : float
        The common factor ``s``.
    pose : numpy.ndarray, shape ``(6,)``
        Limited pose ``(x, y, z, roll, pitch, yaw)`` (a view into :attr:`st`).
    lengths : numpy.ndarray, shape ``(6,)``
        Its leg lengths (a view).
    use_command : float
        Stroke use of the command.
    """

    def __init__(self, geom: PlatformGeometry, memory: np.ndarray | None = None) -> None:
        self.memory = LIMITER.own(memory)
        self.k = Kinematics(geom, LIMITER.part(self.memory, "kin"))
        lo, hi = geom.usable_stroke_m
        L0 = geom.neutral_lengths_m.astype(float)
        self.knee = geom.limiter_knee
        self._par = LIMITER.part(self.memory, "par")
        p = LIMITER_PAR.view(self._par)
        p["L0"], p["inv_up"], p["inv_down"] = L0, 1.0 / (hi - L0), 1.0 / (L0 - lo)
        p["knee"], p["z0"] = self.knee, -geom.neutral_height_m
        self._st = LIMITER.part(self.memory, "st")
        self._state = st = LIMITER_ST.view(self._st)
        st["scale"] = st["scale_prev"] = 1.0
        self.pose = st["pose"]
        self.lengths = st["lengths"]
        self.pose[:] = geom.neutral_pose
        self.lengths[:] = L0
        self._record = LIMITER.record(self.memory)[0]

    @property
    def par(self) -> np.ndarray:
        return self._par

    @property
    def st(self) -> np.ndarray:
        return self._st

    @property
    def record(self) -> np.record:
        """The :data:`LIMITER` record of :attr:`memory`: what :func:`limiter_limit` takes."""
        return self._record

    @property
    def scale(self) -> float:
        """The last step's common factor ``s``."""
        return float(self._state["scale"])

    @property
    def use_command(self) -> float:
        """Stroke use of the last command (before limiting)."""
        return float(self._state["use_command"])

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
        return float(limiter_limit(self._record, x, y, z, phi, theta, psi))
