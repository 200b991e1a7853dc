"""The scripted pilot's compiled kernels (:mod:`washout_sim.flight.pilot` is the pilot).

:func:`pilot_step` runs one step of the pilot, :func:`schedule_update` and
:func:`schedule_value` the target schedule, :func:`pilot_record_step` is the pilot on
records, for a kernel holding them (the flight's
:func:`~washout_sim.flight.flight_kernel.flight_step`).
Kept apart from the pilot's Python so that a process flying with the kernels built ahead of
time (:mod:`washout_sim.infra.aot`) never imports numba.
"""

from __future__ import annotations

import math

from washout_sim.flight.pilot import (
    _BANK,
    _BRAKE,
    _FPA,
    _HRATE,
    _PITCH,
    _SEGMENT_SIZE,
    _SPEED,
    _THROTTLE,
    _TRIGGER_AIRSPEED,
    _TRIGGER_TIME,
    PILOT_INPUT_RECORD,
    PILOT_OUTPUT_RECORD,
    PILOT_PAR_RECORD,
    PILOT_ST_RECORD,
    SCHEDULE_ST_RECORD,
    SEGMENT_RECORD,
)
from washout_sim.infra.jit import njit
from washout_sim.maths.frames import KT, G

__all__ = ["pilot_record_step", "pilot_step", "schedule_update", "schedule_value"]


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
def _is_set(ss, key):
    # Whether the schedule's state ``ss`` has a target for ``key``.
    return ss.is_set[key] != 0.0


@njit
def _value(ss, key, t):
    # The target of ``key`` (set) at ``t``, from the schedule's state record ``ss``.
    v0, v1, t0, dur = ss.start_value[key], ss.end_value[key], ss.start_t[key], ss.ramp_s[key]
    if dur <= 0.0 or t >= t0 + dur:
        return v1
    return v0 + (v1 - v0) * (t - t0) / dur


@njit
def schedule_value(st, key, t):
    """The target of ``key`` (an index into :data:`KEYS`, which must be set) at ``t``.

    Parameters
    ----------
    st : numpy.ndarray, shape ``(SCHEDULE_ST.size,)``
        The schedule's state (:data:`SCHEDULE_ST`).
    key : int
    t : float
    """
    return _value(st.view(SCHEDULE_ST_RECORD)[0], key, t)


@njit
def _update(table, ss, partner, s, throttle):
    # schedule_update on records: ``ss`` the schedule's state, ``s`` the pilot's input.
    idx = int(ss.next)
    if idx >= table.size // _SEGMENT_SIZE:
        return -1
    seg = table.view(SEGMENT_RECORD)[idx]
    kind, threshold = seg.trigger, seg.threshold
    t = s.t
    if kind == _TRIGGER_TIME:
        hit = t >= threshold
    elif kind == _TRIGGER_AIRSPEED:
        hit = s.airspeed >= threshold
    else:
        hit = s.agl <= threshold
    if not hit:
        return -1
    for n in range(int(seg.n_targets)):
        key = int(seg.target_keys[n])
        if _is_set(ss, key):
            cur = _value(ss, key, t)
        elif key == _FPA:  # a new mode for this axis ramps from where the aircraft is
            cur = math.degrees(s.gamma)
        elif key == _PITCH:
            cur = math.degrees(s.theta)
        elif key == _BANK:
            cur = math.degrees(s.phi)
        elif key == _HRATE:
            cur = math.degrees(s.psi_dot)
        elif key == _SPEED:
            cur = s.airspeed / KT
        elif key == _THROTTLE:
            cur = throttle
        else:
            cur = 0.0
        other = int(partner[key])
        if other >= 0:  # choosing one mode of an axis clears the other
            ss.is_set[other] = 0.0
        ss.is_set[key] = 1.0
        ss.start_value[key] = cur
        ss.end_value[key] = seg.target_values[n]
        ss.start_t[key] = t
        ss.ramp_s[key] = seg.ramp_s
    seg.fired_t = t
    ss.next = idx + 1
    return idx


@njit
def schedule_update(table, st, partner, s, throttle):
    """Fire the next segment if its trigger holds (see :class:`TargetSchedule`).

    Parameters
    ----------
    table : numpy.ndarray, shape ``(n * SEGMENT.size,)``
        The schedule's ``n`` segments (:data:`SEGMENT` records, in order; the time one
        fires is written).
    st : numpy.ndarray, shape ``(SCHEDULE_ST.size,)``
        The schedule's state (:data:`SCHEDULE_ST`).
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
    ss = st.view(SCHEDULE_ST_RECORD)[0]
    return _update(table, ss, partner, s.view(PILOT_INPUT_RECORD)[0], throttle)


@njit
def pilot_record_step(p, ps, table, s, out):
    """:func:`pilot_step` on records: ``p`` (:data:`PILOT_PAR`), ``ps`` (:data:`PILOT_ST`),
    ``s`` (:data:`PILOT_INPUT`) and ``out`` (:data:`PILOT_OUTPUT`, written); what a kernel
    that holds the pilot's arrays as records calls."""
    ss = ps.schedule
    dt, two = p.dt, p.two
    t, phi, theta, airspeed = s.t, s.phi, s.theta, s.airspeed
    fired = _update(table, ss, p.partner, s, ps.last_controls.throttle)
    ps.fired = fired

    # Pitch command: pitch hold, or flight-path hold with an integral trim.
    if _is_set(ss, _PITCH):
        theta_cmd = math.radians(_value(ss, _PITCH, t))
    else:
        g_set = _is_set(ss, _FPA)
        gamma_cmd = math.radians(_or_zero(_value(ss, _FPA, t)) if g_set else 0.0)
        e = gamma_cmd - s.gamma
        ps.i_flight_path = _clip(ps.i_flight_path + p.gamma_ki * e * dt, -0.3, 0.3)
        theta_cmd = gamma_cmd + s.alpha * math.cos(phi) + p.gamma_kp * e + ps.i_flight_path

    # Pitch: elevator positive = nose down, so the nose-up demand is subtracted.
    e = theta_cmd - theta
    # Damp pitch rate about what a steady level turn needs, so the damper does not
    # fight the turn (q_turn = g sin(phi) tan(phi) / V).
    cphi = _max(math.cos(phi), 0.2)
    q_turn = G * math.sin(phi) ** two / cphi / _max(airspeed, 1.0)
    demand = p.pitch_kp * e + ps.i_pitch - p.pitch_kq * (s.q - q_turn)
    elev = p.trim_elevator - demand
    if -1.0 < elev < 1.0 or (elev >= 1.0) == (e > 0):
        ps.i_pitch = _clip(ps.i_pitch + p.pitch_ki * e * dt, -1.0, 1.0)
    out.elevator = _clip(elev, -1.0, 1.0)

    # Roll and yaw.
    if s.on_ground != 0.0:
        out.aileron = 0.0
        head_err = _remainder(p.heading0_rad - s.psi, math.tau)
        out.rudder = _clip(-p.steer_k * head_err + p.yaw_damper * s.r, -1.0, 1.0)
        ps.i_bank = 0.0
    else:
        lim = math.radians(p.max_bank_deg)
        if not _is_set(ss, _HRATE):
            b_set = _is_set(ss, _BANK)
            bank = _or_zero(_value(ss, _BANK, t)) if b_set else 0.0
            phi_cmd = _clip(math.radians(bank), -lim, lim)
        else:  # heading-rate hold: coordinated-turn feed-forward plus an integral trim
            w_cmd = math.radians(_value(ss, _HRATE, t))
            ff = math.atan(w_cmd * _max(airspeed, 1.0) / G)
            e_w = w_cmd - s.psi_dot
            cmd = ff + ps.i_heading_rate
            if not (abs(cmd) >= lim and e_w * cmd > 0):  # anti-windup at the bank limit
                i_h = ps.i_heading_rate + p.heading_rate_ki * e_w * dt
                ps.i_heading_rate = _clip(i_h, -0.5, 0.5)
            phi_cmd = _clip(ff + ps.i_heading_rate, -lim, lim)
        e_phi = phi_cmd - phi
        ail = p.bank_kp * e_phi + ps.i_bank - p.bank_kp_rate * s.p
        if abs(ail) < 1.0:
            ps.i_bank = _clip(ps.i_bank + p.bank_ki * e_phi * dt, -0.3, 0.3)
        out.aileron = _clip(ail, -1.0, 1.0)
        # Rudder positive = nose left and raises sideslip: oppose beta, damp yaw rate
        # about its steady-turn value.
        r_turn = G * math.sin(phi) * math.cos(theta) / _max(airspeed, 1.0)
        rud = p.trim_rudder + p.beta_k * -s.beta + p.yaw_damper * (s.r - r_turn)
        out.rudder = _clip(rud, -1.0, 1.0)

    # Speed: a fixed throttle, or airspeed hold.
    if _is_set(ss, _THROTTLE):
        out.throttle = _value(ss, _THROTTLE, t)
    else:
        v_set = _is_set(ss, _SPEED)
        v_cmd = (_or_zero(_value(ss, _SPEED, t)) if v_set else 0.0) * KT
        e_v = v_cmd - airspeed
        u = p.trim_throttle + p.speed_kp * e_v + ps.i_speed
        if 0.0 < u < 1.0 or (u >= 1.0) != (e_v > 0):
            ps.i_speed = _clip(ps.i_speed + p.speed_ki * e_v * dt, -1.0, 1.0)
        out.throttle = _clip(u, 0.0, 1.0)
    brake_set = _is_set(ss, _BRAKE)
    out.brake = _or_zero(_value(ss, _BRAKE, t)) if brake_set else 0.0
    last = ps.last_controls
    last.elevator, last.aileron, last.rudder = out.elevator, out.aileron, out.rudder
    last.throttle, last.brake = out.throttle, out.brake
    return fired


@njit
def pilot_step(par, st, table, s, out):
    """One step of the :class:`ScriptedPilot` (see the module docstring for the arrays).

    Parameters
    ----------
    par, st : numpy.ndarray
        The pilot's constants (:data:`PILOT_PAR`) and state (:data:`PILOT_ST`).
    table : numpy.ndarray
        The schedule's segments (:func:`schedule_update`).
    s : numpy.ndarray, shape ``(PILOT_INPUT.size,)``
        Pilot input (:data:`PILOT_INPUT`).
    out : numpy.ndarray, shape ``(PILOT_OUTPUT.size,)``
        Written: the controls (:data:`PILOT_OUTPUT`).

    Returns
    -------
    int
        The segment that fired this step, or -1.
    """
    return pilot_record_step(
        par.view(PILOT_PAR_RECORD)[0],
        st.view(PILOT_ST_RECORD)[0],
        table,
        s.view(PILOT_INPUT_RECORD)[0],
        out.view(PILOT_OUTPUT_RECORD)[0],
    )
