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

from washout_sim.platform.cues import CabCues
from washout_sim.platform.events import Event, InterventionTracker
from washout_sim.platform.guard import ActuatorGuard
from washout_sim.platform.kinematics import Kinematics
from washout_sim.platform.limiter import SmoothLimiter
from washout_sim.platform.park import DONE, ParkPlanner
from washout_sim.platform.servo import ServoModel

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["PlatformStage", "PlatformOutput", "PlatformRun"]

#: The limiter's scaling is reported as an intervention below this scale: just past the
#: soft knee the scale departs from 1 by a cubic of the excess, invisible in the motion.
SCALE_EVENT_BELOW = 1.0 - 1e-4

_NAN = [math.nan] * 34  # pose, quaternion, joints, cues of a failed FK

#: Order of the output arrays in PlatformOutput's one buffer.
_LAYOUT = (
    ("limited_position", (3,)), ("limited_attitude", (3,)), ("commanded_length", (6,)),
    ("length", (6,)), ("velocity", (6,)), ("acceleration", (6,)), ("pose", (6,)),
    ("quat_xyzw", (4,)), ("legs_top_B", (6, 3)), ("cab_specific_force", (3,)),
    ("cab_angular_velocity", (3,)),
)  # fmt: skip
_FLAT = sum(int(np.prod(shape)) for _, shape in _LAYOUT)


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
        "limited_position", "limited_attitude", "scale", "commanded_length", "length",
        "velocity", "acceleration", "pose", "quat_xyzw", "legs_top_B", "fk_residual",
        "fk_iterations", "fk_converged", "jacobian_condition", "cab_specific_force",
        "cab_angular_velocity", "parked", "events", "time_s", "_flat",
    )  # fmt: skip

    def __init__(self) -> None:
        # every array is a view of one buffer, so a step fills them with one assignment
        self._flat = np.zeros(_FLAT)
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
        self.scale = 1.0
        self.fk_residual = 0.0
        self.fk_iterations = 0
        self.fk_converged = True
        self.jacobian_condition = 1.0
        self.parked = False
        self.events: list[Event] = []
        self.time_s = 0.0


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
        self.park = ParkPlanner(
            geom.neutral_lengths_m.tolist(),
            geom.park_velocity_mps,
            geom.park_acceleration_mps2,
            self.dt,
        )
        self.cues = CabCues(geom, self.dt)
        self._scale_tracker = InterventionTracker("limiter_scale", _scale_text)
        # stale: more than this many consecutive steps without a fresh sample
        self._stale_max = math.floor(geom.stale_timeout_s / self.dt + 1e-9)
        self.out = PlatformOutput()
        self._neutral = geom.neutral_pose.tolist()
        self._pose = np.zeros(6)
        self.reset()

    # -- state -------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to neutral at rest; clears a park and every ongoing event."""
        g = self.geometry
        q0 = g.neutral_pose.tolist()
        L0 = g.neutral_lengths_m.tolist()
        self.guard.reset(L0)
        self.servo.reset(L0)
        self.cues.reset(q0)
        self.park.phase = DONE
        self._scale_tracker.reset()
        self.parked = False
        self.fault: str | None = None
        self._park_done = False
        self._t_fault = 0.0
        self._cmd = list(q0)
        self._stale = 0
        self._k = 0
        self._hist = [list(q0), list(q0), list(q0)]  # achieved poses k-1, k-2, k-3
        self._n_hist = 1
        o = self.out
        k = self._kin
        k.lengths(*q0)
        k.jacobian()
        o.jacobian_condition = k.condition()
        at_rest = [*q0, *L0, *L0, *[0.0] * 12, *q0, 0.0, 0.0, 0.0, 1.0, *k.top_B()]
        o._flat[:] = at_rest + self.cues.f_P + self.cues.w_P
        o.scale = 1.0
        o.fk_residual, o.fk_iterations, o.fk_converged = 0.0, 0, True
        o.parked = False
        o.events = []
        o.time_s = 0.0

    def _fault(self, kind: str, detail: str, t: float, events: list) -> None:
        events.append(Event(kind, detail))
        self.parked = True
        self.fault = kind
        self._t_fault = t
        self.park.start()
        g = self.geometry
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
        o = self.out
        events: list[Event] = []
        t = self._k * self.dt
        self._k += 1
        cmd = self._cmd
        if not self.parked:
            if fresh:
                p = position_B.tolist() if type(position_B) is np.ndarray else list(position_B)
                e = attitude.tolist() if type(attitude) is np.ndarray else list(attitude)
                v = p + e
                if len(v) != 6:
                    raise ValueError("position_B and attitude must have 3 values each")
                if all(math.isfinite(x) for x in v):
                    cmd[:] = v
                    self._stale = 0
                else:
                    self._fault("fault_nonfinite", f"non-finite command {v!r}", t, events)
            else:
                self._stale += 1
                if self._stale > self._stale_max:
                    self._fault(
                        "fault_stale",
                        f"no fresh command for {self._stale * self.dt:.3f} s "
                        f"(> stale_timeout_s = {self.geometry.stale_timeout_s:g} s)",
                        t,
                        events,
                    )
        lim = self.limiter
        if not self.parked:
            s = lim.limit(cmd[0], cmd[1], cmd[2], cmd[3], cmd[4], cmd[5])
            desired = lim.lengths
            limited = lim.pose
        else:
            s = 0.0
            desired = self.park.step(self.guard.c, self.guard.c_prev)
            limited = self._neutral
        tr = self._scale_tracker
        if s < 1.0 or tr.active:
            tr.update(t, not self.parked and s < SCALE_EVENT_BELOW, 1.0 - s, 0, events)

        c = self.guard.step(desired)
        self.guard.report(t, events)
        if self.parked and not self._park_done and self.park.phase == DONE:
            self._park_done = True
            events.append(
                Event(
                    "park",
                    f"ended: commanded lengths at neutral, at rest, {t - self._t_fault:.3f} s "
                    "after the fault; holding until reset",
                )
            )
        servo = self.servo
        servo.advance(c)
        achieved = self._forward(events, t)
        o._flat[:] = [*limited, *c, *servo.pos, *servo.vel, *servo.acc, *achieved]
        o.scale = s
        o.parked = self.parked
        o.events = events
        o.time_s = t
        return o

    def _forward(self, events: list, t: float) -> list[float]:
        """FK of the achieved lengths, warm-started by extrapolation; then the cab cues.

        Returns the pose, quaternion, platform joints and cues as one list (34 floats, in
        the order of the output buffer), NaN if FK failed.
        """
        o, k, q = self.out, self._kin, self._pose
        h = self._hist
        q1, q2, q3 = h
        if self._n_hist >= 3:  # quadratic extrapolation of the last three poses
            q[:] = [3.0 * (a - b) + c for a, b, c in zip(q1, q2, q3, strict=True)]
        elif self._n_hist == 2:
            q[:] = [2.0 * a - b for a, b in zip(q1, q2, strict=True)]
        else:
            q[:] = q1
        L = self.servo.pos
        it, res, ok = k.solve(L, q, self.fk_tol_m, self.fk_max_iterations)
        if not ok:  # retry from the last pose itself before calling it a failure
            q[:] = q1
            it2, res, ok = k.solve(L, q, self.fk_tol_m, 4 * self.fk_max_iterations)
            it += it2
        o.fk_iterations, o.fk_residual, o.fk_converged = it, res, ok
        if not ok:
            o.jacobian_condition = math.nan
            self._n_hist = 1
            if not self.parked:
                self._fault(
                    "fault_fk",
                    f"forward kinematics did not converge (residual {res:.3g} m after "
                    f"{it} iterations)",
                    t,
                    events,
                )
            return _NAN
        pose = q.tolist()
        h[0], h[1], h[2] = h[2], h[0], h[1]  # reuse the oldest list for the newest pose
        h[0][:] = pose
        if self._n_hist < 3:
            self._n_hist += 1
        o.jacobian_condition = k.condition()
        cues = self.cues
        cues.update(pose, k.R)
        hr, hp, hy = 0.5 * pose[3], 0.5 * pose[4], 0.5 * pose[5]
        cr, sr = math.cos(hr), math.sin(hr)
        cp, sp = math.cos(hp), math.sin(hp)
        cy, sy = math.cos(hy), math.sin(hy)
        return [
            *pose,
            # q = qz(yaw) qy(pitch) qx(roll), the quaternion of R = Rz Ry Rx, (x, y, z, w)
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
            *k.top_B(),
            *cues.f_P,
            *cues.w_P,
        ]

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
