"""The flight side's compiled step: :func:`flight_step` (the cues, the watchdog, the pilot).

:class:`~washout_sim.flight.runner.Flight` calls it once a loop step, between JSBSim's
property reads and writes. Kept apart from the flight's Python so that a process flying
with it built ahead of time (:mod:`washout_sim.infra.aot`) never imports numba.
"""

from __future__ import annotations

import math

from washout_sim.flight.pilot_kernel import pilot_record_step
from washout_sim.flight.runner import (
    CUE_RECORD,
    END_ALREADY,
    END_BELOW_TERRAIN,
    END_COMPLETED,
    END_FORCE,
    END_HARD_CONTACT,
    END_NONFINITE,
    END_RATES,
    END_UNEXPECTED_CONTACT,
    EV_LIFTOFF,
    EV_SEGMENT,
    EV_TOUCHDOWN,
    FLIGHT_PAR_RECORD,
    FLIGHT_ST_RECORD,
    GEAR_UNITS,
    MAX_RATE_RAD_S,
    MAX_SINK_AT_CONTACT_MPS,
    MAX_SPECIFIC_FORCE,
)
from washout_sim.infra.jit import njit
from washout_sim.maths.frames import FT

__all__ = ["flight_step"]


@njit
def _finite(c):
    # Whether the sample's values the watchdog checks (all but the controls) are finite.
    for i in range(3):
        if not (
            math.isfinite(c.specific_force[i])
            and math.isfinite(c.angular_velocity[i])
            and math.isfinite(c.angular_acceleration[i])
            and math.isfinite(c.attitude[i])
        ):
            return False
    return (
        math.isfinite(c.airspeed_mps)
        and math.isfinite(c.altitude_m)
        and math.isfinite(c.height_agl_m)
        and math.isfinite(c.climb_rate_mps)
        and math.isfinite(c.heading_rate_rad_s)
        and math.isfinite(c.flight_path_rad)
        and math.isfinite(c.alpha_rad)
        and math.isfinite(c.beta_rad)
        and math.isfinite(c.on_ground)
    )


@njit
def flight_step(par, st, row, table):
    """One loop step of the flight side between the property reads and writes.

    Computes the cue row from the JSBSim state, runs the watchdog's checks and, if the
    flight goes on, the scripted pilot (:func:`~washout_sim.flight.pilot.pilot_step`).
    Each flat array is viewed once as its layout's record and read by name.

    Parameters
    ----------
    par : numpy.ndarray, shape ``(FLIGHT_PAR.size,)``
        The constants (:data:`FLIGHT_PAR`).
    st : numpy.ndarray, shape ``(FLIGHT_ST.size,)``
        The state (:data:`FLIGHT_ST`), with this step's values of :data:`STATE_PROPERTIES`
        (JSBSim units) in its ``jsbsim`` field.
    row : numpy.ndarray, shape ``(CUE_SIZE,)``
        Written: the sample (:data:`CUE_LAYOUT`); the controls only if the flight goes on.
    table : numpy.ndarray
        The pilot's schedule's segments
        (:attr:`~washout_sim.flight.pilot.TargetSchedule.table`).

    Returns
    -------
    int
        0, or an ``END_*`` code or'ed with ``EV_*`` flags: the event and end texts are
        :class:`Flight`'s.
    """
    f = st.view(FLIGHT_ST_RECORD)[0]
    if f.ended != 0.0:
        return END_ALREADY
    p = par.view(FLIGHT_PAR_RECORD)[0]
    k = f.k
    if k >= p.n_steps:
        f.ended = 1.0
        return END_COMPLETED
    v = f.jsbsim
    c = row.view(CUE_RECORD)[0]
    t = k * p.dt
    two = p.two
    m = v.mass_slugs
    w0, w1, w2 = v.inertial_rates[0], v.inertial_rates[1], v.inertial_rates[2]
    wd0, wd1, wd2 = v.inertial_rates_dot[0], v.inertial_rates_dot[1], v.inertial_rates_dot[2]
    # Eyepoint from the centre of gravity, structural (x aft, z up) -> body (ft).
    eye, cg = p.eyepoint_in, v.cg_in
    rx = -(eye[0] - cg[0]) / 12.0
    ry = (eye[1] - cg[1]) / 12.0
    rz = -(eye[2] - cg[2]) / 12.0
    # w x r and w x (w x r).
    cx, cy, cz = w1 * rz - w2 * ry, w2 * rx - w0 * rz, w0 * ry - w1 * rx
    fb = v.force_lbs
    fx = fb[0] / m + (wd1 * rz - wd2 * ry) + (w1 * cz - w2 * cy)
    fy = fb[1] / m + (wd2 * rx - wd0 * rz) + (w2 * cx - w0 * cz)
    fz = fb[2] / m + (wd0 * ry - wd1 * rx) + (w0 * cy - w1 * cx)
    sf = c.specific_force
    sf[0], sf[1], sf[2] = fx * FT, fy * FT, fz * FT
    w = c.angular_velocity
    for i in range(3):
        w[i] = v.body_rates[i]
        c.angular_acceleration[i] = v.body_rates_dot[i]
        c.attitude[i] = v.euler[i]
    c.airspeed_mps = v.vc_fps * FT
    c.altitude_m = v.h_sl_ft * FT
    c.height_agl_m = v.h_agl_ft * FT
    c.climb_rate_mps = v.h_dot_fps * FT
    c.heading_rate_rad_s = v.psi_dot
    c.flight_path_rad = v.gamma
    c.alpha_rad = v.alpha
    c.beta_rad = v.beta
    on_ground = False
    for i in range(GEAR_UNITS):
        if v.wow[i] > 0.5:
            on_ground = True
    c.on_ground = 1.0 if on_ground else 0.0

    # Watchdog: beyond these limits the state has stopped making physical sense.
    if not _finite(c):
        f.ended = 1.0
        return END_NONFINITE
    rate = abs(w[0])
    for i in (1, 2):  # Python's max: the first of equals
        if abs(w[i]) > rate:
            rate = abs(w[i])
    if rate > MAX_RATE_RAD_S:
        f.ended = 1.0
        return END_RATES
    f2 = sf[0] ** two + sf[1] ** two + sf[2] ** two
    if math.sqrt(f2) > MAX_SPECIFIC_FORCE:
        f.ended = 1.0
        return END_FORCE
    code = 0
    was_on_ground = f.was_on_ground != 0.0
    if on_ground and not was_on_ground:
        if p.ground_contact == 0.0:
            f.ended = 1.0
            return END_UNEXPECTED_CONTACT
        if -c.climb_rate_mps > MAX_SINK_AT_CONTACT_MPS:
            f.ended = 1.0
            return END_HARD_CONTACT
        code |= EV_TOUCHDOWN
    if not on_ground and was_on_ground:
        code |= EV_LIFTOFF
    if c.height_agl_m < -1.0:
        f.ended = 1.0
        return code | END_BELOW_TERRAIN
    f.was_on_ground = c.on_ground

    pin = f.pilot_input
    pout = f.pilot_output
    pin.t = t
    att = c.attitude
    pin.phi, pin.theta, pin.psi = att[0], att[1], att[2]
    pin.p, pin.q, pin.r = w[0], w[1], w[2]
    pin.gamma, pin.alpha, pin.beta = c.flight_path_rad, c.alpha_rad, c.beta_rad
    pin.psi_dot, pin.airspeed = c.heading_rate_rad_s, c.airspeed_mps
    pin.agl, pin.on_ground = c.height_agl_m, c.on_ground
    if pilot_record_step(p.pilot, f.pilot, table, pin, pout) >= 0:
        code |= EV_SEGMENT
    c.elevator, c.aileron = pout.elevator, pout.aileron
    c.rudder, c.throttle = pout.rudder, pout.throttle
    f.k = k + 1.0
    return code
