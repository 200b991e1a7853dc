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

The step is one compiled kernel, :func:`stage_step`, over the stage's one float64 buffer
(:attr:`PlatformStage.buffer`), declared by name as the layout :data:`STAGE`: the
constants :data:`STAGE_PAR`, the state :data:`STAGE_ST`, the output :data:`OUTPUT` (what
:class:`PlatformOutput` and :class:`PlatformRun` show by name), the event queue
(:data:`~.events.EVENT_QUEUE`), then the buffers of the sub-stages (each sub-stage object
keeps views of its part). The kernel views the buffer as its record and reads every field
by name. The kernel also
does the event reporting (:mod:`.events`): it appends fixed records to the event queue,
which the Python side turns into texts after a step (:meth:`PlatformStage.finish_step`)
or a block of steps (:meth:`PlatformStage.take_events`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout
from washout_sim.platform.cues import CUES, CabCues, cues_advance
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
    event_at,
    event_push,
    intervention_text,
    take_records,
    track,
)
from washout_sim.platform.guard import GUARD, ActuatorGuard, guard_report, guard_step
from washout_sim.platform.kinematics import (
    KIN,
    Kinematics,
    kin_condition,
    kin_solve,
    kin_top_B,
)
from washout_sim.platform.limiter import LIMITER, SmoothLimiter, limiter_limit
from washout_sim.platform.park import (
    DONE,
    PHASE_CODE,
    ParkPlanner,
    park_start,
    park_step,
)
from washout_sim.platform.park import PARK as PARK_LAYOUT
from washout_sim.platform.servo import SERVO, ServoModel, servo_advance

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = [
    "OUTPUT",
    "STAGE",
    "STAGE_PAR",
    "STAGE_ST",
    "EVENT_CAPACITY",
    "MAX_EVENTS_PER_STEP",
    "PlatformStage",
    "PlatformOutput",
    "PlatformRun",
    "stage_advance",
    "stage_step",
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
# PlatformOutput.pose and PlatformRun.pose view the achieved position and attitude as one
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
        ("fk_failed", ()), ("park_ended_now", ()), ("scale_tracker", TRACKER),
    ],
)  # fmt: skip
_NO_FAULT = 0.0  # no fault's kind code is 0 (that is limiter_scale)

#: The most event records one :func:`stage_step` appends: a fault before the limiter
#: and its park (2) or an FK fault and its park (2, never both: an FK fault needs the
#: platform unparked), the limiter (1), the three guard bounds (3), the end of a park (1,
#: never with an FK fault).
MAX_EVENTS_PER_STEP = 7

#: The platform stage's one buffer (:attr:`PlatformStage.buffer`): its constants, its
#: state, its output, its event queue and the buffers of its sub-stages (each sub-stage
#: object keeps views of its part). :func:`stage_step` takes it whole and reads it by name.
STAGE = Layout(
    "platform stage",
    [
        ("par", STAGE_PAR), ("st", STAGE_ST), ("out", OUTPUT), ("events", EVENT_QUEUE),
        ("limiter", LIMITER), ("kin", KIN), ("guard", GUARD), ("servo", SERVO),
        ("park", PARK_LAYOUT), ("cues", CUES),
    ],
)  # fmt: skip
_STAGE = STAGE.record_dtype  # what stage_step views the buffer as
_P_DONE = PHASE_CODE[DONE]


# -- the compiled step ------------------------------------------------------------------
@njit
def _fault(st, park, kind, t):
    st.parked = 1.0
    st.fault = kind
    st.t_fault = t
    park_start(park)


@njit
def _forward(s, t):
    """FK of the achieved lengths, warm-started by extrapolation; then the cab cues."""
    par, st, out, kin = s.par, s.st, s.out, s.kin
    q, hist = st.fk_pose, st.history  # history: achieved poses k-1, k-2, k-3
    nh = st.n_history
    for c in range(6):
        q1, q2, q3 = hist[0, c], hist[1, c], hist[2, c]
        if nh >= 3.0:  # quadratic extrapolation of the last three poses
            q[c] = 3.0 * (q1 - q2) + q3
        elif nh == 2.0:
            q[c] = 2.0 * q1 - q2
        else:
            q[c] = q1
    L = s.servo.st.length  # the servo's achieved lengths
    maxit = int(par.fk_max_iterations)
    it, res, ok = kin_solve(kin, L, q, par.fk_tol_m, maxit)
    if not ok:  # retry from the last pose itself before calling it a failure
        for c in range(6):
            q[c] = hist[0, c]
        it2, res, ok = kin_solve(kin, L, q, par.fk_tol_m, 4 * maxit)
        it += it2
    out.fk_iterations, out.fk_residual, out.fk_converged = it, res, 1.0 if ok else 0.0
    if not ok:
        out.jacobian_condition = math.nan
        st.n_history = 1.0
        if st.parked == 0.0:
            st.fk_failed = 1.0
            _fault(st, s.park, FAULT_FK, t)
        # no pose, and nothing that derives from it
        for c in range(3):
            out.position[c] = math.nan
            out.attitude[c] = math.nan
        for c in range(4):
            out.quat_xyzw[c] = math.nan
        for i in range(6):
            for c in range(3):
                out.legs_top_B[i, c] = math.nan
        for c in range(3):
            out.cab_specific_force[c] = math.nan
            out.cab_angular_velocity[c] = math.nan
        return
    for c in range(6):  # the history: newest first
        hist[2, c] = hist[1, c]
        hist[1, c] = hist[0, c]
        hist[0, c] = q[c]
    if nh < 3.0:
        st.n_history = nh + 1.0
    out.jacobian_condition = kin_condition(kin)
    cues_advance(s.cues, q, kin.ws.R)
    for c in range(3):
        out.position[c] = q[c]
        out.attitude[c] = q[3 + c]
    hr, hp, hy = 0.5 * q[3], 0.5 * q[4], 0.5 * q[5]
    cr, sr = math.cos(hr), math.sin(hr)
    cp, sp = math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    # q = qz(yaw) qy(pitch) qx(roll), the quaternion of R = Rz Ry Rx, (x, y, z, w)
    quat = out.quat_xyzw
    quat[0] = sr * cp * cy - cr * sp * sy
    quat[1] = cr * sp * cy + sr * cp * sy
    quat[2] = cr * cp * sy - sr * sp * cy
    quat[3] = cr * cp * cy + sr * sp * sy
    kin_top_B(kin, out.legs_top_B.reshape(18))
    cues = s.cues.st
    for c in range(3):
        out.cab_specific_force[c] = cues.f_P[c]
        out.cab_angular_velocity[c] = cues.w_P[c]


@njit
def _park_started(events, step, cause):
    i = event_push(events, step, PARK, STARTED)
    if i >= 0:
        event_at(events, i).cause = cause


@njit
def _report(s, cmd_in, t):
    """The event records of this step, in the order the texts are read: a fault before
    the limiter and its park, the limiter, the guard, the end of a park, an FK fault and
    its park. Returns the number of records pending."""
    st, out, events = s.st, s.out, s.events
    step = st.step - 1.0
    new = st.new_fault
    if new != _NO_FAULT:
        i = event_push(events, step, new, ONCE)
        if i >= 0:
            e = event_at(events, i)
            if new == FAULT_NONFINITE:
                for c in range(6):
                    e.command[c] = cmd_in[c]
            else:
                e.count = st.stale_steps
        _park_started(events, step, new)
    sc = out.scale
    # while parked the scale is 0 by definition, not a limiter intervention (but a
    # platform parked by this step's FK fault did limit this step's command)
    parked_before_fk = st.parked != 0.0 and st.fk_failed == 0.0
    on = not parked_before_fk and sc < SCALE_EVENT_BELOW
    track(st.scale_tracker, events, step, LIMITER_SCALE, t, on, 1.0 - sc, 0.0)
    guard_report(s.guard, events, step, t)
    if st.park_ended_now != 0.0:
        i = event_push(events, step, PARK, ENDED)
        if i >= 0:
            e = event_at(events, i)
            e.t_start = st.t_fault
            e.t_last = t
    if st.fk_failed != 0.0:
        i = event_push(events, step, FAULT_FK, ONCE)
        if i >= 0:
            e = event_at(events, i)
            e.value = out.fk_residual
            e.count = out.fk_iterations
        _park_started(events, step, FAULT_FK)
    return int(events.pending)


@njit
def stage_step(stage, cmd_in, fresh):
    """One platform step (see :meth:`PlatformStage.step`), on the stage's buffer.

    Parameters
    ----------
    stage : numpy.ndarray, shape ``(STAGE.size,)``
        :attr:`PlatformStage.buffer` (:data:`STAGE`), updated: the outputs go to its
        ``out``, the event records of the step to its event queue ``events``.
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
    return stage_advance(stage.view(_STAGE)[0], cmd_in, fresh)


@njit
def stage_advance(s, cmd_in, fresh):
    """:func:`stage_step` on the stage's record ``s`` (the :data:`STAGE` record of its
    buffer): what a compiled caller that holds the record calls."""
    par, st, out, park, guard = s.par, s.st, s.out, s.park, s.guard
    t = st.step * par.dt
    st.step += 1.0
    st.new_fault = _NO_FAULT
    st.fk_failed = 0.0
    st.park_ended_now = 0.0
    if st.parked == 0.0:
        if fresh:
            finite = True
            for c in range(6):
                if not math.isfinite(cmd_in[c]):
                    finite = False
            if finite:
                for c in range(6):
                    st.command[c] = cmd_in[c]
                st.stale_steps = 0.0
            else:
                st.new_fault = FAULT_NONFINITE
                _fault(st, park, FAULT_NONFINITE, t)
        else:
            st.stale_steps += 1.0
            if st.stale_steps > par.stale_max_steps:
                st.new_fault = FAULT_STALE
                _fault(st, park, FAULT_STALE, t)
    des = st.desired
    if st.parked == 0.0:
        cm, lim = st.command, s.limiter
        sc = limiter_limit(lim, cm[0], cm[1], cm[2], cm[3], cm[4], cm[5])
        limited = lim.st
        for c in range(6):
            des[c] = limited.lengths[c]  # the limited pose's lengths
        for c in range(3):  # the limited pose
            out.limited_position[c] = limited.pose[c]
            out.limited_attitude[c] = limited.pose[3 + c]
    else:
        sc = 0.0
        park_step(park, guard.st.c, guard.st.c_prev, des)
        for c in range(3):
            out.limited_position[c] = par.neutral_pose[c]
            out.limited_attitude[c] = par.neutral_pose[3 + c]
    out.scale = sc
    guard_step(guard, des)
    if st.parked != 0.0 and st.park_ended == 0.0 and park.st.phase == _P_DONE:
        st.park_ended = 1.0
        st.park_ended_now = 1.0
    guarded = guard.st.c
    servo_advance(s.servo, guarded)
    servo = s.servo.st
    for c in range(6):
        out.commanded_length[c] = guarded[c]
        out.length[c] = servo.length[c]
        out.velocity[c] = servo.velocity[c]
        out.acceleration[c] = servo.acceleration[c]
    _forward(s, t)
    out.parked = st.parked
    return _report(s, cmd_in, t)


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

    def __init__(self, flat: np.ndarray | None = None) -> None:
        self._flat = OUTPUT.own(flat)  # the platform stage's part of its buffer, or new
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
    buffer : numpy.ndarray, shape ``(STAGE.size,)``
        The stage's one buffer (:data:`STAGE`), what :func:`stage_step` takes: every array
        below, and those of the sub-stages, are views of it. It is updated in place and
        never replaced (these attributes are read-only), so a compiled caller may keep it.
    par, st, event_queue : numpy.ndarray
        The stage's constants (:data:`STAGE_PAR`), state (:data:`STAGE_ST`) and event
        queue (:data:`~.events.EVENT_QUEUE`), views of :attr:`buffer`.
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
        self._buffer = buf = STAGE.zeros()
        part = STAGE.part
        self._kin = Kinematics(geom, part(buf, "kin"))
        self.limiter = SmoothLimiter(geom, part(buf, "limiter"))
        self.guard = ActuatorGuard(geom, self.dt, part(buf, "guard"))
        self.servo = ServoModel(geom, self.dt, part(buf, "servo"))
        self.park = ParkPlanner(  # within the guard's limits, which may be below the legs'
            geom.neutral_lengths_m.tolist(),
            min(geom.park_velocity_mps, self.guard.v_max),
            min(geom.park_acceleration_mps2, self.guard.a_max),
            self.dt,
            part(buf, "park"),
        )
        self.cues = CabCues(geom, self.dt, part(buf, "cues"))
        self._par = part(buf, "par")
        p = STAGE_PAR.view(self._par)
        p["dt"], p["fk_tol_m"], p["fk_max_iterations"] = (
            self.dt, self.fk_tol_m, self.fk_max_iterations,
        )  # fmt: skip
        # stale: more than this many consecutive steps without a fresh sample
        p["stale_max_steps"] = math.floor(geom.stale_timeout_s / self.dt + 1e-9)
        p["neutral_pose"] = geom.neutral_pose
        self._st = part(buf, "st")
        self._state = STAGE_ST.view(self._st)
        self._events = part(buf, "events")
        # one-value views of what every step reads, by name (a numpy scalar per read of a
        # structured view would cost more than the step's kernel call)
        self._step = self._st[STAGE_ST.slice("step")]
        self._pending = self._events[EVENT_QUEUE.slice("pending")]
        self._lost = self._events[EVENT_QUEUE.slice("lost")]
        self._out = PlatformOutput(part(buf, "out"))
        self._in = np.zeros(6)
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
    def buffer(self) -> np.ndarray:
        return self._buffer

    @property
    def parked(self) -> bool:
        """A fault has parked the platform (latched until :meth:`reset`)."""
        return bool(self._state["parked"])

    @property
    def fault(self) -> str | None:
        """The kind of the fault that parked the platform, or None."""
        code = self._state["fault"]
        return None if code == _NO_FAULT else EVENT_KINDS[int(code)]

    @property
    def step_count(self) -> int:
        """Steps since the last :meth:`reset` (the index the next step's events get)."""
        return int(self._step[0])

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
        stage_step(self._buffer, v, bool(fresh))
        return self.finish_step()

    def finish_step(self) -> PlatformOutput:
        """Take the events of the last :func:`stage_step` into ``out.events``; returns
        :attr:`out`.

        :meth:`step` calls it; a caller that runs :func:`stage_step` itself one step at a
        time calls it after each step (it takes every pending record: after one step,
        that step's). A caller running blocks of steps uses :meth:`take_events` instead.
        """
        o = self._out
        o.time_s = (self._step[0] - 1.0) * self.dt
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
        if self._pending[0] == 0.0 and self._lost[0] == 0.0:  # the usual step: nothing
            return []
        return [(int(r["step"]), self._event(r)) for r in EVENT.rows(take_records(self._events))]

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
