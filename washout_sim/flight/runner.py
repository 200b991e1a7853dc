"""Fly a scenario in JSBSim with the scripted pilot and produce the aircraft cues per step.

Sample ``k`` is the aircraft at ``t_k = k dt``: the state after ``k`` JSBSim steps (sample 0
is the trimmed initial state), read before the pilot acts and JSBSim steps again.

Specific force at the pilot's head. JSBSim's ``accelerations/a-pilot-*`` are computed in
its auxiliary model from the previous step's accelerations, so they lag the state by one
step. We compute the same quantity from same-step values instead (the forces and angular
accelerations JSBSim evaluated at the current state):

    f_A = F / m + w_dot x r + w x (w x r)

with ``F`` the total non-gravitational force (``forces/fb*-total-lbs``), ``m`` the mass,
``w`` and ``w_dot`` the inertial body rates and their rates, and ``r`` the eyepoint
relative to the centre of gravity in body axes (JSBSim's structural frame is x aft, y right,
z up; body is x forward, y right, z down). ``tests/test_flight.py`` checks that this equals
JSBSim's own ``a-pilot`` one step later.

Per step the Python side only reads the properties (:data:`STATE_PROPERTIES`, through
bound nodes, into one float64 array), calls one compiled kernel, :func:`flight_step` (cues,
the watchdog's checks, the scripted pilot; see :mod:`washout_sim.infra.jit`) with its arrays as
arguments, writes the controls and runs JSBSim. The kernel does the same floating-point
operations in the same order as the Python it replaced, so recordings are bit for bit the
same; it reports ends and events as a code, whose texts :class:`Flight` writes.

The kernel's flat arrays are declared once, by name, as :class:`~washout_sim.infra.layout.Layout`:
the sample (:data:`CUE_LAYOUT`, from which :data:`CUE_FIELDS` derives), the property values
(:data:`JSBSIM_VALUES`), its constants (:data:`FLIGHT_PAR`) and state (:data:`FLIGHT_ST`),
the property values and the pilot's constants and state nested in these
(:mod:`washout_sim.flight.pilot`). The
kernel views each array once as its layout's record, reads and writes its fields by name
(``c.specific_force[0]``, ``f.pilot_input.phi``) and hands the pilot its records; no
offset is written anywhere.
"""

from __future__ import annotations

import contextlib
import math
import operator
import struct
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import jsbsim
import numpy as np

from washout_sim.flight.cues import CUE_FIELDS, CUE_LAYOUT, CUE_SIZE, CUE_SLICES
from washout_sim.flight.fdm import FdmError, captured_output, open_fdm
from washout_sim.flight.pilot import (
    PILOT_INPUT,
    PILOT_OUTPUT,
    PILOT_PAR,
    PILOT_ST,
    Controls,
    ScriptedPilot,
    pilot_record_step,
)
from washout_sim.flight.scenario import TURBULENCE_SEVERITY, Scenario
from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout
from washout_sim.maths.frames import FT, KT

__all__ = [
    "CUE_LAYOUT",
    "CUE_FIELDS",
    "CUE_SIZE",
    "CUE_SLICES",
    "JSBSIM_VALUES",
    "STATE_PROPERTIES",
    "FLIGHT_PAR",
    "FLIGHT_ST",
    "AircraftCues",
    "FlightEnd",
    "Flight",
    "fly",
    "flight_step",
]

LBF = 4.4482216152605  # N per pound-force
SLUG = 14.593902937206364  # kg per slug
IN = 0.0254  # m per inch

# Watchdog limits: beyond these the state has stopped making physical sense.
MAX_RATE_RAD_S = 10.0  # ~570 deg/s
MAX_SPECIFIC_FORCE = 20.0 * 9.80665  # 20 g
MAX_SINK_AT_CONTACT_MPS = 6.0  # a hard landing; faster is a crash

#: Main gear units whose weight-on-wheels flag means "on the ground".
GEAR_UNITS = 3
# The JSBSim properties read every step, by field of JSBSIM_VALUES (a vector field reads
# several); JSBSim units.
_READS: tuple[tuple[str, str | tuple[str, ...]], ...] = (
    ("mass_slugs", "inertia/mass-slugs"),
    ("cg_in", tuple(f"inertia/cg-{a}-in" for a in "xyz")),
    ("force_lbs", tuple(f"forces/fb{a}-total-lbs" for a in "xyz")),
    ("inertial_rates", tuple(f"velocities/{a}i-rad_sec" for a in "pqr")),
    ("inertial_rates_dot", tuple(f"accelerations/{a}idot-rad_sec2" for a in "pqr")),
    ("body_rates", tuple(f"velocities/{a}-rad_sec" for a in "pqr")),
    ("body_rates_dot", tuple(f"accelerations/{a}dot-rad_sec2" for a in "pqr")),
    ("euler", ("attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad")),
    ("vc_fps", "velocities/vc-fps"),
    ("h_sl_ft", "position/h-sl-ft"),
    ("h_agl_ft", "position/h-agl-ft"),
    ("h_dot_fps", "velocities/h-dot-fps"),
    ("psi_dot", "velocities/psidot-rad_sec"),
    ("gamma", "flight-path/gamma-rad"),
    ("alpha", "aero/alpha-rad"),
    ("beta", "aero/beta-rad"),
    ("wow", tuple(f"gear/unit[{i}]/WOW" for i in range(GEAR_UNITS))),
)
#: The kernel's input ``x``: the values of :data:`STATE_PROPERTIES`, by name.
JSBSIM_VALUES = Layout(
    "JSBSim values",
    [(name, () if isinstance(props, str) else len(props)) for name, props in _READS],
)
#: JSBSim properties the flight reads every step, in the order of the kernel's input ``x``.
STATE_PROPERTIES: tuple[str, ...] = tuple(
    prop for _, props in _READS for prop in ((props,) if isinstance(props, str) else props)
)
#: JSBSim properties read once: the eyepoint is a constant of the aircraft file (JSBSim
#: ties ``metrics/eyepoint-*-in`` read-only to the location it loaded).
CONSTANT_PROPERTIES: tuple[str, ...] = (
    "metrics/eyepoint-x-in",
    "metrics/eyepoint-y-in",
    "metrics/eyepoint-z-in",
)
#: The kernel's constants: ``dt`` (s), the number of steps, ground contact expected (1/0),
#: ``two`` = 2.0 (the exponent of ``x ** 2``, see the pilot module) and the eyepoint
#: (structural frame, in), and the pilot's constants
#: (:data:`~washout_sim.flight.pilot.PILOT_PAR`).
FLIGHT_PAR = Layout(
    "flight par",
    [
        ("dt", ()),
        ("n_steps", ()),
        ("ground_contact", ()),
        ("two", ()),
        ("eyepoint_in", 3),
        ("pilot", PILOT_PAR),
    ],
)
#: The kernel's state: steps taken, on the ground at the last step (1/0), ended (1/0), the
#: step's input (the values of :data:`STATE_PROPERTIES`, :data:`JSBSIM_VALUES`), and the
#: pilot's input, output and state (:data:`~washout_sim.flight.pilot.PILOT_INPUT`,
#: :data:`~washout_sim.flight.pilot.PILOT_OUTPUT`, :data:`~washout_sim.flight.pilot.PILOT_ST`).
FLIGHT_ST = Layout(
    "flight st",
    [
        ("k", ()),
        ("was_on_ground", ()),
        ("ended", ()),
        ("jsbsim", JSBSIM_VALUES),
        ("pilot_input", PILOT_INPUT),
        ("pilot_output", PILOT_OUTPUT),
        ("pilot", PILOT_ST),
    ],
)

# The records the kernel views its flat arrays as (bound once: a compile-time type).
FLIGHT_PAR_RECORD = FLIGHT_PAR.record_dtype
FLIGHT_ST_RECORD = FLIGHT_ST.record_dtype
CUE_RECORD = CUE_LAYOUT.record_dtype
#: :func:`flight_step` return codes: an end (the low four bits) and events (flags).
END_COMPLETED, END_NONFINITE, END_RATES, END_FORCE = 1, 2, 3, 4
END_UNEXPECTED_CONTACT, END_HARD_CONTACT, END_BELOW_TERRAIN, END_ALREADY = 5, 6, 7, 8
END_MASK, EV_TOUCHDOWN, EV_LIFTOFF, EV_SEGMENT = 15, 16, 32, 64


# What _finite checks, by name: every field of the sample but the pilot's controls.
_CONTROLS = ("elevator", "aileron", "rudder", "throttle")
_CHECKED = (
    "specific_force",
    "angular_velocity",
    "angular_acceleration",
    "attitude",
    "airspeed_mps",
    "altitude_m",
    "height_agl_m",
    "climb_rate_mps",
    "heading_rate_rad_s",
    "flight_path_rad",
    "alpha_rad",
    "beta_rad",
    "on_ground",
)
assert CUE_LAYOUT.names == _CHECKED + _CONTROLS  # a new field must be checked (or not) here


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


@dataclass
class AircraftCues:
    """One sample of aircraft cues, as a flat row (see :data:`CUE_FIELDS`).

    Attributes
    ----------
    t : float
        Simulation time, s.
    row : numpy.ndarray, shape ``(CUE_SIZE,)``
        The values, SI: ``specific_force`` f_A (m/s^2, body FRD, at the pilot's head),
        ``angular_velocity`` w_A (rad/s), ``angular_acceleration`` (rad/s^2),
        ``attitude`` (roll, pitch, yaw rad), airspeed, altitude, and so on.
    """

    t: float
    row: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        return self.row[CUE_SLICES[name]]


@dataclass(frozen=True)
class FlightEnd:
    """Why a flight ended: ``completed`` or a watchdog ``kind`` with a message."""

    kind: str
    t: float
    message: str

    @property
    def completed(self) -> bool:
        """True when the scenario ran to its end."""
        return self.kind == "completed"


class Flight:
    """A JSBSim flight of one scenario, stepped one loop step at a time.

    Per step: the JSBSim state is read through property nodes bound here, one compiled
    kernel (:func:`flight_step`) computes the cues, checks them and runs the pilot, then
    the controls are written and JSBSim steps.

    Parameters
    ----------
    scenario : Scenario
    workdir : pathlib.Path
        Where JSBSim may write output files.

    Attributes
    ----------
    row : numpy.ndarray, shape ``(CUE_SIZE,)``
        The last sample (updated in place).
    par, st : numpy.ndarray
        :func:`flight_step`'s constants (:data:`FLIGHT_PAR`) and state (:data:`FLIGHT_ST`).
    k : int
        Steps taken.
    end : FlightEnd or None
    events : list of (t, kind, detail)

    Raises
    ------
    FdmError
        If the aircraft cannot be loaded or trimmed, or lacks a property the flight reads
        or writes.
    """

    def __init__(self, scenario: Scenario, workdir: Path) -> None:
        self.scenario = scenario
        self.dt = scenario.dt
        self.n_steps = scenario.n_steps
        self.fdm = open_fdm(scenario.aircraft, self.dt, workdir)
        # Per-step property access goes through nodes bound once here: ``fdm[name]`` looks
        # the name up on every call (~1 us per write, ~0.1 us per read; a bound node ~0.06).
        pm = self.fdm.get_property_manager()
        self._getters = tuple(self._node(pm, n).get_double_value for n in STATE_PROPERTIES)
        self._pack_into = struct.Struct(f"{JSBSIM_VALUES.size}d").pack_into
        self._values_at = 8 * FLIGHT_ST.at("jsbsim")  # bytes into ``st``
        self._unpack_controls = struct.Struct(f"{PILOT_OUTPUT.size}d").unpack_from
        self._controls_at = 8 * FLIGHT_ST.at("pilot_output")
        eyepoint = [self._node(pm, n).get_double_value() for n in CONSTANT_PROPERTIES]
        n_engines = self.fdm.get_propulsion().get_num_engines()
        # Engine 0's property has no index.
        throttle_props = ["fcs/throttle-cmd-norm"] + [
            f"fcs/throttle-cmd-norm[{i}]" for i in range(1, n_engines)
        ]
        set_elevator = self._node(pm, "fcs/elevator-cmd-norm").set_double_value
        set_aileron = self._node(pm, "fcs/aileron-cmd-norm").set_double_value
        set_rudder = self._node(pm, "fcs/rudder-cmd-norm").set_double_value
        set_throttles = tuple(self._node(pm, p).set_double_value for p in throttle_props)
        set_brakes = tuple(
            self._node(pm, p).set_double_value
            for p in ("fcs/left-brake-cmd-norm", "fcs/right-brake-cmd-norm")
        )
        # The controls' writes, (index into the pilot's output, setter): the throttle to
        # every engine and the brake to both wheels.
        out = {name: PILOT_OUTPUT.at(name) for name in PILOT_OUTPUT.names}
        self._writes = (
            (out["elevator"], set_elevator),
            (out["aileron"], set_aileron),
            (out["rudder"], set_rudder),
            *((out["throttle"], set_throttle) for set_throttle in set_throttles),
            *((out["brake"], set_brake) for set_brake in set_brakes),
        )
        self._set_initial_conditions()
        self.trim = self._trim()
        self.row = CUE_LAYOUT.zeros()
        self.par = FLIGHT_PAR.zeros()
        self.st = FLIGHT_ST.zeros()
        # The pilot's constants and state are part of the flight's (one record each).
        self.pilot = ScriptedPilot(
            scenario,
            self.dt,
            self.trim,
            par=FLIGHT_PAR.part(self.par, "pilot"),
            st=FLIGHT_ST.part(self.st, "pilot"),
        )
        self._table = self.pilot.schedule.table
        par = FLIGHT_PAR.view(self.par)
        par["dt"], par["n_steps"] = self.dt, self.n_steps
        par["ground_contact"] = 1.0 if scenario.ground_contact else 0.0
        par["two"] = 2.0
        par["eyepoint_in"] = eyepoint
        FLIGHT_ST.view(self.st)["was_on_ground"] = 1.0 if scenario.initial.on_ground else 0.0
        self._sample = AircraftCues(0.0, self.row)
        self.k = 0
        self.end: FlightEnd | None = None
        self.events: list[tuple[float, str, str]] = []

    @property
    def was_on_ground(self) -> bool:
        """Whether the main gear was on the ground at the last sample."""
        return bool(FLIGHT_ST.view(self.st)["was_on_ground"] != 0.0)

    # -- set-up ---------------------------------------------------------------
    def _node(self, pm: jsbsim.FGPropertyManager, name: str) -> jsbsim.FGPropertyNode:
        # Never create a missing node: writing to it would have no effect on the model.
        node = pm.get_node(name)
        if node is None:
            raise FdmError(f"JSBSim aircraft {self.scenario.aircraft!r} has no property {name!r}")
        return node

    def _set_initial_conditions(self) -> None:
        s, ic, fdm = self.scenario, self.scenario.initial, self.fdm
        # Order matters (REFERENCE.md, JSBSim facts): position, altitude, speed, angles.
        fdm["ic/lat-geod-deg"] = ic.latitude_deg
        fdm["ic/long-gc-deg"] = ic.longitude_deg
        fdm["ic/terrain-elevation-ft"] = ic.terrain_elevation_ft
        if ic.on_ground:
            fdm["ic/h-agl-ft"] = 0.0
        else:
            fdm["ic/h-sl-ft"] = ic.altitude_ft
        fdm["ic/vc-kts"] = ic.airspeed_kt
        fdm["ic/gamma-deg"] = 0.0 if ic.on_ground else ic.flight_path_deg
        fdm["ic/psi-true-deg"] = ic.heading_deg
        if s.turbulence is not None:
            fdm["atmosphere/randomseed"] = s.turbulence.seed
        with captured_output():
            ok = fdm.run_ic()
        if not ok:
            raise FdmError(f"JSBSim rejected the initial conditions of {s.name!r}")
        fdm["propulsion/set-running"] = -1  # all engines
        if s.turbulence is not None:
            t = s.turbulence
            fdm["atmosphere/turb-type"] = 3  # MIL-F-8785C with Tustin filters
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = (
                t.wind_at_20ft_kt * KT / FT
            )
            fdm["atmosphere/turbulence/milspec/severity"] = TURBULENCE_SEVERITY[t.severity]

    def _trim(self) -> Controls:
        fdm, ic = self.fdm, self.scenario.initial
        mode = 2 if ic.on_ground else 1  # ground trim / full trim
        try:
            with captured_output():
                fdm.do_trim(mode)
        except jsbsim.TrimFailureError as exc:
            raise FdmError(
                f"JSBSim could not trim {self.scenario.aircraft} at the initial conditions "
                f"of {self.scenario.name!r} ({exc})"
            ) from None
        thr = fdm["fcs/throttle-cmd-norm"]
        if ic.on_ground:
            thr = 0.0
        return Controls(
            elevator=fdm["fcs/elevator-cmd-norm"],
            aileron=fdm["fcs/aileron-cmd-norm"],
            rudder=fdm["fcs/rudder-cmd-norm"],
            throttle=thr,
        )

    # -- per step -------------------------------------------------------------
    def step(self) -> AircraftCues | None:
        """Read sample ``k``, let the pilot act, advance JSBSim one step.

        Returns
        -------
        AircraftCues or None
            The sample, or ``None`` once the flight has ended (see :attr:`end`). The same
            object every step, updated in place (as its row always was): copy what you keep.
        """
        # Few Python operations a step: each JSBSim run() evicts the interpreter's data
        # from the CPU caches, so every one of them costs several times its usual.
        code = self._sense()
        if code and self._report(code, self.row):
            return None
        sample = self._sample
        sample.t = self.k * self.dt
        self._act()
        self.k += 1
        return sample

    def fill(self, rows: np.ndarray, t_ns: np.ndarray, i: int, n: int) -> int:
        """Fly samples straight into ``rows[i:n]`` and their times into ``t_ns[i:n]``.

        The same samples as :meth:`step`, without its per-step Python: a whole run's
        loop, where each operation between two JSBSim steps costs several times its usual.

        Parameters
        ----------
        rows : numpy.ndarray, shape ``(m, CUE_SIZE)``
        t_ns : numpy.ndarray of int64, shape ``(m,)``
            Written: the samples' times, ns (``round(t * 1e9)``, as a float's ``round``).
        i, n : int
            The rows to fill, ``i < n <= m``.

        Returns
        -------
        int
            The index after the last sample written, ``i`` plus the steps taken (:attr:`k`
            grew by as many): ``n``, or less when the flight has ended (:attr:`end` set;
            that step's sample is not written) or when a step added :attr:`events` (they
            belong before its sample, the last one written). An exception (a stop) leaves
            the samples and times of the steps taken written.
        """
        st, par, table, act = self.st, self.par, self._table, self._act
        pack, at, getters, call = self._pack_into, self._values_at, self._getters, operator.call
        k0, n_events = self.k, len(self.events)
        try:
            for j in range(i, n):
                pack(st, at, *map(call, getters))
                row = rows[j]
                code = flight_step(par, st, row, table)
                if code and self._report(code, row):
                    break
                act()
                self.k += 1
                if code and len(self.events) > n_events:
                    break
        finally:
            m = self.k - k0
            # (k dt) 1e9 rounded half to even, as Python's round() of the same float.
            t_ns[i : i + m] = np.rint(np.arange(k0, self.k) * self.dt * 1e9)
        return i + m

    def _sense(self) -> int:
        """Read the JSBSim state into ``st`` and run :func:`flight_step`; return its code."""
        st = self.st
        # struct packs the values straight into st's buffer (checking its size): about a
        # microsecond a step less than ``x[:] = [...]``, which converts them one by one.
        self._pack_into(st, self._values_at, *map(operator.call, self._getters))
        return flight_step(self.par, st, self.row, self._table)

    def _act(self) -> None:
        """Write the pilot's controls to JSBSim and run it one step."""
        out = self._unpack_controls(self.st, self._controls_at)
        for i, set_value in self._writes:
            set_value(out[i])
        self.fdm.run()

    def _report(self, code: int, row: np.ndarray) -> bool:
        """Turn :func:`flight_step`'s code for ``row`` into events and an end; True if it
        ended."""
        end = code & END_MASK
        if end == END_ALREADY:
            return True
        t = self.k * self.dt
        cue = CUE_LAYOUT.view(row)
        if code & EV_TOUCHDOWN:
            sink = -float(cue["climb_rate_mps"])
            self.events.append((t, "touchdown", f"main gear contact, sink rate {sink:.2f} m/s"))
        if code & EV_LIFTOFF:
            airspeed_kt = float(cue["airspeed_mps"]) / KT
            self.events.append((t, "liftoff", f"airborne at {airspeed_kt:.1f} kt"))
        if end:
            self.end = self._end(end, t, cue)
            return True
        if code & EV_SEGMENT:
            fired = int(PILOT_ST.view(FLIGHT_ST.part(self.st, "pilot"))["fired"])
            self.events.append((t, "segment", f"segment {fired} started"))
        return False

    def _end(self, end: int, t: float, cue: np.void) -> FlightEnd:
        if end == END_COMPLETED:
            return FlightEnd("completed", t, "scenario completed")
        if end == END_NONFINITE:
            return FlightEnd("fault_nonfinite", t, "the flight model's state is not finite")
        if end == END_RATES:
            rate = max(abs(w) for w in cue["angular_velocity"].tolist())
            return FlightEnd(
                "fault_rates", t, f"body rate {math.degrees(rate):.0f} deg/s is beyond sense"
            )
        if end == END_FORCE:
            fx, fy, fz = cue["specific_force"].tolist()
            f = math.sqrt(fx**2 + fy**2 + fz**2)
            return FlightEnd(
                "fault_rates", t, f"specific force {f / 9.80665:.1f} g is beyond sense"
            )
        if end == END_UNEXPECTED_CONTACT:
            return FlightEnd("crash", t, "the aircraft touched the ground unexpectedly")
        if end == END_HARD_CONTACT:
            sink = -float(cue["climb_rate_mps"])
            return FlightEnd("crash", t, f"ground contact at {sink:.1f} m/s sink rate")
        return FlightEnd("crash", t, "the aircraft is below the terrain")


@contextlib.contextmanager
def _workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="washout-sim-jsbsim-") as d:
        yield Path(d)


def fly(
    scenario: Scenario, on_sample: Callable[[AircraftCues], None] | None = None
) -> tuple[np.ndarray, np.ndarray, FlightEnd, list[tuple[float, str, str]]]:
    """Fly a whole scenario and return its aircraft cues as arrays.

    Parameters
    ----------
    scenario : Scenario
    on_sample : callable, optional
        Called with each sample as it is produced (for an online pipeline).

    Returns
    -------
    t : numpy.ndarray, shape ``(n,)``
    cues : numpy.ndarray, shape ``(n, CUE_SIZE)``
        One row per loop step; columns as :data:`CUE_FIELDS`.
    end : FlightEnd
    events : list of (t, kind, detail)
    """
    rows = np.zeros((scenario.n_steps, CUE_SIZE))
    with _workdir() as wd:
        flight = Flight(scenario, wd)
        n = 0
        while (s := flight.step()) is not None:
            rows[n] = s.row
            if on_sample is not None:
                on_sample(s)
            n += 1
    assert flight.end is not None
    return np.arange(n) * scenario.dt, rows[:n], flight.end, flight.events
