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

Compiled kernels (see :mod:`washout_sim._jit`): :func:`pilot_step` ``(par, st, s, out)``
runs one step of the pilot, :func:`schedule_update` and :func:`schedule_value` the target
schedule; they do the same floating-point operations in the same order as the Python this
replaced (recordings stay bit for bit the same). Targets are indexed as :data:`KEYS`.

Schedule ``par`` (``2 + n (4 + 2 m)`` for ``n`` segments of at most ``m`` targets): ``[0]
n``, ``[1] 4 + 2 m``, then per segment ``[0]`` trigger (0 time, 1 airspeed above, 2 height
below), ``[1]`` its threshold in SI (time less 1e-9 s), ``[2] ramp_s``, ``[3]`` its number
of targets, ``[4:]`` (key, value) pairs in the segment's order (values in edge units).

Schedule ``st`` (``36 + n``): ``[0]`` next segment, then per key ``[1 + 5 i:]`` set (1/0),
start value, end value, start time, ramp duration; ``[36 + j]`` the time segment ``j``
fired.

Pilot ``par`` (``29 +`` schedule ``par``): ``[0] dt``, ``[1:16]`` the :class:`PilotGains` in
field order, ``[16:20]`` trim elevator, aileron, rudder, throttle, ``[20]`` initial
heading (rad), ``[21]`` 2.0 (the exponent of ``x ** 2``: read from memory so the compiler
keeps the libm ``pow`` Python calls, which is not always ``x * x``), ``[22:29]`` per key the
key of the other mode of its axis or -1, ``[29:]`` the schedule's ``par``.

Pilot ``st`` (``12 +`` schedule ``st``): ``[0:5]`` integrators pitch, flight path, bank,
heading rate, speed; ``[5:10]`` the last controls (elevator, aileron, rudder, throttle,
brake); ``[10]`` the segment fired in the last step or -1; ``[11]`` unused; ``[12:]`` the
schedule's ``st``.

Pilot input ``s`` (14, :data:`INPUT_FIELDS`): t, phi, theta, psi, p, q, r, gamma, alpha,
beta, psi_dot, airspeed, agl, on_ground (1/0); ``out`` (5): elevator, aileron, rudder,
throttle, brake.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np

from washout_sim._jit import njit
from washout_sim.flight.scenario import EXCLUSIVE, TARGET_KEYS, Scenario, Segment
from washout_sim.frames import KT, G

__all__ = [
    "PilotGains",
    "GAINS",
    "PilotInput",
    "Controls",
    "TargetSchedule",
    "ScriptedPilot",
    "KEYS",
    "INPUT_FIELDS",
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


#: Fields of :class:`PilotInput`, in the order of the kernel's input array.
INPUT_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(PilotInput))


@dataclass
class Controls:
    """Normalised control commands as JSBSim takes them."""

    elevator: float = 0.0
    aileron: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.0
    brake: float = 0.0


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
_IN = {name: i for i, name in enumerate(INPUT_FIELDS)}
_T, _PHI, _THETA, _PSI, _P, _Q, _R = (_IN[n] for n in ("t", "phi", "theta", "psi", "p", "q", "r"))
_GAMMA, _ALPHA, _BETA, _PSI_DOT = (_IN[n] for n in ("gamma", "alpha", "beta", "psi_dot"))
_V, _AGL, _ON_GROUND = _IN["airspeed"], _IN["agl"], _IN["on_ground"]

# Offsets (module docstring). Schedule par / st:
_N_SEG, _SEG_SIZE, _SEG0 = 0, 1, 2
_SEG_TRIGGER, _SEG_THRESHOLD, _SEG_RAMP, _SEG_COUNT, _SEG_TARGETS = 0, 1, 2, 3, 4
_NEXT, _RAMP0, _RAMP_SIZE = 0, 1, 5
_FIRED_T = _RAMP0 + _RAMP_SIZE * _N_KEYS
_TRIGGER_TIME, _TRIGGER_AIRSPEED, _TRIGGER_AGL = 0, 1, 2
# Pilot par / st:
_DT, _GAINS, _TRIM, _HEADING0, _TWO, _PARTNER, _P_SCHED = 0, 1, 16, 20, 21, 22, 29
(
    _PITCH_KP,
    _PITCH_KI,
    _PITCH_KQ,
    _GAMMA_KP,
    _GAMMA_KI,
    _BANK_KP,
    _BANK_KI,
    _BANK_KP_RATE,
    _HEADING_RATE_KI,
    _BETA_K,
    _YAW_DAMPER,
    _STEER_K,
    _SPEED_KP,
    _SPEED_KI,
    _MAX_BANK_DEG,
) = range(_GAINS, _GAINS + 15)
_I_PITCH, _I_GAMMA, _I_BANK, _I_HRATE, _I_SPEED, _OUT, _FIRED, _S_SCHED = 0, 1, 2, 3, 4, 5, 10, 12
assert len(fields(PilotGains)) == 15 and _TRIM == _GAINS + 15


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
def schedule_value(par, st, key, t):
    """The target of ``key`` (an index into :data:`KEYS`, which must be set) at ``t``."""
    j = _RAMP0 + _RAMP_SIZE * key
    v0, v1, t0, dur = st[j + 1], st[j + 2], st[j + 3], st[j + 4]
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
    s : numpy.ndarray, shape ``(14,)``
        Pilot input (:data:`INPUT_FIELDS`).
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
        key = int(par[seg + _SEG_TARGETS + 2 * n])
        j = _RAMP0 + _RAMP_SIZE * key
        if st[j] != 0.0:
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
            st[_RAMP0 + _RAMP_SIZE * other] = 0.0
        st[j] = 1.0
        st[j + 1] = cur
        st[j + 2] = par[seg + _SEG_TARGETS + 2 * n + 1]
        st[j + 3] = t
        st[j + 4] = par[seg + _SEG_RAMP]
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
    s : numpy.ndarray, shape ``(14,)``
        Pilot input (:data:`INPUT_FIELDS`).
    out : numpy.ndarray, shape ``(5,)``
        Written: elevator, aileron, rudder, throttle, brake.

    Returns
    -------
    int
        The segment that fired this step, or -1.
    """
    spar = par[_P_SCHED:]
    sst = st[_S_SCHED:]
    dt, two = par[_DT], par[_TWO]
    t, phi, theta, airspeed = s[_T], s[_PHI], s[_THETA], s[_V]
    fired = schedule_update(spar, sst, par[_PARTNER : _PARTNER + _N_KEYS], s, st[_OUT + 3])
    st[_FIRED] = fired

    # Pitch command: pitch hold, or flight-path hold with an integral trim.
    if sst[_RAMP0 + _RAMP_SIZE * _PITCH] != 0.0:
        theta_cmd = math.radians(schedule_value(spar, sst, _PITCH, t))
    else:
        g_set = sst[_RAMP0 + _RAMP_SIZE * _FPA] != 0.0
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
    elev = par[_TRIM] - demand
    if -1.0 < elev < 1.0 or (elev >= 1.0) == (e > 0):
        st[_I_PITCH] = _clip(st[_I_PITCH] + par[_PITCH_KI] * e * dt, -1.0, 1.0)
    out[0] = _clip(elev, -1.0, 1.0)

    # Roll and yaw.
    if s[_ON_GROUND] != 0.0:
        out[1] = 0.0
        head_err = _remainder(par[_HEADING0] - s[_PSI], math.tau)
        out[2] = _clip(-par[_STEER_K] * head_err + par[_YAW_DAMPER] * s[_R], -1.0, 1.0)
        st[_I_BANK] = 0.0
    else:
        lim = math.radians(par[_MAX_BANK_DEG])
        if sst[_RAMP0 + _RAMP_SIZE * _HRATE] == 0.0:
            b_set = sst[_RAMP0 + _RAMP_SIZE * _BANK] != 0.0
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
        out[1] = _clip(ail, -1.0, 1.0)
        # Rudder positive = nose left and raises sideslip: oppose beta, damp yaw rate
        # about its steady-turn value.
        r_turn = G * math.sin(phi) * math.cos(theta) / _max(airspeed, 1.0)
        rud = par[_TRIM + 2] + par[_BETA_K] * -s[_BETA] + par[_YAW_DAMPER] * (s[_R] - r_turn)
        out[2] = _clip(rud, -1.0, 1.0)

    # Speed: a fixed throttle, or airspeed hold.
    if sst[_RAMP0 + _RAMP_SIZE * _THROTTLE] != 0.0:
        out[3] = schedule_value(spar, sst, _THROTTLE, t)
    else:
        v_set = sst[_RAMP0 + _RAMP_SIZE * _SPEED] != 0.0
        v_cmd = (_or_zero(schedule_value(spar, sst, _SPEED, t)) if v_set else 0.0) * KT
        e_v = v_cmd - airspeed
        u = par[_TRIM + 3] + par[_SPEED_KP] * e_v + st[_I_SPEED]
        if 0.0 < u < 1.0 or (u >= 1.0) != (e_v > 0):
            st[_I_SPEED] = _clip(st[_I_SPEED] + par[_SPEED_KI] * e_v * dt, -1.0, 1.0)
        out[3] = _clip(u, 0.0, 1.0)
    brake_set = sst[_RAMP0 + _RAMP_SIZE * _BRAKE] != 0.0
    out[4] = _or_zero(schedule_value(spar, sst, _BRAKE, t)) if brake_set else 0.0
    for i in range(5):
        st[_OUT + i] = out[i]
    return fired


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
    par, st : numpy.ndarray
    """

    def __init__(self, segments: tuple[Segment, ...], initial: dict[str, float]) -> None:
        self.segments = segments
        n = len(segments)
        size = _SEG_TARGETS + 2 * max((len(seg.targets) for seg in segments), default=0)
        par = np.zeros(_SEG0 + size * n)
        par[_N_SEG], par[_SEG_SIZE] = n, size
        for j, seg in enumerate(segments):
            o = _SEG0 + size * j
            if seg.at_s is not None:
                par[o + _SEG_TRIGGER], par[o + _SEG_THRESHOLD] = _TRIGGER_TIME, seg.at_s - 1e-9
            elif seg.airspeed_above_kt is not None:
                threshold = seg.airspeed_above_kt * KT
                par[o + _SEG_TRIGGER], par[o + _SEG_THRESHOLD] = _TRIGGER_AIRSPEED, threshold
            else:
                threshold = seg.agl_below_ft * 0.3048
                par[o + _SEG_TRIGGER], par[o + _SEG_THRESHOLD] = _TRIGGER_AGL, threshold
            par[o + _SEG_RAMP], par[o + _SEG_COUNT] = seg.ramp_s, len(seg.targets)
            for i, (key, v) in enumerate(seg.targets):
                par[o + _SEG_TARGETS + 2 * i : o + _SEG_TARGETS + 2 * i + 2] = KEYS.index(key), v
        st = np.zeros(_FIRED_T + n)
        for key, v in initial.items():
            j = _RAMP0 + _RAMP_SIZE * KEYS.index(key)
            st[j : j + 5] = (1.0, v, v, 0.0, 0.0)
        self.par, self.st = par, st
        self._partner = _partners()

    @property
    def next(self) -> int:
        """Index of the next segment to fire."""
        return int(self.st[_NEXT])

    @property
    def fired(self) -> list[tuple[int, float]]:
        """The segments fired so far, (index, time)."""
        return [(j, float(self.st[_FIRED_T + j])) for j in range(self.next)]

    @property
    def ramps(self) -> dict[str, tuple[float, float, float, float]]:
        """Targets set, key -> (start value, end value, start time, ramp duration)."""
        out = {}
        for i, key in enumerate(KEYS):
            j = _RAMP0 + _RAMP_SIZE * i
            if self.st[j] != 0.0:
                out[key] = tuple(float(v) for v in self.st[j + 1 : j + 5])
        return out

    def targets(self, t: float) -> dict[str, float]:
        """All targets set at time ``t``, key -> value (the same values as :meth:`value`)."""
        return {k: self.value(k, t) for k in self.ramps}

    def value(self, key: str, t: float) -> float | None:
        """The target for ``key`` at time ``t`` (``None`` if never set)."""
        if key not in KEYS:
            return None
        i = KEYS.index(key)
        if self.st[_RAMP0 + _RAMP_SIZE * i] == 0.0:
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
        The kernel's constants and state (module docstring); ``kernel_args == (par, st)``.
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
        head = np.zeros(_P_SCHED)
        head[_DT] = dt
        head[_GAINS:_TRIM] = astuple(self.g)
        head[_TRIM : _TRIM + 4] = (trim.elevator, trim.aileron, trim.rudder, trim.throttle)
        head[_HEADING0] = self.heading0
        head[_TWO] = 2.0
        head[_PARTNER : _PARTNER + _N_KEYS] = _partners()
        self.par = np.concatenate([head, sched.par])
        self.st = np.concatenate([np.zeros(_S_SCHED), sched.st])
        self.st[_OUT + 3] = trim.throttle
        self.st[_FIRED] = -1.0
        sched.par, sched.st = self.par[_P_SCHED:], self.st[_S_SCHED:]
        self.schedule = sched
        self.kernel_args = (self.par, self.st)
        self._in = np.zeros(len(INPUT_FIELDS))
        self._out = np.zeros(5)

    @property
    def fired(self) -> int | None:
        """Index of the segment that fired in the last step, if one did."""
        j = int(self.st[_FIRED])
        return None if j < 0 else j

    @property
    def out(self) -> Controls:
        """The controls of the last step."""
        return Controls(*(float(v) for v in self.st[_OUT : _OUT + 5]))

    def step(self, s: PilotInput) -> Controls:
        """Compute the controls for this step from the aircraft state ``s``."""
        self._in[:] = astuple(s)
        pilot_step(self.par, self.st, self._in, self._out)
        return Controls(*(float(v) for v in self._out))
