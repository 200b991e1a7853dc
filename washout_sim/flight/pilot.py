"""A scripted pilot that flies each manoeuvre in closed loop from the aircraft's own state.

Loops (all PI/PID with conditional-integration anti-windup: an integrator only runs while
its actuator is not saturated in the direction that would wind it further):

- longitudinal: flight-path hold (outer loop gamma -> pitch) or pitch hold, inner loop
  pitch -> elevator with pitch-rate damping;
- lateral: bank hold, or heading-rate hold (coordinated-turn feed-forward
  ``phi = atan(psi_dot V / g)`` plus an integral trim), bank -> aileron with roll damping;
- directional: coordinated rudder (sideslip to zero, yaw damper) in the air, nose-wheel
  steering to the initial heading on the ground;
- speed: airspeed -> throttle, or a fixed throttle; brakes on the ground.

JSBSim's command signs (measured on c172p, 737 and f16): positive elevator pitches nose
down, positive aileron rolls right, positive rudder yaws nose left.

Compiled kernels (:mod:`washout_sim.flight.pilot_kernel`, see :mod:`washout_sim.infra.jit`;
this module imports them at first use, so that it imports no numba): :func:`pilot_step`
runs one step of the pilot, :func:`schedule_update` and :func:`schedule_value` the target
schedule; they do the same floating-point operations in the same order as the Python this
replaced (recordings stay bit for bit the same). Targets are indexed as :data:`KEYS`.

Their flat float64 arrays are declared once, by name, as
:class:`~washout_sim.infra.layout.Layout`, and each entry kernel views its arrays once as
their records and reads and writes fields by name (``p.pitch_kp``, ``ss.start_t[key]``),
passing records to the kernels it calls (:func:`pilot_record_step` is the pilot on
records, for a kernel holding them): the pilot's input (:data:`PILOT_INPUT`), output
(:data:`PILOT_OUTPUT`), constants (:data:`PILOT_PAR`) and state (:data:`PILOT_ST`, the
schedule's :data:`SCHEDULE_ST` nested in it). A schedule of ``n`` segments adds an array
of its own, its table: ``n`` :data:`SEGMENT` records.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np

from washout_sim.flight.scenario import EXCLUSIVE, TARGET_KEYS, Scenario, Segment
from washout_sim.infra.layout import Layout
from washout_sim.maths.frames import KT

__all__ = [
    "PilotGains",
    "GAINS",
    "PilotInput",
    "Controls",
    "TargetSchedule",
    "ScriptedPilot",
    "KEYS",
    "INPUT_FIELDS",
    "PILOT_INPUT",
    "PILOT_OUTPUT",
    "PILOT_PAR",
    "PILOT_ST",
    "SCHEDULE_ST",
    "SEGMENT",
]


@dataclass(frozen=True)
class PilotGains:
    """Loop gains for one aircraft (normalised control per rad, rad/s, or m/s)."""

    pitch_kp: float = 2.0
    pitch_ki: float = 0.6
    pitch_kq: float = 0.6
    gamma_kp: float = 1.0
    gamma_ki: float = 0.3
    bank_kp: float = 1.5
    bank_ki: float = 0.5
    bank_kp_rate: float = 0.3
    heading_rate_ki: float = 0.2
    beta_k: float = 2.0
    yaw_damper: float = 0.5
    steer_k: float = 3.0
    speed_kp: float = 0.08
    speed_ki: float = 0.02
    max_bank_deg: float = 65.0


#: Gains per aircraft, tuned on the bundled scenarios.
GAINS: dict[str, PilotGains] = {
    "c172p": PilotGains(pitch_kp=3.0, pitch_kq=0.5, gamma_ki=0.1, bank_kp=3.0, bank_ki=0.2),
    # The 737's normalised elevator is about a third as effective per unit as the c172p's.
    "737": PilotGains(
        pitch_kp=8.0,
        pitch_ki=2.0,
        pitch_kq=3.0,
        gamma_kp=0.5,
        gamma_ki=0.1,
        bank_kp=1.2,
        bank_kp_rate=0.4,
        speed_kp=0.05,
    ),
    # The f16 flies fly-by-wire: stick commands load factor and roll rate, so the pitch
    # loop needs little damping and the roll loop little gain.
    "f16": PilotGains(
        pitch_kp=1.2, pitch_ki=0.8, pitch_kq=0.15, bank_kp=1.0, bank_kp_rate=0.05, speed_kp=0.03
    ),
}


@dataclass
class PilotInput:
    """What the pilot reads of the aircraft, SI units (angles rad, speeds m/s)."""

    t: float = 0.0
    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.0
    p: float = 0.0
    q: float = 0.0
    r: float = 0.0
    gamma: float = 0.0
    alpha: float = 0.0
    beta: float = 0.0
    psi_dot: float = 0.0
    airspeed: float = 0.0
    agl: float = 0.0
    on_ground: bool = False


#: The kernel's input ``s``: :class:`PilotInput`'s fields, in its order.
PILOT_INPUT = Layout("pilot input", [(f.name, ()) for f in fields(PilotInput)])
#: Fields of :class:`PilotInput`, in the order of the kernel's input array.
INPUT_FIELDS: tuple[str, ...] = PILOT_INPUT.names


@dataclass
class Controls:
    """Normalised control commands as JSBSim takes them."""

    elevator: float = 0.0
    aileron: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.0
    brake: float = 0.0


#: The kernel's output ``out``: :class:`Controls`' fields, in its order.
PILOT_OUTPUT = Layout("pilot output", [(f.name, ()) for f in fields(Controls)])

#: Target keys in kernel order (the scenario's :data:`TARGET_KEYS`).
KEYS: tuple[str, ...] = tuple(TARGET_KEYS)
_FPA, _PITCH, _BANK, _HRATE, _SPEED, _THROTTLE, _BRAKE = (
    KEYS.index(k)
    for k in (
        "flight_path_deg",
        "pitch_deg",
        "bank_deg",
        "heading_rate_deg_s",
        "airspeed_kt",
        "throttle",
        "brake",
    )
)
_N_KEYS = len(KEYS)

#: One segment of the schedule: its trigger (0 time, 1 airspeed above, 2 height below), the
#: trigger's threshold in SI (a time less 1e-9 s), ``ramp_s``, its number of targets, the
#: targets: per target its key (an index into :data:`KEYS`) and value (edge units; a
#: segment names a key at most once, unused ones zero), and (written) the time it fired.
SEGMENT = Layout(
    "segment",
    [
        ("trigger", ()),
        ("threshold", ()),
        ("ramp_s", ()),
        ("n_targets", ()),
        ("target_keys", _N_KEYS),
        ("target_values", _N_KEYS),
        ("fired_t", ()),
    ],
)
#: Schedule ``st``: the next segment and per key (in :data:`KEYS` order) its ramp: set
#: (1/0), the values it ramps from and to, the start time and the ramp's duration (s).
SCHEDULE_ST = Layout(
    "schedule st",
    [
        ("next", ()),
        ("is_set", _N_KEYS),
        ("start_value", _N_KEYS),
        ("end_value", _N_KEYS),
        ("start_t", _N_KEYS),
        ("ramp_s", _N_KEYS),
    ],
)
#: Pilot ``par``: ``dt`` (s), the :class:`PilotGains` by name, the trim controls, the
#: initial heading (rad), ``two`` = 2.0 (the exponent of ``x ** 2``: read from memory so
#: the compiler keeps the libm ``pow`` Python calls, which is not always ``x * x``), and
#: per key the key of the other mode of its axis or -1.
PILOT_PAR = Layout(
    "pilot par",
    [
        ("dt", ()),
        *((f.name, ()) for f in fields(PilotGains)),
        ("trim_elevator", ()),
        ("trim_aileron", ()),
        ("trim_rudder", ()),
        ("trim_throttle", ()),
        ("heading0_rad", ()),
        ("two", ()),
        ("partner", _N_KEYS),
    ],
)
#: Pilot ``st``: the integrators of pitch, flight path, bank, heading rate and speed, the
#: last controls (:data:`PILOT_OUTPUT`), the segment fired in the last step or -1, and the
#: schedule's state (:data:`SCHEDULE_ST`).
PILOT_ST = Layout(
    "pilot st",
    [
        ("i_pitch", ()),
        ("i_flight_path", ()),
        ("i_bank", ()),
        ("i_heading_rate", ()),
        ("i_speed", ()),
        ("last_controls", PILOT_OUTPUT),
        ("fired", ()),
        ("schedule", SCHEDULE_ST),
    ],
)

# The records the kernels view their flat arrays as (bound once: a compile-time type).
PILOT_INPUT_RECORD = PILOT_INPUT.record_dtype
PILOT_OUTPUT_RECORD = PILOT_OUTPUT.record_dtype
PILOT_PAR_RECORD = PILOT_PAR.record_dtype
PILOT_ST_RECORD = PILOT_ST.record_dtype
SCHEDULE_ST_RECORD = SCHEDULE_ST.record_dtype
SEGMENT_RECORD = SEGMENT.record_dtype
_SEGMENT_SIZE = SEGMENT.size  # a segment table holds whole records
_TRIGGER_TIME, _TRIGGER_AIRSPEED, _TRIGGER_AGL = 0, 1, 2  # the values of SEGMENT's trigger


def _partners() -> np.ndarray:
    partner = np.full(_N_KEYS, -1.0)
    for a, b in EXCLUSIVE:
        partner[KEYS.index(a)], partner[KEYS.index(b)] = KEYS.index(b), KEYS.index(a)
    return partner


class TargetSchedule:
    """Pilot targets over time from a scenario's segments (steps and linear ramps).

    Segments fire in order: each one's trigger (time, airspeed above, height below) is only
    checked once the previous segment has fired. When a segment fires, each target it names
    ramps from its current value to the new one over ``ramp_s``; a target of a new mode for
    an axis ramps from the aircraft's current value and clears the axis's other mode.

    The state lives in :attr:`st` (module docstring), which :class:`ScriptedPilot` steps in
    its compiled kernel; the methods here read and step the same arrays.

    Parameters
    ----------
    segments : tuple of Segment
    initial : dict
        Targets set from the start, key -> value (edge units).

    Attributes
    ----------
    table : numpy.ndarray, shape ``(len(segments) * SEGMENT.size,)``
        The segments as :data:`SEGMENT` records (with the time each fired, those before
        :attr:`next`).
    st : numpy.ndarray, shape ``(SCHEDULE_ST.size,)``
        The state (:data:`SCHEDULE_ST`).
    """

    def __init__(self, segments: tuple[Segment, ...], initial: dict[str, float]) -> None:
        self.segments = segments
        n = len(segments)
        self.table = np.zeros(n * SEGMENT.size)
        records = self._records()
        for rec, seg in zip(records, segments, strict=True):
            if len(seg.targets) > _N_KEYS:
                raise ValueError(f"a segment names at most {_N_KEYS} targets, one per key")
            if seg.at_s is not None:
                rec["trigger"], rec["threshold"] = _TRIGGER_TIME, seg.at_s - 1e-9
            elif seg.airspeed_above_kt is not None:
                rec["trigger"], rec["threshold"] = _TRIGGER_AIRSPEED, seg.airspeed_above_kt * KT
            else:
                rec["trigger"], rec["threshold"] = _TRIGGER_AGL, seg.agl_below_ft * 0.3048
            rec["ramp_s"], rec["n_targets"] = seg.ramp_s, len(seg.targets)
            for i, (key, v) in enumerate(seg.targets):
                rec["target_keys"][i], rec["target_values"][i] = KEYS.index(key), v
        self.st = SCHEDULE_ST.zeros()
        ss = SCHEDULE_ST.view(self.st)
        for key, v in initial.items():
            i = KEYS.index(key)
            ss["is_set"][i], ss["start_value"][i], ss["end_value"][i] = 1.0, v, v
        self._partner = _partners()

    def _records(self) -> np.ndarray:
        return SEGMENT.rows(self.table.reshape(len(self.segments), SEGMENT.size))

    def _state(self) -> np.void:
        return SCHEDULE_ST.view(self.st)

    @property
    def next(self) -> int:
        """Index of the next segment to fire."""
        return int(self._state()["next"])

    @property
    def fired(self) -> list[tuple[int, float]]:
        """The segments fired so far, (index, time)."""
        records = self._records()
        return [(j, float(records[j]["fired_t"])) for j in range(self.next)]

    @property
    def ramps(self) -> dict[str, tuple[float, float, float, float]]:
        """Targets set, key -> (start value, end value, start time, ramp duration)."""
        ss, out = self._state(), {}
        for i, key in enumerate(KEYS):
            if ss["is_set"][i] != 0.0:
                names = ("start_value", "end_value", "start_t", "ramp_s")
                out[key] = tuple(float(ss[n][i]) for n in names)
        return out

    def targets(self, t: float) -> dict[str, float]:
        """All targets set at time ``t``, key -> value (the same values as :meth:`value`)."""
        return {k: self.value(k, t) for k in self.ramps}

    def value(self, key: str, t: float) -> float | None:
        """The target for ``key`` at time ``t`` (``None`` if never set)."""
        if key not in KEYS:
            return None
        i = KEYS.index(key)
        if self._state()["is_set"][i] == 0.0:
            return None
        from washout_sim.flight.pilot_kernel import schedule_value

        return float(schedule_value(self.st, i, t))

    def update(self, s: PilotInput, throttle: float = 0.0) -> int | None:
        """Fire the next segment if its trigger holds; return its index if it fired."""
        from washout_sim.flight.pilot_kernel import schedule_update

        inp = np.array(astuple(s), dtype=float)
        idx = schedule_update(self.table, self.st, self._partner, inp, throttle)
        return None if idx < 0 else int(idx)


class ScriptedPilot:
    """Closed-loop pilot for one scenario (the loops in the module docstring).

    Parameters
    ----------
    scenario : Scenario
    dt : float
        Loop step, s.
    trim : Controls
        Controls at the trimmed initial state (the loops act around them).
    par, st : numpy.ndarray, optional
        Memory for :attr:`par` and :attr:`st` (a part of a larger stage's buffers, as the
        flight's); new buffers if omitted.

    Attributes
    ----------
    par, st : numpy.ndarray
        The kernel's constants and state (:data:`PILOT_PAR`, :data:`PILOT_ST`).
    schedule : TargetSchedule
        Its ``st`` is a view into this pilot's; the kernel takes its ``table`` too.
    """

    def __init__(
        self,
        scenario: Scenario,
        dt: float,
        trim: Controls,
        par: np.ndarray | None = None,
        st: np.ndarray | None = None,
    ) -> None:
        self.g = GAINS.get(scenario.aircraft, PilotGains())
        self.dt = dt
        self.trim = trim
        self.heading0 = math.radians(scenario.initial.heading_deg)
        init = {
            "flight_path_deg": scenario.initial.flight_path_deg,
            "bank_deg": 0.0,
        }
        if scenario.initial.on_ground:
            init = {"pitch_deg": 0.0, "throttle": trim.throttle, "brake": 0.0}
        else:
            init["airspeed_kt"] = scenario.initial.airspeed_kt
        sched = TargetSchedule(scenario.segments, init)
        self.par = PILOT_PAR.own(par)
        h = PILOT_PAR.view(self.par)
        h["dt"] = dt
        for f in fields(PilotGains):
            h[f.name] = getattr(self.g, f.name)
        h["trim_elevator"], h["trim_aileron"] = trim.elevator, trim.aileron
        h["trim_rudder"], h["trim_throttle"] = trim.rudder, trim.throttle
        h["heading0_rad"] = self.heading0
        h["two"] = 2.0
        h["partner"] = _partners()
        self.st = PILOT_ST.own(st)
        self.st[:] = 0.0  # the integrators start at zero
        s = PILOT_ST.record(self.st)[0]
        s.last_controls.throttle = trim.throttle
        s.fired = -1.0
        PILOT_ST.part(self.st, "schedule")[:] = sched.st
        sched.st = PILOT_ST.part(self.st, "schedule")
        self.schedule = sched
        self._in = PILOT_INPUT.zeros()
        self._out = PILOT_OUTPUT.zeros()

    @property
    def fired(self) -> int | None:
        """Index of the segment that fired in the last step, if one did."""
        j = int(PILOT_ST.view(self.st)["fired"])
        return None if j < 0 else j

    @property
    def out(self) -> Controls:
        """The controls of the last step."""
        return Controls(*PILOT_ST.part(self.st, "last_controls").tolist())

    def step(self, s: PilotInput) -> Controls:
        """Compute the controls for this step from the aircraft state ``s``."""
        from washout_sim.flight.pilot_kernel import pilot_step

        self._in[:] = astuple(s)
        sched = self.schedule
        pilot_step(self.par, self.st, sched.table, self._in, self._out)
        return Controls(*self._out.tolist())
