"""The platform stage: commanded pose in, what the cab does out.

One step: smooth limiter (platform frame) -> inverse kinematics -> actuator guard ->
servo -> forward kinematics of the achieved lengths -> cab cues. Faults park it:

* ``fault_nonfinite``: a fresh command with a NaN or inf;
* ``fault_stale``: no fresh command for more than ``stale_timeout_s`` (the step is told
  by ``fresh=False``; until the timeout the last fresh command is held);
* ``fault_fk``: the forward kinematics of the achieved lengths did not converge (the
  achieved pose and cab cues of that step are NaN, never a guess).

A park (:mod:`.park`) returns the legs to neutral within the park limits, through the
guard, and latches until :meth:`PlatformStage.reset`; while parked the command is ignored
and the reported scale is 0 (the whole command is being taken away).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from washout_sim._jit import njit
from washout_sim.platform.cues import _F as _CU_F
from washout_sim.platform.cues import _W as _CU_W
from washout_sim.platform.cues import CabCues, cues_update
from washout_sim.platform.events import Event, InterventionTracker
from washout_sim.platform.guard import _C as _G_C
from washout_sim.platform.guard import _C_PREV as _G_C_PREV
from washout_sim.platform.guard import _CLIPPED as _G_CLIPPED
from washout_sim.platform.guard import ActuatorGuard, guard_step
from washout_sim.platform.kinematics import _R as _K_R
from washout_sim.platform.kinematics import Kinematics, kin_condition, kin_solve, kin_top_B
from washout_sim.platform.limiter import _LEN as _L_LEN
from washout_sim.platform.limiter import _POSE as _L_POSE
from washout_sim.platform.limiter import SmoothLimiter, limiter_limit
from washout_sim.platform.park import _DONE as _P_DONE
from washout_sim.platform.park import _PHASE as _P_PHASE
from washout_sim.platform.park import DONE, ParkPlanner, park_start, park_step
from washout_sim.platform.servo import _ACC as _S_ACC
from washout_sim.platform.servo import _POS as _S_POS
from washout_sim.platform.servo import _VEL as _S_VEL
from washout_sim.platform.servo import ServoModel, servo_advance

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["PlatformStage", "PlatformOutput", "PlatformRun", "stage_step"]

#: The limiter's scaling is reported as an intervention below this scale: just past the
#: soft knee the scale departs from 1 by a cubic of the excess, invisible in the motion.
SCALE_EVENT_BELOW = 1.0 - 1e-4

#: Order of the output arrays in PlatformOutput's one buffer.
_LAYOUT = (
    ("limited_position", (3,)), ("limited_attitude", (3,)), ("commanded_length", (6,)),
    ("length", (6,)), ("velocity", (6,)), ("acceleration", (6,)), ("pose", (6,)),
    ("quat_xyzw", (4,)), ("legs_top_B", (6, 3)), ("cab_specific_force", (3,)),
    ("cab_angular_velocity", (3,)),
)  # fmt: skip
_FLAT = sum(int(np.prod(shape)) for _, shape in _LAYOUT)


# The scalars of a step, in PlatformOutput._sc.
_SCALE, _FK_RES, _FK_IT, _FK_OK, _COND, _PARKED_OUT = range(6)


class PlatformOutput:
    """One step of :class:`PlatformStage`; the same object (and arrays) every step.

    Attributes
    ----------
    limited_position : numpy.ndarray, shape ``(3,)``
        ``p_BP_B`` after the smooth limiter, m.
    limited_attitude : numpy.ndarray, shape ``(3,)``
        Roll, pitch, yaw after the smooth limiter, rad.
    scale : float
        The limiter's common factor in ``[0, 1]`` (1 = untouched; 0 while parked).
    commanded_length : numpy.ndarray, shape ``(6,)``
        Guarded commanded leg lengths, m (what goes to the servo).
    length, velocity, acceleration : numpy.ndarray, shape ``(6,)``
        Achieved leg state (servo model), m, m/s, m/s^2.
    pose : numpy.ndarray, shape ``(6,)``
        Achieved pose ``(x, y, z, roll, pitch, yaw)`` by FK of ``length``; NaN if FK failed.
    quat_xyzw : numpy.ndarray, shape ``(4,)``
        The achieved ``R_BP`` as a unit quaternion ``(x, y, z, w)``.
    legs_top_B : numpy.ndarray, shape ``(6, 3)``
        Platform joints of the achieved pose, in {B}, m.
    fk_residual : float
        ``max |ik(pose) - length|``, m.
    fk_iterations : int
    fk_converged : bool
    jacobian_condition : float
        Condition number of the pose Jacobian (see ``Kinematics.condition``).
    cab_specific_force : numpy.ndarray, shape ``(3,)``
        Specific force at the pilot's head in {P}, m/s^2 (one step behind, see cues).
    cab_angular_velocity : numpy.ndarray, shape ``(3,)``
        Angular velocity of the cab in {P}, rad/s.
    parked : bool
        A fault has parked the platform (latched until ``reset()``).
    events : list of Event
        ``(kind, detail)`` pairs of this step (usually empty).
    time_s : float
        ``step index * dt``.
    """

    __slots__ = (
        "limited_position", "limited_attitude", "commanded_length", "length",
        "velocity", "acceleration", "pose", "quat_xyzw", "legs_top_B", "cab_specific_force",
        "cab_angular_velocity", "events", "time_s", "_flat", "_sc",
    )  # fmt: skip

    def __init__(self) -> None:
        # every array is a view of one buffer, which the stage's kernel fills
        self._flat = np.zeros(_FLAT)
        self._sc = np.array([1.0, 0.0, 0.0, 1.0, 1.0, 0.0])  # the scalars, see _SCALE...
        views = {}
        i = 0
        for name, shape in _LAYOUT:
            n = int(np.prod(shape))
            views[name] = self._flat[i : i + n].reshape(shape)
            i += n
        self.limited_position = views["limited_position"]
        self.limited_attitude = views["limited_attitude"]
        self.commanded_length = views["commanded_length"]
        self.length = views["length"]
        self.velocity = views["velocity"]
        self.acceleration = views["acceleration"]
        self.pose = views["pose"]
        self.quat_xyzw = views["quat_xyzw"]
        self.legs_top_B = views["legs_top_B"]
        self.cab_specific_force = views["cab_specific_force"]
        self.cab_angular_velocity = views["cab_angular_velocity"]
        self.quat_xyzw[3] = 1.0
        self.events: list[Event] = []
        self.time_s = 0.0

    @property
    def scale(self) -> float:
        return float(self._sc[_SCALE])

    @property
    def fk_residual(self) -> float:
        return float(self._sc[_FK_RES])

    @property
    def fk_iterations(self) -> int:
        return int(self._sc[_FK_IT])

    @property
    def fk_converged(self) -> bool:
        return bool(self._sc[_FK_OK])

    @property
    def jacobian_condition(self) -> float:
        return float(self._sc[_COND])

    @property
    def parked(self) -> bool:
        return bool(self._sc[_PARKED_OUT])


@dataclass(frozen=True)
class PlatformRun:
    """:meth:`PlatformStage.run` results: the :class:`PlatformOutput` fields over ``n`` steps.

    Arrays have a leading time axis ``n``; ``events`` lists ``(step index, Event)``.
    """

    limited_position: np.ndarray
    limited_attitude: np.ndarray
    scale: np.ndarray
    commanded_length: np.ndarray
    length: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    pose: np.ndarray
    quat_xyzw: np.ndarray
    legs_top_B: np.ndarray
    fk_residual: np.ndarray
    fk_iterations: np.ndarray
    fk_converged: np.ndarray
    jacobian_condition: np.ndarray
    cab_specific_force: np.ndarray
    cab_angular_velocity: np.ndarray
    parked: np.ndarray
    events: list[tuple[int, Event]]


# -- the compiled step ------------------------------------------------------------------
# ``par`` (10): dt, FK tolerance, FK iteration cap, stale limit (steps), neutral pose (6).
# ``st`` (45): the held command (6), stale count, step index, parked, park ended, the
#   number of poses in the history, the history (achieved poses k-1, k-2, k-3), the FK
#   pose, the desired lengths, the latched fault (code), its time, and what happened this
#   step: a fault before the limiter (code), an FK fault, the end of the park.
_DT, _FK_TOL, _FK_MAXIT, _STALE_MAX, _NEUTRAL = 0, 1, 2, 3, 4
_CMD, _STALE, _K, _PARKED, _PDONE, _NHIST, _HIST, _Q, _DES = 0, 6, 7, 8, 9, 10, 11, 29, 35
_FAULT, _T_FAULT, _NEW_FAULT, _FK_FAIL, _PDONE_NOW = 41, 42, 43, 44, 45
_PAR_SIZE, _ST_SIZE = 10, 46
#: Fault codes in ``st`` and their kinds.
FAULTS = {1.0: "fault_nonfinite", 2.0: "fault_stale", 3.0: "fault_fk"}
# offsets of _LAYOUT in the output buffer
_O_LIM, _O_C, _O_L, _O_V, _O_A, _O_POSE, _O_QUAT, _O_TOP, _O_F, _O_W = (
    0, 6, 12, 18, 24, 30, 36, 40, 58, 61,
)  # fmt: skip


@njit
def _fault(st, ppar, pst, code, t):
    st[_PARKED] = 1.0
    st[_FAULT] = code
    st[_T_FAULT] = t
    park_start(ppar, pst)


@njit
def _forward(par, st, out, osc, kpar, kws, sst, cpar, cst, ppar, pst, t):
    """FK of the achieved lengths, warm-started by extrapolation; then the cab cues."""
    q = st[_Q : _Q + 6]
    nh = st[_NHIST]
    for c in range(6):
        q1, q2, q3 = st[_HIST + c], st[_HIST + 6 + c], st[_HIST + 12 + c]
        if nh >= 3.0:  # quadratic extrapolation of the last three poses
            q[c] = 3.0 * (q1 - q2) + q3
        elif nh == 2.0:
            q[c] = 2.0 * q1 - q2
        else:
            q[c] = q1
    L = sst[_S_POS : _S_POS + 6]  # the servo's achieved lengths
    maxit = int(par[_FK_MAXIT])
    it, res, ok = kin_solve(kpar, kws, L, q, par[_FK_TOL], maxit)
    if not ok:  # retry from the last pose itself before calling it a failure
        for c in range(6):
            q[c] = st[_HIST + c]
        it2, res, ok = kin_solve(kpar, kws, L, q, par[_FK_TOL], 4 * maxit)
        it += it2
    osc[_FK_IT], osc[_FK_RES], osc[_FK_OK] = it, res, 1.0 if ok else 0.0
    if not ok:
        osc[_COND] = math.nan
        st[_NHIST] = 1.0
        if st[_PARKED] == 0.0:
            st[_FK_FAIL] = 1.0
            _fault(st, ppar, pst, 3.0, t)
        for c in range(_O_POSE, _O_W + 3):
            out[c] = math.nan
        return
    for c in range(6):  # the history: newest first
        st[_HIST + 12 + c] = st[_HIST + 6 + c]
        st[_HIST + 6 + c] = st[_HIST + c]
        st[_HIST + c] = q[c]
    if nh < 3.0:
        st[_NHIST] = nh + 1.0
    osc[_COND] = kin_condition(kws)
    cues_update(cpar, cst, q, kws[_K_R : _K_R + 9])
    for c in range(6):
        out[_O_POSE + c] = q[c]
    hr, hp, hy = 0.5 * q[3], 0.5 * q[4], 0.5 * q[5]
    cr, sr = math.cos(hr), math.sin(hr)
    cp, sp = math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    # q = qz(yaw) qy(pitch) qx(roll), the quaternion of R = Rz Ry Rx, (x, y, z, w)
    out[_O_QUAT] = sr * cp * cy - cr * sp * sy
    out[_O_QUAT + 1] = cr * sp * cy + sr * cp * sy
    out[_O_QUAT + 2] = cr * cp * sy - sr * sp * cy
    out[_O_QUAT + 3] = cr * cp * cy + sr * sp * sy
    kin_top_B(kws, out[_O_TOP : _O_TOP + 18])
    for c in range(3):
        out[_O_F + c] = cst[_CU_F + c]
        out[_O_W + c] = cst[_CU_W + c]


@njit
def stage_needs_report(st, osc, gst):
    """Whether the last :func:`stage_step` did anything :meth:`PlatformStage.finish_step`
    reports even with no intervention ongoing (a fault, the end of a park, a limiter scale
    below :data:`SCALE_EVENT_BELOW`, a guard correction)."""
    if st[_NEW_FAULT] != 0.0 or st[_FK_FAIL] != 0.0 or st[_PDONE_NOW] != 0.0:
        return True
    if st[_PARKED] == 0.0 and osc[_SCALE] < SCALE_EVENT_BELOW:
        return True
    m = _G_CLIPPED  # the guard's clip masks
    return gst[m] != 0.0 or gst[m + 1] != 0.0 or gst[m + 2] != 0.0


@njit
def stage_step(
    par, st, out, osc, lpar, lst, lkpar, lkws, kpar, kws,
    gpar, gst, spar, sst, ppar, pst, cpar, cst, cmd_in, fresh,
):  # fmt: skip
    """One platform step (see :meth:`PlatformStage.step`), on the stage's arrays.

    ``cmd_in`` (6) is the commanded pose; the outputs go to ``out`` (the
    :class:`PlatformOutput` buffer) and ``osc`` (its scalars); what happened (faults, the end
    of a park) is left in ``st`` for the Python side to report.
    """
    t = st[_K] * par[_DT]
    st[_K] += 1.0
    st[_NEW_FAULT] = 0.0
    st[_FK_FAIL] = 0.0
    st[_PDONE_NOW] = 0.0
    if st[_PARKED] == 0.0:
        if fresh:
            finite = True
            for c in range(6):
                if not math.isfinite(cmd_in[c]):
                    finite = False
            if finite:
                for c in range(6):
                    st[_CMD + c] = cmd_in[c]
                st[_STALE] = 0.0
            else:
                st[_NEW_FAULT] = 1.0
                _fault(st, ppar, pst, 1.0, t)
        else:
            st[_STALE] += 1.0
            if st[_STALE] > par[_STALE_MAX]:
                st[_NEW_FAULT] = 2.0
                _fault(st, ppar, pst, 2.0, t)
    des = st[_DES : _DES + 6]
    if st[_PARKED] == 0.0:
        cm = st[_CMD : _CMD + 6]
        s = limiter_limit(lpar, lst, lkpar, lkws, cm[0], cm[1], cm[2], cm[3], cm[4], cm[5])
        for c in range(6):
            des[c] = lst[_L_LEN + c]  # the limited pose's lengths
            out[_O_LIM + c] = lst[_L_POSE + c]  # the limited pose
    else:
        s = 0.0
        park_step(ppar, pst, gst[_G_C : _G_C + 6], gst[_G_C_PREV : _G_C_PREV + 6], des)
        for c in range(6):
            out[_O_LIM + c] = par[_NEUTRAL + c]
    osc[_SCALE] = s
    guard_step(gpar, gst, des)
    if st[_PARKED] != 0.0 and st[_PDONE] == 0.0 and pst[_P_PHASE] == _P_DONE:
        st[_PDONE] = 1.0
        st[_PDONE_NOW] = 1.0
    servo_advance(spar, sst, gst[_G_C : _G_C + 6])
    for c in range(6):
        out[_O_C + c] = gst[_G_C + c]
        out[_O_L + c] = sst[_S_POS + c]
        out[_O_V + c] = sst[_S_VEL + c]
        out[_O_A + c] = sst[_S_ACC + c]
    _forward(par, st, out, osc, kpar, kws, sst, cpar, cst, ppar, pst, t)
    osc[_PARKED_OUT] = st[_PARKED]


def _quat_xyzw(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """The unit quaternion ``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (as
    :func:`_forward` writes it)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


_ARRAYS = (
    "limited_position", "limited_attitude", "commanded_length", "length", "velocity",
    "acceleration", "pose", "quat_xyzw", "legs_top_B", "cab_specific_force",
    "cab_angular_velocity",
)  # fmt: skip
_SCALARS = (
    ("scale", float), ("fk_residual", float), ("fk_iterations", np.int64),
    ("fk_converged", bool), ("jacobian_condition", float), ("parked", bool),
)  # fmt: skip


def _scale_text(v: float, legs: int) -> str:
    return f"commanded deviation scaled by {1.0 - v:.4f}"


class PlatformStage:
    """Safety limiter, kinematics, actuators and cab cues of the platform, step by step.

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.
    fk_tol_m : float
        Forward-kinematics tolerance on the legs, m. The achieved pose is differentiated
        twice for the cab cues, so a pose error ``e`` shows there as ``e / dt^2``: with
        1e-11 m that is 1.4e-7 m/s^2 at 120 Hz (a looser 1e-9 m would already give
        1.4e-5 m/s^2 steps whenever Newton restarts). Warm-started, it still takes one
        iteration per step in ordinary motion.
    fk_max_iterations : int
        Newton cap per step (warm-started, FK needs 1-2).

    Examples
    --------
    >>> from washout_sim.platform import load_platform
    >>> g = load_platform("default")
    >>> st = PlatformStage(g, 1 / 120)
    >>> out = st.step([0.0, 0.0, -g.neutral_height_m], [0.0, 0.0, 0.0])
    >>> [round(float(v), 5) for v in out.cab_specific_force]
    [0.0, 0.0, -9.80665]
    """

    def __init__(
        self,
        geom: PlatformGeometry,
        dt: float,
        *,
        fk_tol_m: float = 1e-11,
        fk_max_iterations: int = 20,
    ) -> None:
        if not dt > 0.0:
            raise ValueError("dt must be > 0")
        self.geometry = geom
        self.dt = float(dt)
        self.fk_tol_m = float(fk_tol_m)
        self.fk_max_iterations = int(fk_max_iterations)
        self._kin = Kinematics(geom)
        self.limiter = SmoothLimiter(geom)
        self.guard = ActuatorGuard(geom, self.dt)
        self.servo = ServoModel(geom, self.dt)
        self.park = ParkPlanner(  # within the guard's limits, which may be below the legs'
            geom.neutral_lengths_m.tolist(),
            min(geom.park_velocity_mps, self.guard.v_max),
            min(geom.park_acceleration_mps2, self.guard.a_max),
            self.dt,
        )
        self.cues = CabCues(geom, self.dt)
        self._scale_tracker = InterventionTracker("limiter_scale", _scale_text)
        # stale: more than this many consecutive steps without a fresh sample
        stale_max = math.floor(geom.stale_timeout_s / self.dt + 1e-9)
        self.par = np.array(
            [self.dt, self.fk_tol_m, self.fk_max_iterations, stale_max, *geom.neutral_pose]
        )
        self.st = np.zeros(_ST_SIZE)
        self.out = PlatformOutput()
        self._in = np.zeros(6)
        #: The arrays of :func:`stage_step` before its ``cmd_in, fresh``, in order.
        self.kernel_args = (
            self.par, self.st, self.out._flat, self.out._sc,
            *self.limiter.kernel_args, *self._kin.kernel_args,
            *self.guard.kernel_args, *self.servo.kernel_args, *self.park.kernel_args,
            *self.cues.kernel_args,
        )  # fmt: skip
        self.reset()

    @property
    def parked(self) -> bool:
        """A fault has parked the platform (latched until :meth:`reset`)."""
        return bool(self.st[_PARKED])

    @property
    def fault(self) -> str | None:
        """The kind of the fault that parked the platform, or None."""
        return FAULTS.get(float(self.st[_FAULT]))

    # -- state -------------------------------------------------------------------------
    def reset(self, pose=None) -> bool:
        """At rest: at neutral, or at the commanded ``pose``; clears a park and every event.

        Parameters
        ----------
        pose : array_like, shape ``(6,)``, optional
            A commanded pose ``(x, y, z, roll, pitch, yaw)`` (``p_BP_B`` absolute, m; rad)
            to start at, as if it had been held for ever: the smooth limiter's pose of it,
            and the actuators (guard, servo, delay line), the cab-cue history and the FK
            history at rest at that pose's legs. Holding the command then moves nothing.
            A non-finite pose, or one whose legs lie outside the guarded stroke, starts at
            neutral.

        Returns
        -------
        bool
            Whether the stage started at ``pose`` (False: at neutral).
        """
        g = self.geometry
        q0 = g.neutral_pose
        L0 = g.neutral_lengths_m.tolist()
        cmd, scale, at_pose = q0, 1.0, False
        if pose is not None:
            p = np.array(pose, dtype=float).reshape(6)
            if np.isfinite(p).all():
                lim = self.limiter
                scale = lim.limit(*p.tolist())  # the pose the first step will command
                Lp = lim.lengths.tolist()
                if all(self.guard.lo <= x <= self.guard.hi for x in Lp):
                    cmd, q0, L0, at_pose = p, lim.pose.copy(), Lp, True
                else:
                    scale = 1.0
        self.guard.reset(L0)
        self.servo.reset(L0)
        self.cues.reset(q0.tolist())
        self.park.phase = DONE
        self._scale_tracker.reset()
        st = self.st
        st[:] = 0.0
        st[_CMD : _CMD + 6] = cmd
        st[_NHIST] = 1.0
        for j in range(3):  # achieved poses k-1, k-2, k-3
            st[_HIST + 6 * j : _HIST + 6 * j + 6] = q0
        o = self.out
        k = self._kin
        k.lengths(*q0.tolist())
        k.jacobian()
        at_rest = [*q0, *L0, *L0, *[0.0] * 12, *q0, *_quat_xyzw(*q0[3:6]), *k.top_B()]
        o._flat[:] = at_rest + self.cues.f_P.tolist() + self.cues.w_P.tolist()
        o._sc[:] = (scale, 0.0, 0.0, 1.0, k.condition(), 0.0)
        o.events = []
        o.time_s = 0.0
        return at_pose

    def _park_events(self, kind: str, detail: str, events: list) -> None:
        g = self.geometry
        events.append(Event(kind, detail))
        events.append(
            Event(
                "park",
                f"started after {kind}: returning to neutral at <= {g.park_velocity_mps:g} m/s "
                f"and {g.park_acceleration_mps2:g} m/s^2 per leg; latched until reset",
            )
        )

    # -- the loop ----------------------------------------------------------------------
    def step(self, position_B, attitude, fresh: bool = True) -> PlatformOutput:
        """One loop step.

        Parameters
        ----------
        position_B : array_like, shape ``(3,)``
            Commanded ``p_BP_B`` (absolute, neutral is ``(0, 0, -neutral_height_m)``), m.
        attitude : array_like, shape ``(3,)``
            Commanded roll, pitch, yaw of {P} in {B}, rad.
        fresh : bool
            False when the host sent no new command this step (then the inputs are
            ignored and the last fresh command is held, up to ``stale_timeout_s``).

        Returns
        -------
        PlatformOutput
            The stage's output object, updated in place (copy what you keep).
        """
        v = self._in
        try:
            v[0:3] = position_B
            v[3:6] = attitude
        except ValueError:
            raise ValueError("position_B and attitude must have 3 values each") from None
        stage_step(*self.kernel_args, v, bool(fresh))
        return self.finish_step()

    def interventions_active(self) -> bool:
        """Whether an intervention's end is still to be reported (then every step is)."""
        return self._scale_tracker.active or self.guard.interventions_active()

    def finish_step(self) -> PlatformOutput:
        """Report what the last :func:`stage_step` did as events; returns :attr:`out`.

        :meth:`step` calls it; a caller that runs :func:`stage_step` itself (the fused
        motion loop) calls it after each step.
        """
        o, st = self.out, self.st
        t = (st[_K] - 1.0) * self.dt
        o.time_s = t
        s = o._sc[_SCALE]
        tr = self._scale_tracker
        events: list[Event] = []
        o.events = events
        if not (st[_NEW_FAULT] or st[_FK_FAIL] or st[_PDONE_NOW] or s < 1.0 or tr.active):
            self.guard.report(t, events)  # the usual step: only the guard may report
            return o
        new = st[_NEW_FAULT]
        if new == 1.0:
            self._park_events(
                "fault_nonfinite", f"non-finite command {self._in.tolist()!r}", events
            )
        elif new == 2.0:
            self._park_events(
                "fault_stale",
                f"no fresh command for {st[_STALE] * self.dt:.3f} s "
                f"(> stale_timeout_s = {self.geometry.stale_timeout_s:g} s)",
                events,
            )
        parked_before_fk = bool(st[_PARKED]) and not st[_FK_FAIL]
        if s < 1.0 or tr.active:
            tr.update(t, not parked_before_fk and s < SCALE_EVENT_BELOW, 1.0 - s, 0, events)
        self.guard.report(t, events)
        if st[_PDONE_NOW]:
            events.append(
                Event(
                    "park",
                    f"ended: commanded lengths at neutral, at rest, {t - st[_T_FAULT]:.3f} s "
                    "after the fault; holding until reset",
                )
            )
        if st[_FK_FAIL]:
            self._park_events(
                "fault_fk",
                f"forward kinematics did not converge (residual {o.fk_residual:.3g} m after "
                f"{o.fk_iterations} iterations)",
                events,
            )
        return o

    def run(self, position_B: np.ndarray, attitude: np.ndarray, fresh=None) -> PlatformRun:
        """Step through a whole command sequence (equal to calling :meth:`step` in a loop).

        Parameters
        ----------
        position_B : array_like, shape ``(n, 3)``
            Commanded ``p_BP_B``, m.
        attitude : array_like, shape ``(n, 3)``
            Commanded roll, pitch, yaw, rad.
        fresh : array_like of bool, shape ``(n,)``, optional
            Default all True.

        Returns
        -------
        PlatformRun
        """
        P = np.asarray(position_B, dtype=float)
        E = np.asarray(attitude, dtype=float)
        n = P.shape[0]
        if P.shape != (n, 3) or E.shape != (n, 3):
            raise ValueError("position_B and attitude must both have shape (n, 3)")
        F = np.ones(n, dtype=bool) if fresh is None else np.asarray(fresh, dtype=bool)
        if F.shape != (n,):
            raise ValueError("fresh must have shape (n,)")
        o = self.out
        arrays = {name: np.empty((n,) + getattr(o, name).shape) for name in _ARRAYS}
        scalars = {name: np.empty(n, dtype=dt) for name, dt in _SCALARS}
        events: list[tuple[int, Event]] = []
        Pl, El, Fl = P.tolist(), E.tolist(), F.tolist()
        for i in range(n):
            self.step(Pl[i], El[i], Fl[i])
            for name, a in arrays.items():
                a[i] = getattr(o, name)
            for name, a in scalars.items():
                a[i] = getattr(o, name)
            events.extend((i, ev) for ev in o.events)
        return PlatformRun(**arrays, **scalars, events=events)
