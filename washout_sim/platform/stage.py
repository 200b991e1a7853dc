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

The step is one compiled kernel, :func:`stage_step`, over the stage's flat float64
arrays (:attr:`PlatformStage.kernel_args`), each declared once by name with a
:class:`~washout_sim.layout.Layout`: :data:`STAGE_PAR`, :data:`STAGE_ST`, the output
:data:`OUTPUT` (what :class:`PlatformOutput` and :class:`PlatformRun` show by name), the
event queue (:data:`~.events.EVENT_QUEUE`), then those of the sub-stages. The kernel also
does the event reporting (:mod:`.events`): it appends fixed records to the event queue,
which the Python side turns into texts after a step (:meth:`PlatformStage.finish_step`)
or a block of steps (:meth:`PlatformStage.take_events`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from washout_sim._jit import njit, unpack
from washout_sim.layout import Layout
from washout_sim.platform.cues import CUES_ST, CabCues, cues_update
from washout_sim.platform.events import (
    ENDED,
    EVENT,
    EVENT_CAPACITY,
    EVENT_KINDS,
    EVENT_QUEUE,
    FAULT_FK,
    FAULT_NONFINITE,
    FAULT_STALE,
    LIMITER_SCALE,
    ONCE,
    PARK,
    STARTED,
    TRACKER,
    Event,
    event_push,
    intervention_text,
    take_records,
    track,
)
from washout_sim.platform.guard import GUARD_ST, ActuatorGuard, guard_report, guard_step
from washout_sim.platform.kinematics import (
    KIN_WS,
    Kinematics,
    kin_condition,
    kin_solve,
    kin_top_B,
)
from washout_sim.platform.limiter import LIMITER_ST, SmoothLimiter, limiter_limit
from washout_sim.platform.park import DONE, PARK_ST, PHASE_CODE, ParkPlanner, park_start, park_step
from washout_sim.platform.servo import SERVO_ST, ServoModel, servo_advance

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = [
    "OUTPUT",
    "STAGE_PAR",
    "STAGE_ST",
    "EVENT_CAPACITY",
    "MAX_EVENTS_PER_STEP",
    "N_STAGE_ARGS",
    "PlatformStage",
    "PlatformOutput",
    "PlatformRun",
    "stage_step",
    "stage_step_packed",
    "stage_output_packed",
]

#: The limiter's scaling is reported as an intervention below this scale: just past the
#: soft knee the scale departs from 1 by a cubic of the excess, invisible in the motion.
SCALE_EVENT_BELOW = 1.0 - 1e-4

#: The stage's output, one buffer per step (:attr:`PlatformStage.out_flat`; the attributes
#: of :class:`PlatformOutput` are its fields, see there): the limited pose, the leg state,
#: the achieved pose (``position`` then ``attitude``: together the 6-vector ``pose``), its
#: quaternion and platform joints, the cab cues, and the step's scalars.
OUTPUT = Layout(
    "platform output",
    [
        ("limited_position", 3), ("limited_attitude", 3), ("commanded_length", 6),
        ("length", 6), ("velocity", 6), ("acceleration", 6), ("position", 3),
        ("attitude", 3), ("quat_xyzw", 4), ("legs_top_B", (6, 3)),
        ("cab_specific_force", 3), ("cab_angular_velocity", 3), ("scale", ()),
        ("fk_residual", ()), ("fk_iterations", ()), ("fk_converged", ()),
        ("jacobian_condition", ()), ("parked", ()),
    ],
)  # fmt: skip
# the kernel writes the limited and the achieved pose as six values each
assert OUTPUT.at("limited_attitude") == OUTPUT.at("limited_position") + 3
assert OUTPUT.at("attitude") == OUTPUT.at("position") + 3

#: The stage's constants: the loop step ``dt`` (s), the FK tolerance (m) and iteration
#: cap, the stale limit (steps without a fresh command before ``fault_stale``) and the
#: neutral pose.
STAGE_PAR = Layout(
    "platform stage constants",
    [
        ("dt", ()), ("fk_tol_m", ()), ("fk_max_iterations", ()), ("stale_max_steps", ()),
        ("neutral_pose", 6),
    ],
)  # fmt: skip
#: The stage's state: the held ``command``; ``stale_steps`` without a fresh one; the
#: ``step`` count since the reset; ``parked``, ``park_ended`` (latched); the
#: ``n_history`` poses in ``history`` (achieved poses ``k-1, k-2, k-3``); the FK pose;
#: the ``desired`` leg lengths; the latched ``fault`` (its kind code, see
#: :data:`~.events.EVENT_KINDS`; 0 none) and its time ``t_fault``; what happened this
#: step: ``new_fault`` (the kind code of a fault before the limiter), ``fk_failed``,
#: ``park_ended_now``; the :data:`~.events.TRACKER` of the limiter's scaling.
STAGE_ST = Layout(
    "platform stage state",
    [
        ("command", 6), ("stale_steps", ()), ("step", ()), ("parked", ()),
        ("park_ended", ()), ("n_history", ()), ("history", (3, 6)), ("fk_pose", 6),
        ("desired", 6), ("fault", ()), ("t_fault", ()), ("new_fault", ()),
        ("fk_failed", ()), ("park_ended_now", ()), ("scale_tracker", TRACKER.size),
    ],
)  # fmt: skip
_NO_FAULT = 0.0  # no fault's kind code is 0 (that is limiter_scale)

#: The most event records one :func:`stage_step` appends: a fault before the limiter
#: and its park (2) or an FK fault and its park (2, never both: an FK fault needs the
#: platform unparked), the limiter (1), the three guard bounds (3), the end of a park (1,
#: never with an FK fault).
MAX_EVENTS_PER_STEP = 7

#: The number of arrays in :attr:`PlatformStage.kernel_args`.
N_STAGE_ARGS = 18

# offsets, from the layouts
_DT, _FK_TOL = STAGE_PAR.at("dt"), STAGE_PAR.at("fk_tol_m")
_FK_MAXIT, _STALE_MAX = STAGE_PAR.at("fk_max_iterations"), STAGE_PAR.at("stale_max_steps")
_NEUTRAL = STAGE_PAR.at("neutral_pose")
_CMD, _STALE, _K = STAGE_ST.at("command"), STAGE_ST.at("stale_steps"), STAGE_ST.at("step")
_PARKED, _PDONE = STAGE_ST.at("parked"), STAGE_ST.at("park_ended")
_NHIST, _HIST, _Q = STAGE_ST.at("n_history"), STAGE_ST.at("history"), STAGE_ST.at("fk_pose")
_DES, _FAULT, _T_FAULT = STAGE_ST.at("desired"), STAGE_ST.at("fault"), STAGE_ST.at("t_fault")
_NEW_FAULT, _FK_FAIL = STAGE_ST.at("new_fault"), STAGE_ST.at("fk_failed")
_PDONE_NOW, _SCALE_TR = STAGE_ST.at("park_ended_now"), STAGE_ST.at("scale_tracker")
_O_LIM, _O_C = OUTPUT.at("limited_position"), OUTPUT.at("commanded_length")
_O_L, _O_V, _O_A = OUTPUT.at("length"), OUTPUT.at("velocity"), OUTPUT.at("acceleration")
_O_POSE, _O_QUAT, _O_TOP = OUTPUT.at("position"), OUTPUT.at("quat_xyzw"), OUTPUT.at("legs_top_B")
_O_F, _O_W = OUTPUT.at("cab_specific_force"), OUTPUT.at("cab_angular_velocity")
_O_SCALE, _O_FK_RES = OUTPUT.at("scale"), OUTPUT.at("fk_residual")
_O_FK_IT, _O_FK_OK = OUTPUT.at("fk_iterations"), OUTPUT.at("fk_converged")
_O_COND, _O_PARKED = OUTPUT.at("jacobian_condition"), OUTPUT.at("parked")
_E_VALUE, _E_COUNT, _E_CAUSE = EVENT.at("value"), EVENT.at("count"), EVENT.at("cause")
_E_T_START, _E_T_LAST, _E_COMMAND = EVENT.at("t_start"), EVENT.at("t_last"), EVENT.at("command")
_Q_PENDING, _Q_LOST = EVENT_QUEUE.at("pending"), EVENT_QUEUE.at("lost")
_TR = TRACKER.size
_L_LEN, _L_POSE = LIMITER_ST.at("lengths"), LIMITER_ST.at("pose")
_K_R = KIN_WS.at("R")
_G_C, _G_C_PREV = GUARD_ST.at("c"), GUARD_ST.at("c_prev")
_S_POS, _S_VEL, _S_ACC = SERVO_ST.at("length"), SERVO_ST.at("velocity"), SERVO_ST.at("acceleration")
_P_PHASE, _P_DONE = PARK_ST.at("phase"), PHASE_CODE[DONE]
_CU_F, _CU_W = CUES_ST.at("f_P"), CUES_ST.at("w_P")
_OUT_ARG = 2  # the output buffer's place in kernel_args


# -- the compiled step ------------------------------------------------------------------
@njit
def _fault(st, ppar, pst, kind, t):
    st[_PARKED] = 1.0
    st[_FAULT] = kind
    st[_T_FAULT] = t
    park_start(ppar, pst)


@njit
def _forward(par, st, out, kpar, kws, sst, cpar, cst, ppar, pst, t):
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
    out[_O_FK_IT], out[_O_FK_RES], out[_O_FK_OK] = it, res, 1.0 if ok else 0.0
    if not ok:
        out[_O_COND] = math.nan
        st[_NHIST] = 1.0
        if st[_PARKED] == 0.0:
            st[_FK_FAIL] = 1.0
            _fault(st, ppar, pst, FAULT_FK, t)
        # no pose, and nothing that derives from it
        for c in range(6):
            out[_O_POSE + c] = math.nan
        for c in range(4):
            out[_O_QUAT + c] = math.nan
        for c in range(18):
            out[_O_TOP + c] = math.nan
        for c in range(3):
            out[_O_F + c] = math.nan
            out[_O_W + c] = math.nan
        return
    for c in range(6):  # the history: newest first
        st[_HIST + 12 + c] = st[_HIST + 6 + c]
        st[_HIST + 6 + c] = st[_HIST + c]
        st[_HIST + c] = q[c]
    if nh < 3.0:
        st[_NHIST] = nh + 1.0
    out[_O_COND] = kin_condition(kws)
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
def _park_started(events, step, cause):
    j = event_push(events, step, PARK, STARTED)
    if j >= 0:
        events[j + _E_CAUSE] = cause


@njit
def _report(st, out, events, gst, cmd_in, t):
    """The event records of this step, in the order the texts are read: a fault before
    the limiter and its park, the limiter, the guard, the end of a park, an FK fault and
    its park. Returns the number of records pending."""
    step = st[_K] - 1.0
    new = st[_NEW_FAULT]
    if new != _NO_FAULT:
        j = event_push(events, step, new, ONCE)
        if j >= 0:
            if new == FAULT_NONFINITE:
                for c in range(6):
                    events[j + _E_COMMAND + c] = cmd_in[c]
            else:
                events[j + _E_COUNT] = st[_STALE]
        _park_started(events, step, new)
    s = out[_O_SCALE]
    # while parked the scale is 0 by definition, not a limiter intervention (but a
    # platform parked by this step's FK fault did limit this step's command)
    parked_before_fk = st[_PARKED] != 0.0 and st[_FK_FAIL] == 0.0
    on = not parked_before_fk and s < SCALE_EVENT_BELOW
    track(st[_SCALE_TR : _SCALE_TR + _TR], events, step, LIMITER_SCALE, t, on, 1.0 - s, 0.0)
    guard_report(gst, events, step, t)
    if st[_PDONE_NOW] != 0.0:
        j = event_push(events, step, PARK, ENDED)
        if j >= 0:
            events[j + _E_T_START] = st[_T_FAULT]
            events[j + _E_T_LAST] = t
    if st[_FK_FAIL] != 0.0:
        j = event_push(events, step, FAULT_FK, ONCE)
        if j >= 0:
            events[j + _E_VALUE] = out[_O_FK_RES]
            events[j + _E_COUNT] = out[_O_FK_IT]
        _park_started(events, step, FAULT_FK)
    return int(events[_Q_PENDING])


@njit
def stage_step(
    par, st, out, events, lpar, lst, lkpar, lkws, kpar, kws,
    gpar, gst, spar, sst, ppar, pst, cpar, cst, cmd_in, fresh,
):  # fmt: skip
    """One platform step (see :meth:`PlatformStage.step`), on the stage's arrays.

    Parameters
    ----------
    par, st, out, events, lpar, ... cst : numpy.ndarray
        :attr:`PlatformStage.kernel_args`: the outputs go to ``out`` (:data:`OUTPUT`),
        the event records of the step to the event queue ``events``.
    cmd_in : numpy.ndarray, shape ``(6,)``
        The commanded pose.
    fresh : bool
        False: no new command this step (``cmd_in`` is ignored).

    Returns
    -------
    int
        The number of event records pending in ``events``. A caller that runs steps in
        compiled code takes them (:meth:`PlatformStage.take_events`) before that exceeds
        ``EVENT_CAPACITY - MAX_EVENTS_PER_STEP``.
    """
    t = st[_K] * par[_DT]
    st[_K] += 1.0
    st[_NEW_FAULT] = _NO_FAULT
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
                st[_NEW_FAULT] = FAULT_NONFINITE
                _fault(st, ppar, pst, FAULT_NONFINITE, t)
        else:
            st[_STALE] += 1.0
            if st[_STALE] > par[_STALE_MAX]:
                st[_NEW_FAULT] = FAULT_STALE
                _fault(st, ppar, pst, FAULT_STALE, t)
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
    out[_O_SCALE] = s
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
    _forward(par, st, out, kpar, kws, sst, cpar, cst, ppar, pst, t)
    out[_O_PARKED] = st[_PARKED]
    return _report(st, out, events, gst, cmd_in, t)


@njit
def stage_step_packed(A, S, i, cmd, fresh):
    """:func:`stage_step` on arrays ``i .. i + N_STAGE_ARGS - 1`` of an
    :class:`~washout_sim._jit.ArrayPack` (``A``, ``S``), which must be the stage's
    :attr:`~PlatformStage.kernel_args` in order; returns the pending event records."""
    u = unpack
    return stage_step(
        u(A, S, i), u(A, S, i + 1), u(A, S, i + 2), u(A, S, i + 3), u(A, S, i + 4),
        u(A, S, i + 5), u(A, S, i + 6), u(A, S, i + 7), u(A, S, i + 8), u(A, S, i + 9),
        u(A, S, i + 10), u(A, S, i + 11), u(A, S, i + 12), u(A, S, i + 13),
        u(A, S, i + 14), u(A, S, i + 15), u(A, S, i + 16), u(A, S, i + 17), cmd, fresh,
    )  # fmt: skip


@njit
def stage_output_packed(A, S, i):
    """The stage's output buffer (:data:`OUTPUT`) in a pack as for
    :func:`stage_step_packed`."""
    return unpack(A, S, i + _OUT_ARG)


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


# -- the outputs by name ----------------------------------------------------------------
#: The Python type of the scalar fields of :data:`OUTPUT` that are not floats.
_SCALAR_TYPES = {"fk_iterations": int, "fk_converged": bool, "parked": bool}
_POSE = slice(OUTPUT.at("position"), OUTPUT.at("attitude") + 3)  # the achieved 6-vector


class PlatformOutput:
    """One step of :class:`PlatformStage`; the same object (and arrays) every step.

    Every field of :data:`OUTPUT` is an attribute, read-only: an array field is a view of
    :attr:`flat` (the same array object every step), a scalar field a Python number.

    Attributes
    ----------
    flat : numpy.ndarray, shape ``(OUTPUT.size,)``
        The one buffer the stage's kernel fills (:data:`OUTPUT` layout).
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
    position, attitude : numpy.ndarray, shape ``(3,)``
        Achieved ``p_BP_B`` (m) and roll, pitch, yaw (rad), by FK of ``length``; NaN if
        FK failed.
    pose : numpy.ndarray, shape ``(6,)``
        ``(x, y, z, roll, pitch, yaw)``: ``position`` and ``attitude`` as one view.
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

    __slots__ = ("_flat", "_views", "events", "time_s")

    def __init__(self) -> None:
        self._flat = OUTPUT.zeros()
        fields = OUTPUT.view(self._flat)
        # one view per array field, made once: the attributes are the same arrays always
        self._views = {n: fields[n] for n in OUTPUT.names if OUTPUT.shape(n)}
        self._views["pose"] = self._flat[_POSE]
        fields["quat_xyzw"][3] = 1.0
        fields["scale"] = fields["fk_converged"] = fields["jacobian_condition"] = 1.0
        self.events: list[Event] = []
        self.time_s = 0.0

    @property
    def flat(self) -> np.ndarray:
        """The output buffer (:data:`OUTPUT`), updated in place by every step."""
        return self._flat

    # (the fields of OUTPUT, and pose, are added below as properties)


def _output_property(name: str) -> property:
    if name == "pose" or OUTPUT.shape(name):
        return property(lambda self: self._views[name], doc=f"The ``{name}`` view.")
    i, kind = OUTPUT.at(name), _SCALAR_TYPES.get(name, float)
    return property(lambda self: kind(self._flat[i]), doc=f"The step's ``{name}``.")


@dataclass(frozen=True, eq=False)
class PlatformRun:
    """:meth:`PlatformStage.run` results: the :class:`PlatformOutput` fields over ``n`` steps.

    Every field of :data:`OUTPUT` (and ``pose``) is an attribute with a leading time axis
    ``n``: a view of :attr:`rows` for a float field, an array of ``int64`` or ``bool`` for
    ``fk_iterations``, ``fk_converged`` and ``parked``.

    Attributes
    ----------
    rows : numpy.ndarray, shape ``(n, OUTPUT.size)``
        The output buffer of every step.
    events : list of (int, Event)
        Step index and event.
    """

    rows: np.ndarray
    events: list[tuple[int, Event]]

    # (the fields of OUTPUT, and pose, are added below as properties)


def _run_property(name: str) -> property:
    if name == "pose":
        return property(lambda self: self.rows[:, _POSE], doc="Achieved poses, ``(n, 6)``.")
    kind = {int: np.int64, bool: np.bool_}.get(_SCALAR_TYPES.get(name), None)
    if kind is None:
        return property(lambda self: OUTPUT.rows(self.rows)[name], doc=f"``{name}`` per step.")
    return property(
        lambda self: OUTPUT.rows(self.rows)[name].astype(kind), doc=f"``{name}`` per step."
    )


for _name in (*OUTPUT.names, "pose"):
    setattr(PlatformOutput, _name, _output_property(_name))
    setattr(PlatformRun, _name, _run_property(_name))
del _name


# -- the stage --------------------------------------------------------------------------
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

    Attributes
    ----------
    out : PlatformOutput
        The output of the last step (the same object every step).
    out_flat : numpy.ndarray, shape ``(OUTPUT.size,)``
        Its buffer, ``out.flat``: what :func:`stage_step` writes, :data:`OUTPUT` layout.
    par, st, event_queue : numpy.ndarray
        The stage's constants (:data:`STAGE_PAR`), state (:data:`STAGE_ST`) and event
        queue (:data:`~.events.EVENT_QUEUE`).
    kernel_args : tuple of numpy.ndarray
        The :data:`N_STAGE_ARGS` arrays of :func:`stage_step` before its ``cmd_in, fresh``,
        in order: ``par, st, out_flat, event_queue``, then those of the limiter,
        kinematics, guard, servo, park and cab cues. Each is updated in place and never
        replaced (these attributes are read-only), so a compiled caller may keep them.
    limiter, guard, servo, park, cues : the sub-stages
    time_origin_s : float
        The time of step 0 on the caller's clock, s: the event texts' absolute times
        (an intervention's "last active at t = ...") are the stage's own (0 at the reset)
        plus this. :meth:`reset` sets it to 0; a caller whose clock runs on across resets
        (``live`` resuming after a park) sets it after the reset.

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
        self._par = STAGE_PAR.zeros()
        p = STAGE_PAR.view(self._par)
        p["dt"], p["fk_tol_m"], p["fk_max_iterations"] = (
            self.dt, self.fk_tol_m, self.fk_max_iterations,
        )  # fmt: skip
        # stale: more than this many consecutive steps without a fresh sample
        p["stale_max_steps"] = math.floor(geom.stale_timeout_s / self.dt + 1e-9)
        p["neutral_pose"] = geom.neutral_pose
        self._st = STAGE_ST.zeros()
        self._state = STAGE_ST.view(self._st)
        self._events = EVENT_QUEUE.zeros()
        self._out = PlatformOutput()
        self._in = np.zeros(6)
        self._kernel_args = (
            self._par, self._st, self._out.flat, self._events,
            *self.limiter.kernel_args, *self._kin.kernel_args,
            *self.guard.kernel_args, *self.servo.kernel_args, *self.park.kernel_args,
            *self.cues.kernel_args,
        )  # fmt: skip
        assert len(self._kernel_args) == N_STAGE_ARGS
        assert self._kernel_args[_OUT_ARG] is self._out.flat
        self.reset()

    # -- the arrays the kernel sees (never rebound) ------------------------------------
    @property
    def par(self) -> np.ndarray:
        return self._par

    @property
    def st(self) -> np.ndarray:
        return self._st

    @property
    def event_queue(self) -> np.ndarray:
        return self._events

    @property
    def out(self) -> PlatformOutput:
        return self._out

    @property
    def out_flat(self) -> np.ndarray:
        return self._out.flat

    @property
    def kernel_args(self) -> tuple[np.ndarray, ...]:
        return self._kernel_args

    @property
    def parked(self) -> bool:
        """A fault has parked the platform (latched until :meth:`reset`)."""
        return bool(self._st[_PARKED])

    @property
    def fault(self) -> str | None:
        """The kind of the fault that parked the platform, or None."""
        code = self._st[_FAULT]
        return None if code == _NO_FAULT else EVENT_KINDS[int(code)]

    @property
    def step_count(self) -> int:
        """Steps since the last :meth:`reset` (the index the next step's events get)."""
        return int(self._st[_K])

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
        self.time_origin_s = 0.0
        self.park.phase = DONE
        self._st[:] = 0.0  # no fault, no park, no intervention ongoing, step 0
        s = self._state
        s["command"] = cmd
        s["n_history"] = 1.0
        s["history"] = q0  # achieved poses k-1, k-2, k-3
        self._events[:] = 0.0
        k = self._kin
        k.lengths(*q0.tolist())
        k.jacobian()
        o = OUTPUT.view(self._out.flat)
        o["limited_position"], o["limited_attitude"] = q0[:3], q0[3:]
        o["commanded_length"] = o["length"] = L0
        o["velocity"] = o["acceleration"] = 0.0
        o["position"], o["attitude"] = q0[:3], q0[3:]
        o["quat_xyzw"] = _quat_xyzw(*q0[3:6])
        o["legs_top_B"] = k.top_B().reshape(6, 3)
        o["cab_specific_force"], o["cab_angular_velocity"] = self.cues.f_P, self.cues.w_P
        o["scale"], o["fk_residual"], o["fk_iterations"] = scale, 0.0, 0.0
        o["fk_converged"], o["jacobian_condition"], o["parked"] = 1.0, k.condition(), 0.0
        self._out.events = []
        self._out.time_s = 0.0
        return at_pose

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
        stage_step(*self._kernel_args, v, bool(fresh))
        return self.finish_step()

    def finish_step(self) -> PlatformOutput:
        """Take the events of the last :func:`stage_step` into ``out.events``; returns
        :attr:`out`.

        :meth:`step` calls it; a caller that runs :func:`stage_step` itself one step at a
        time calls it after each step (it takes every pending record: after one step,
        that step's). A caller running blocks of steps uses :meth:`take_events` instead.
        """
        o = self._out
        o.time_s = (self._st[_K] - 1.0) * self.dt
        o.events = [ev for _, ev in self.take_events()]
        return o

    def take_events(self) -> list[tuple[int, Event]]:
        """The pending event records as events, with the index of their step (0-based,
        counted from the last :meth:`reset`); empties the event queue.

        Raises
        ------
        RuntimeError
            If records were lost: a compiled caller ran on while the queue was full
            (see :func:`stage_step`).
        """
        q = self._events
        if q[_Q_PENDING] == 0.0 and q[_Q_LOST] == 0.0:  # the usual step: nothing happened
            return []
        return [(int(r["step"]), self._event(r)) for r in EVENT.rows(take_records(q))]

    def _event(self, r: np.void) -> Event:
        """The event of record ``r`` (an ``EVENT.rows`` row), worded as it always was."""
        kind = EVENT_KINDS[int(r["kind"])]
        g = self.geometry
        if kind == "fault_nonfinite":
            return Event(kind, f"non-finite command {r['command'].tolist()!r}")
        if kind == "fault_stale":
            return Event(
                kind,
                f"no fresh command for {r['count'] * self.dt:.3f} s "
                f"(> stale_timeout_s = {g.stale_timeout_s:g} s)",
            )
        if kind == "fault_fk":
            return Event(
                kind,
                f"forward kinematics did not converge (residual {float(r['value']):.3g} m "
                f"after {int(r['count'])} iterations)",
            )
        if kind == "park" and r["phase"] == STARTED:
            return Event(
                kind,
                f"started after {EVENT_KINDS[int(r['cause'])]}: returning to neutral at <= "
                f"{g.park_velocity_mps:g} m/s and {g.park_acceleration_mps2:g} m/s^2 per leg; "
                "latched until reset",
            )
        if kind == "park":
            return Event(
                kind,
                f"ended: commanded lengths at neutral, at rest, "
                f"{r['t_last'] - r['t_start']:.3f} s after the fault; holding until reset",
            )
        return intervention_text(r, self.time_origin_s)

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
        rows = np.empty((n, OUTPUT.size))
        flat = self._out.flat
        events: list[tuple[int, Event]] = []
        Pl, El, Fl = P.tolist(), E.tolist(), F.tolist()
        for i in range(n):
            o = self.step(Pl[i], El[i], Fl[i])
            rows[i] = flat
            events.extend((i, ev) for ev in o.events)
        return PlatformRun(rows, events)
