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

Compiled kernels (see :mod:`washout_sim.infra.jit`): :func:`pilot_step` ``(par, st, s, out)``
runs one step of the pilot, :func:`schedule_update` and :func:`schedule_value` the target
schedule; they do the same floating-point operations in the same order as the Python this
replaced (recordings stay bit for bit the same). Targets are indexed as :data:`KEYS`.

Their flat float64 arrays are declared once, by name, as :class:`~washout_sim.infra.layout.Layout`
(the kernels read the offsets as compile-time constants): the pilot's input ``s``
(:data:`PILOT_INPUT`) and output ``out`` (:data:`PILOT_OUTPUT`); its ``par`` is
:data:`PILOT_PAR` followed by the schedule's ``par``, its ``st`` :data:`PILOT_ST` followed by
the schedule's ``st``. A schedule of ``n`` segments of at most ``m`` targets has ``par`` =
:data:`SCHEDULE_PAR`, then per segment a :data:`SEGMENT` and ``m`` :data:`TARGET` records;
``st`` = :data:`SCHEDULE_ST`, then per segment the time it fired.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np

from washout_sim.flight.scenario import EXCLUSIVE, TARGET_KEYS, Scenario, Segment
from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout
from washout_sim.maths.frames import KT, G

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
    "SCHEDULE_PAR",
    "SCHEDULE_ST",
    "SEGMENT",
    "TARGET",
    "RAMP",
    "pilot_step",
    "schedule_update",
    "schedule_value",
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

#: Schedule ``par``; then per segment (``segment_size`` values each) a :data:`SEGMENT`
#: followed by its :data:`TARGET` records (as many as the longest segment has, unused ones
#: zero).
SCHEDULE_PAR = Layout("schedule par", [("n_segments", ()), ("segment_size", ())])
#: One segment of the schedule's ``par``: its trigger (0 time, 1 airspeed above, 2 height
#: below), the trigger's threshold in SI (a time less 1e-9 s), ``ramp_s`` and its number
#: of targets.
SEGMENT = Layout("segment", [("trigger", ()), ("threshold", ()), ("ramp_s", ()), ("n_targets", ())])
#: One target of a segment: the key (an index into :data:`KEYS`) and the value (edge units).
TARGET = Layout("target", [("key", ()), ("value", ())])
#: The ramp of one key in the schedule's ``st``: set (1/0), the values it ramps from and
#: to, the start time and the ramp's duration (s).
RAMP = Layout(
    "ramp", [("set", ()), ("start_value", ()), ("end_value", ()), ("start_t", ()), ("ramp_s", ())]
)
#: Schedule ``st``: the next segment and a :data:`RAMP` per key; then per segment the
#: time it fired.
SCHEDULE_ST = Layout("schedule st", [("next", ()), ("ramps", (_N_KEYS, RAMP.size))])
#: Pilot ``par``, then the schedule's ``par``: ``dt`` (s), the :class:`PilotGains` by name,
#: the trim controls, the initial heading (rad), ``two`` = 2.0 (the exponent of ``x ** 2``:
#: read from memory so the compiler keeps the libm ``pow`` Python calls, which is not
#: always ``x * x``), and per key the key of the other mode of its axis or -1.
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
#: Pilot ``st``, then the schedule's ``st``: the integrators of pitch, flight path, bank,
#: heading rate and speed, the last controls (:data:`PILOT_OUTPUT`) and the segment fired
#: in the last step or -1.
PILOT_ST = Layout(
    "pilot st",
    [
        ("i_pitch", ()),
        ("i_flight_path", ()),
        ("i_bank", ()),
        ("i_heading_rate", ()),
        ("i_speed", ()),
        ("last_controls", PILOT_OUTPUT.size),
        ("fired", ()),
    ],
)

# Offsets the kernels read (compile-time constants), all from the layouts above.
_IN = {name: PILOT_INPUT.at(name) for name in INPUT_FIELDS}
_T, _PHI, _THETA, _PSI, _P, _Q, _R = (_IN[n] for n in ("t", "phi", "theta", "psi", "p", "q", "r"))
_GAMMA, _ALPHA, _BETA, _PSI_DOT = (_IN[n] for n in ("gamma", "alpha", "beta", "psi_dot"))
_V, _AGL, _ON_GROUND = _IN["airspeed"], _IN["agl"], _IN["on_ground"]
_OUT_ELEVATOR, _OUT_AILERON, _OUT_RUDDER, _OUT_THROTTLE, _OUT_BRAKE = (
    PILOT_OUTPUT.at(n) for n in ("elevator", "aileron", "rudder", "throttle", "brake")
)
_N_OUT = PILOT_OUTPUT.size
# Schedule par / st:
_N_SEG, _SEG_SIZE, _SEG0 = (
    SCHEDULE_PAR.at("n_segments"),
    SCHEDULE_PAR.at("segment_size"),
    SCHEDULE_PAR.size,
)
_SEG_TRIGGER, _SEG_THRESHOLD, _SEG_RAMP, _SEG_COUNT = (
    SEGMENT.at(n) for n in ("trigger", "threshold", "ramp_s", "n_targets")
)
_SEG_TARGETS, _TARGET_SIZE = SEGMENT.size, TARGET.size
_TARGET_KEY, _TARGET_VALUE = TARGET.at("key"), TARGET.at("value")
_NEXT, _RAMP0, _RAMP_SIZE = SCHEDULE_ST.at("next"), SCHEDULE_ST.at("ramps"), RAMP.size
_RAMP_SET, _RAMP_V0, _RAMP_V1, _RAMP_T0, _RAMP_DUR = (
    RAMP.at(n) for n in ("set", "start_value", "end_value", "start_t", "ramp_s")
)
_FIRED_T = SCHEDULE_ST.size
_TRIGGER_TIME, _TRIGGER_AIRSPEED, _TRIGGER_AGL = 0, 1, 2  # the values of SEGMENT's trigger
# Pilot par / st:
_PAR = {name: PILOT_PAR.at(name) for name in PILOT_PAR.names}
_DT, _HEADING0, _TWO, _PARTNER = (_PAR[n] for n in ("dt", "heading0_rad", "two", "partner"))
_TRIM_ELEVATOR, _TRIM_RUDDER, _TRIM_THROTTLE = (
    _PAR[n] for n in ("trim_elevator", "trim_rudder", "trim_throttle")
)
_PITCH_KP, _PITCH_KI, _PITCH_KQ = (_PAR[n] for n in ("pitch_kp", "pitch_ki", "pitch_kq"))
_GAMMA_KP, _GAMMA_KI = _PAR["gamma_kp"], _PAR["gamma_ki"]
_BANK_KP, _BANK_KI, _BANK_KP_RATE = (_PAR[n] for n in ("bank_kp", "bank_ki", "bank_kp_rate"))
_HEADING_RATE_KI, _BETA_K, _YAW_DAMPER = (
    _PAR[n] for n in ("heading_rate_ki", "beta_k", "yaw_damper")
)
_STEER_K, _SPEED_KP, _SPEED_KI = (_PAR[n] for n in ("steer_k", "speed_kp", "speed_ki"))
_MAX_BANK_DEG = _PAR["max_bank_deg"]
_P_SCHED = PILOT_PAR.size
_I_PITCH, _I_GAMMA, _I_BANK, _I_HRATE, _I_SPEED = (
    PILOT_ST.at(n) for n in ("i_pitch", "i_flight_path", "i_bank", "i_heading_rate", "i_speed")
)
_LAST, _FIRED, _S_SCHED = PILOT_ST.at("last_controls"), PILOT_ST.at("fired"), PILOT_ST.size


@njit
def _clip(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


@njit
def _max(a, b):
    # Python's max(a, b): a unless b is greater.
    return b if b > a else a


@njit
def _or_zero(x):
    # Python's ``x or 0.0``: zero of either sign is falsy.
    return x if x != 0.0 else 0.0


@njit
def _remainder(x, y):
    """``math.remainder`` for finite ``x`` and ``y > 0``: CPython's algorithm (exact)."""
    absx = abs(x)
    absy = abs(y)
    m = absx % absy  # both positive: fmod
    c = absy - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        r = m - 2.0 * ((0.5 * (absx - m)) % absy)
    return math.copysign(1.0, x) * r


@njit
def _is_set(st, key):
    # Whether the schedule's ``st`` has a target for ``key``.
    return st[_RAMP0 + _RAMP_SIZE * key + _RAMP_SET] != 0.0


@njit
def schedule_value(par, st, key, t):
    """The target of ``key`` (an index into :data:`KEYS`, which must be set) at ``t``."""
    j = _RAMP0 + _RAMP_SIZE * key
    v0, v1, t0, dur = st[j + _RAMP_V0], st[j + _RAMP_V1], st[j + _RAMP_T0], st[j + _RAMP_DUR]
    if dur <= 0.0 or t >= t0 + dur:
        return v1
    return v0 + (v1 - v0) * (t - t0) / dur


@njit
def schedule_update(par, st, partner, s, throttle):
    """Fire the next segment if its trigger holds (see :class:`TargetSchedule`).

    Parameters
    ----------
    par, st : numpy.ndarray
        The schedule's constants and state (module docstring).
    partner : numpy.ndarray, shape ``(len(KEYS),)``
        Per key, the other mode of its axis, or -1.
    s : numpy.ndarray, shape ``(PILOT_INPUT.size,)``
        Pilot input (:data:`PILOT_INPUT`).
    throttle : float
        The last throttle command (where a new throttle target ramps from).

    Returns
    -------
    int
        The segment that fired, or -1.
    """
    idx = int(st[_NEXT])
    if idx >= int(par[_N_SEG]):
        return -1
    seg = _SEG0 + int(par[_SEG_SIZE]) * idx
    kind, threshold = par[seg + _SEG_TRIGGER], par[seg + _SEG_THRESHOLD]
    t = s[_T]
    if kind == _TRIGGER_TIME:
        hit = t >= threshold
    elif kind == _TRIGGER_AIRSPEED:
        hit = s[_V] >= threshold
    else:
        hit = s[_AGL] <= threshold
    if not hit:
        return -1
    for n in range(int(par[seg + _SEG_COUNT])):
        target = seg + _SEG_TARGETS + _TARGET_SIZE * n
        key = int(par[target + _TARGET_KEY])
        j = _RAMP0 + _RAMP_SIZE * key
        if _is_set(st, key):
            cur = schedule_value(par, st, key, t)
        elif key == _FPA:  # a new mode for this axis ramps from where the aircraft is
            cur = math.degrees(s[_GAMMA])
        elif key == _PITCH:
            cur = math.degrees(s[_THETA])
        elif key == _BANK:
            cur = math.degrees(s[_PHI])
        elif key == _HRATE:
            cur = math.degrees(s[_PSI_DOT])
        elif key == _SPEED:
            cur = s[_V] / KT
        elif key == _THROTTLE:
            cur = throttle
        else:
            cur = 0.0
        other = int(partner[key])
        if other >= 0:  # choosing one mode of an axis clears the other
            st[_RAMP0 + _RAMP_SIZE * other + _RAMP_SET] = 0.0
        st[j + _RAMP_SET] = 1.0
        st[j + _RAMP_V0] = cur
        st[j + _RAMP_V1] = par[target + _TARGET_VALUE]
        st[j + _RAMP_T0] = t
        st[j + _RAMP_DUR] = par[seg + _SEG_RAMP]
    st[_FIRED_T + idx] = t
    st[_NEXT] = idx + 1
    return idx


@njit
def pilot_step(par, st, s, out):
    """One step of the :class:`ScriptedPilot` (see the module docstring for the arrays).

    Parameters
    ----------
    par, st : numpy.ndarray
        The pilot's constants and state.
    s : numpy.ndarray, shape ``(PILOT_INPUT.size,)``
        Pilot input (:data:`PILOT_INPUT`).
    out : numpy.ndarray, shape ``(PILOT_OUTPUT.size,)``
        Written: the controls (:data:`PILOT_OUTPUT`).

    Returns
    -------
    int
        The segment that fired this step, or -1.
    """
    spar = par[_P_SCHED:]
    sst = st[_S_SCHED:]
    dt, two = par[_DT], par[_TWO]
    t, phi, theta, airspeed = s[_T], s[_PHI], s[_THETA], s[_V]
    fired = schedule_update(
        spar, sst, par[_PARTNER : _PARTNER + _N_KEYS], s, st[_LAST + _OUT_THROTTLE]
    )
    st[_FIRED] = fired

    # Pitch command: pitch hold, or flight-path hold with an integral trim.
    if _is_set(sst, _PITCH):
        theta_cmd = math.radians(schedule_value(spar, sst, _PITCH, t))
    else:
        g_set = _is_set(sst, _FPA)
        gamma_cmd = math.radians(_or_zero(schedule_value(spar, sst, _FPA, t)) if g_set else 0.0)
        e = gamma_cmd - s[_GAMMA]
        st[_I_GAMMA] = _clip(st[_I_GAMMA] + par[_GAMMA_KI] * e * dt, -0.3, 0.3)
        theta_cmd = gamma_cmd + s[_ALPHA] * math.cos(phi) + par[_GAMMA_KP] * e + st[_I_GAMMA]

    # Pitch: elevator positive = nose down, so the nose-up demand is subtracted.
    e = theta_cmd - theta
    # Damp pitch rate about what a steady level turn needs, so the damper does not
    # fight the turn (q_turn = g sin(phi) tan(phi) / V).
    cphi = _max(math.cos(phi), 0.2)
    q_turn = G * math.sin(phi) ** two / cphi / _max(airspeed, 1.0)
    demand = par[_PITCH_KP] * e + st[_I_PITCH] - par[_PITCH_KQ] * (s[_Q] - q_turn)
    elev = par[_TRIM_ELEVATOR] - demand
    if -1.0 < elev < 1.0 or (elev >= 1.0) == (e > 0):
        st[_I_PITCH] = _clip(st[_I_PITCH] + par[_PITCH_KI] * e * dt, -1.0, 1.0)
    out[_OUT_ELEVATOR] = _clip(elev, -1.0, 1.0)

    # Roll and yaw.
    if s[_ON_GROUND] != 0.0:
        out[_OUT_AILERON] = 0.0
        head_err = _remainder(par[_HEADING0] - s[_PSI], math.tau)
        out[_OUT_RUDDER] = _clip(-par[_STEER_K] * head_err + par[_YAW_DAMPER] * s[_R], -1.0, 1.0)
        st[_I_BANK] = 0.0
    else:
        lim = math.radians(par[_MAX_BANK_DEG])
        if not _is_set(sst, _HRATE):
            b_set = _is_set(sst, _BANK)
            bank = _or_zero(schedule_value(spar, sst, _BANK, t)) if b_set else 0.0
            phi_cmd = _clip(math.radians(bank), -lim, lim)
        else:  # heading-rate hold: coordinated-turn feed-forward plus an integral trim
            w_cmd = math.radians(schedule_value(spar, sst, _HRATE, t))
            ff = math.atan(w_cmd * _max(airspeed, 1.0) / G)
            e_w = w_cmd - s[_PSI_DOT]
            cmd = ff + st[_I_HRATE]
            if not (abs(cmd) >= lim and e_w * cmd > 0):  # anti-windup at the bank limit
                i_h = st[_I_HRATE] + par[_HEADING_RATE_KI] * e_w * dt
                st[_I_HRATE] = _clip(i_h, -0.5, 0.5)
            phi_cmd = _clip(ff + st[_I_HRATE], -lim, lim)
        e_phi = phi_cmd - phi
        ail = par[_BANK_KP] * e_phi + st[_I_BANK] - par[_BANK_KP_RATE] * s[_P]
        if abs(ail) < 1.0:
            st[_I_BANK] = _clip(st[_I_BANK] + par[_BANK_KI] * e_phi * dt, -0.3, 0.3)
        out[_OUT_AILERON] = _clip(ail, -1.0, 1.0)
        # Rudder positive = nose left and raises sideslip: oppose beta, damp yaw rate
        # about its steady-turn value.
        r_turn = G * math.sin(phi) * math.cos(theta) / _max(airspeed, 1.0)
        rud = par[_TRIM_RUDDER] + par[_BETA_K] * -s[_BETA] + par[_YAW_DAMPER] * (s[_R] - r_turn)
        out[_OUT_RUDDER] = _clip(rud, -1.0, 1.0)

    # Speed: a fixed throttle, or airspeed hold.
    if _is_set(sst, _THROTTLE):
        out[_OUT_THROTTLE] = schedule_value(spar, sst, _THROTTLE, t)
    else:
        v_set = _is_set(sst, _SPEED)
        v_cmd = (_or_zero(schedule_value(spar, sst, _SPEED, t)) if v_set else 0.0) * KT
        e_v = v_cmd - airspeed
        u = par[_TRIM_THROTTLE] + par[_SPEED_KP] * e_v + st[_I_SPEED]
        if 0.0 < u < 1.0 or (u >= 1.0) != (e_v > 0):
            st[_I_SPEED] = _clip(st[_I_SPEED] + par[_SPEED_KI] * e_v * dt, -1.0, 1.0)
        out[_OUT_THROTTLE] = _clip(u, 0.0, 1.0)
    brake_set = _is_set(sst, _BRAKE)
    out[_OUT_BRAKE] = _or_zero(schedule_value(spar, sst, _BRAKE, t)) if brake_set else 0.0
    for i in range(_N_OUT):
        st[_LAST + i] = out[i]
    return fired


def _partners() -> np.ndarray:
    partner = np.full(_N_KEYS, -1.0)
    for a, b in EXCLUSIVE:
        partner[KEYS.index(a)], partner[KEYS.index(b)] = KEYS.index(b), KEYS.index(a)
    return partner


def _head(layout: Layout, flat: np.ndarray) -> np.void:
    """Named views of the ``layout`` record that ``flat`` (a longer buffer) starts with."""
    return layout.view(flat[: layout.size])


def _ramps(st: np.ndarray) -> np.ndarray:
    """Named views of the :data:`RAMP` of each key (rows in :data:`KEYS` order) in a
    schedule's ``st``."""
    return RAMP.rows(_head(SCHEDULE_ST, st)["ramps"])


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
    par, st : numpy.ndarray
    """

    def __init__(self, segments: tuple[Segment, ...], initial: dict[str, float]) -> None:
        self.segments = segments
        n = len(segments)
        m = max((len(seg.targets) for seg in segments), default=0)
        size = SEGMENT.size + TARGET.size * m
        par = np.zeros(SCHEDULE_PAR.size + size * n)
        head = _head(SCHEDULE_PAR, par)
        head["n_segments"], head["segment_size"] = n, size
        records = par[SCHEDULE_PAR.size :].reshape(n, size)
        for j, seg in enumerate(segments):
            rec = SEGMENT.view(records[j, : SEGMENT.size])
            if seg.at_s is not None:
                rec["trigger"], rec["threshold"] = _TRIGGER_TIME, seg.at_s - 1e-9
            elif seg.airspeed_above_kt is not None:
                rec["trigger"], rec["threshold"] = _TRIGGER_AIRSPEED, seg.airspeed_above_kt * KT
            else:
                rec["trigger"], rec["threshold"] = _TRIGGER_AGL, seg.agl_below_ft * 0.3048
            rec["ramp_s"], rec["n_targets"] = seg.ramp_s, len(seg.targets)
            targets = TARGET.rows(records[j, SEGMENT.size :].reshape(m, TARGET.size))
            for i, (key, v) in enumerate(seg.targets):
                targets[i]["key"], targets[i]["value"] = KEYS.index(key), v
        st = np.zeros(SCHEDULE_ST.size + n)
        ramps = _ramps(st)
        for key, v in initial.items():
            ramp = ramps[KEYS.index(key)]
            ramp["set"], ramp["start_value"], ramp["end_value"] = 1.0, v, v
        self.par, self.st = par, st
        self._partner = _partners()

    @property
    def next(self) -> int:
        """Index of the next segment to fire."""
        return int(_head(SCHEDULE_ST, self.st)["next"])

    @property
    def fired(self) -> list[tuple[int, float]]:
        """The segments fired so far, (index, time)."""
        return [(j, float(self.st[_FIRED_T + j])) for j in range(self.next)]

    @property
    def ramps(self) -> dict[str, tuple[float, float, float, float]]:
        """Targets set, key -> (start value, end value, start time, ramp duration)."""
        out = {}
        for key, ramp in zip(KEYS, _ramps(self.st), strict=True):
            if ramp["set"] != 0.0:
                names = ("start_value", "end_value", "start_t", "ramp_s")
                out[key] = tuple(float(ramp[n]) for n in names)
        return out

    def targets(self, t: float) -> dict[str, float]:
        """All targets set at time ``t``, key -> value (the same values as :meth:`value`)."""
        return {k: self.value(k, t) for k in self.ramps}

    def value(self, key: str, t: float) -> float | None:
        """The target for ``key`` at time ``t`` (``None`` if never set)."""
        if key not in KEYS:
            return None
        i = KEYS.index(key)
        if _ramps(self.st)[i]["set"] == 0.0:
            return None
        return float(schedule_value(self.par, self.st, i, t))

    def update(self, s: PilotInput, throttle: float = 0.0) -> int | None:
        """Fire the next segment if its trigger holds; return its index if it fired."""
        inp = np.array(astuple(s), dtype=float)
        idx = schedule_update(self.par, self.st, self._partner, inp, throttle)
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

    Attributes
    ----------
    par, st : numpy.ndarray
        The kernel's constants and state (:data:`PILOT_PAR`, :data:`PILOT_ST`, each followed
        by the schedule's).
    schedule : TargetSchedule
        Its ``par`` and ``st`` are views into this pilot's.
    """

    def __init__(self, scenario: Scenario, dt: float, trim: Controls) -> None:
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
        head = PILOT_PAR.zeros()
        h = PILOT_PAR.view(head)
        h["dt"] = dt
        for f in fields(PilotGains):
            h[f.name] = getattr(self.g, f.name)
        h["trim_elevator"], h["trim_aileron"] = trim.elevator, trim.aileron
        h["trim_rudder"], h["trim_throttle"] = trim.rudder, trim.throttle
        h["heading0_rad"] = self.heading0
        h["two"] = 2.0
        h["partner"] = _partners()
        self.par = np.concatenate([head, sched.par])
        self.st = np.concatenate([PILOT_ST.zeros(), sched.st])
        s = _head(PILOT_ST, self.st)
        PILOT_OUTPUT.view(s["last_controls"])["throttle"] = trim.throttle
        s["fired"] = -1.0
        sched.par, sched.st = self.par[PILOT_PAR.size :], self.st[PILOT_ST.size :]
        self.schedule = sched
        self._in = PILOT_INPUT.zeros()
        self._out = PILOT_OUTPUT.zeros()

    @property
    def fired(self) -> int | None:
        """Index of the segment that fired in the last step, if one did."""
        j = int(_head(PILOT_ST, self.st)["fired"])
        return None if j < 0 else j

    @property
    def out(self) -> Controls:
        """The controls of the last step."""
        return Controls(*_head(PILOT_ST, self.st)["last_controls"].tolist())

    def step(self, s: PilotInput) -> Controls:
        """Compute the controls for this step from the aircraft state ``s``."""
        self._in[:] = astuple(s)
        pilot_step(self.par, self.st, self._in, self._out)
        return Controls(*self._out.tolist())
