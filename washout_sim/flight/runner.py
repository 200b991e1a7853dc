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
the watchdog's checks, the scripted pilot; see :mod:`washout_sim._jit`) with its arrays as
arguments, writes the controls and runs JSBSim. The kernel does the same floating-point
operations in the same order as the Python it replaced, so recordings are bit for bit the
same; it reports ends and events as a code, whose texts :class:`Flight` writes.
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

from washout_sim._jit import njit
from washout_sim.flight.fdm import FdmError, captured_output, open_fdm
from washout_sim.flight.pilot import INPUT_FIELDS, Controls, ScriptedPilot, pilot_step
from washout_sim.flight.scenario import TURBULENCE_SEVERITY, Scenario
from washout_sim.frames import FT, KT

__all__ = ["CUE_FIELDS", "AircraftCues", "FlightEnd", "Flight", "fly", "flight_step"]

LBF = 4.4482216152605  # N per pound-force
SLUG = 14.593902937206364  # kg per slug
IN = 0.0254  # m per inch

#: Fields of one aircraft-cue sample (name, size), in the order of :attr:`AircraftCues.row`.
CUE_FIELDS: tuple[tuple[str, int], ...] = (
    ("specific_force", 3),
    ("angular_velocity", 3),
    ("angular_acceleration", 3),
    ("attitude", 3),
    ("airspeed_mps", 1),
    ("altitude_m", 1),
    ("height_agl_m", 1),
    ("climb_rate_mps", 1),
    ("heading_rate_rad_s", 1),
    ("flight_path_rad", 1),
    ("alpha_rad", 1),
    ("beta_rad", 1),
    ("on_ground", 1),
    ("elevator", 1),
    ("aileron", 1),
    ("rudder", 1),
    ("throttle", 1),
)
CUE_SIZE = sum(n for _, n in CUE_FIELDS)


def _slices() -> dict[str, slice]:
    out, i = {}, 0
    for name, n in CUE_FIELDS:
        out[name] = slice(i, i + n)
        i += n
    return out


CUE_SLICES = _slices()

# Watchdog limits: beyond these the state has stopped making physical sense.
MAX_RATE_RAD_S = 10.0  # ~570 deg/s
MAX_SPECIFIC_FORCE = 20.0 * 9.80665  # 20 g
MAX_SINK_AT_CONTACT_MPS = 6.0  # a hard landing; faster is a crash

#: Main gear units whose weight-on-wheels flag means "on the ground".
GEAR_UNITS = 3
#: JSBSim properties the flight reads every step, in the order of the kernel's input ``x``.
STATE_PROPERTIES: tuple[str, ...] = (
    "inertia/mass-slugs",
    "inertia/cg-x-in",
    "inertia/cg-y-in",
    "inertia/cg-z-in",
    "forces/fbx-total-lbs",
    "forces/fby-total-lbs",
    "forces/fbz-total-lbs",
    "velocities/pi-rad_sec",
    "velocities/qi-rad_sec",
    "velocities/ri-rad_sec",
    "accelerations/pidot-rad_sec2",
    "accelerations/qidot-rad_sec2",
    "accelerations/ridot-rad_sec2",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "accelerations/pdot-rad_sec2",
    "accelerations/qdot-rad_sec2",
    "accelerations/rdot-rad_sec2",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/vc-fps",
    "position/h-sl-ft",
    "position/h-agl-ft",
    "velocities/h-dot-fps",
    "velocities/psidot-rad_sec",
    "flight-path/gamma-rad",
    "aero/alpha-rad",
    "aero/beta-rad",
    *(f"gear/unit[{i}]/WOW" for i in range(GEAR_UNITS)),
)
#: JSBSim properties read once: the eyepoint is a constant of the aircraft file (JSBSim
#: ties ``metrics/eyepoint-*-in`` read-only to the location it loaded).
CONSTANT_PROPERTIES: tuple[str, ...] = (
    "metrics/eyepoint-x-in",
    "metrics/eyepoint-y-in",
    "metrics/eyepoint-z-in",
)

# Kernel layout (offsets into x, par and st; see flight_step).
_X = {name: i for i, name in enumerate(STATE_PROPERTIES)}
_X_MASS, _X_CG, _X_FB, _X_WI, _X_WDI = 0, 1, 4, 7, 10
_X_PQR, _X_PQRDOT, _X_EULER, _X_VC, _X_HSL, _X_AGL, _X_HDOT = 13, 16, 19, 22, 23, 24, 25
_X_PSIDOT, _X_GAMMA, _X_ALPHA, _X_BETA, _X_WOW = 26, 27, 28, 29, 30
assert (_X["inertia/cg-x-in"], _X["forces/fbx-total-lbs"], _X["velocities/pi-rad_sec"]) == (
    _X_CG,
    _X_FB,
    _X_WI,
)
assert (_X["accelerations/pidot-rad_sec2"], _X["velocities/p-rad_sec"]) == (_X_WDI, _X_PQR)
assert (_X["accelerations/pdot-rad_sec2"], _X["attitude/phi-rad"]) == (_X_PQRDOT, _X_EULER)
assert (_X["velocities/vc-fps"], _X["aero/beta-rad"], _X["gear/unit[0]/WOW"]) == (
    _X_VC,
    _X_BETA,
    _X_WOW,
)
_DT, _N_STEPS, _GROUND_CONTACT, _TWO, _EYE = 0, 1, 2, 3, 4
_PAR_SIZE = 7
_K, _WAS_ON_GROUND, _ENDED, _PIN, _POUT = 0, 1, 2, 3, 3 + len(INPUT_FIELDS)
_ST_SIZE = _POUT + 5
#: :func:`flight_step` return codes: an end (the low four bits) and events (flags).
END_COMPLETED, END_NONFINITE, END_RATES, END_FORCE = 1, 2, 3, 4
END_UNEXPECTED_CONTACT, END_HARD_CONTACT, END_BELOW_TERRAIN, END_ALREADY = 5, 6, 7, 8
END_MASK, EV_TOUCHDOWN, EV_LIFTOFF, EV_SEGMENT = 15, 16, 32, 64


@njit
def flight_step(par, st, x, row, ppar, pst):
    """One loop step of the flight side between the property reads and writes.

    Computes the cue row from the JSBSim state, runs the watchdog's checks and, if the
    flight goes on, the scripted pilot (:func:`~washout_sim.flight.pilot.pilot_step`).

    Parameters
    ----------
    par : numpy.ndarray, shape ``(7,)``
        ``[0] dt`` (s), ``[1] n_steps``, ``[2]`` ground contact expected (1/0), ``[3]``
        2.0 (the exponent of ``x ** 2``, see the pilot module), ``[4:7]`` the eyepoint
        (structural frame, in).
    st : numpy.ndarray, shape ``(22,)``
        ``[0] k`` (steps taken), ``[1]`` on the ground at the last step (1/0), ``[2]``
        ended (1/0), ``[3:17]`` the pilot's input, ``[17:22]`` its output (elevator,
        aileron, rudder, throttle, brake).
    x : numpy.ndarray, shape ``(len(STATE_PROPERTIES),)``
        The values of :data:`STATE_PROPERTIES` (JSBSim units).
    row : numpy.ndarray, shape ``(CUE_SIZE,)``
        Written: the sample (:data:`CUE_FIELDS`); the controls only if the flight goes on.
    ppar, pst : numpy.ndarray
        The pilot's ``par`` and ``st``.

    Returns
    -------
    int
        0, or an ``END_*`` code or'ed with ``EV_*`` flags: the event and end texts are
        :class:`Flight`'s.
    """
    if st[_ENDED] != 0.0:
        return END_ALREADY
    k = st[_K]
    if k >= par[_N_STEPS]:
        st[_ENDED] = 1.0
        return END_COMPLETED
    t = k * par[_DT]
    two = par[_TWO]
    m = x[_X_MASS]
    w0, w1, w2 = x[_X_WI], x[_X_WI + 1], x[_X_WI + 2]
    wd0, wd1, wd2 = x[_X_WDI], x[_X_WDI + 1], x[_X_WDI + 2]
    # Eyepoint from the centre of gravity, structural (x aft, z up) -> body (ft).
    rx = -(par[_EYE] - x[_X_CG]) / 12.0
    ry = (par[_EYE + 1] - x[_X_CG + 1]) / 12.0
    rz = -(par[_EYE + 2] - x[_X_CG + 2]) / 12.0
    # w x r and w x (w x r).
    cx, cy, cz = w1 * rz - w2 * ry, w2 * rx - w0 * rz, w0 * ry - w1 * rx
    fx = x[_X_FB] / m + (wd1 * rz - wd2 * ry) + (w1 * cz - w2 * cy)
    fy = x[_X_FB + 1] / m + (wd2 * rx - wd0 * rz) + (w2 * cx - w0 * cz)
    fz = x[_X_FB + 2] / m + (wd0 * ry - wd1 * rx) + (w0 * cy - w1 * cx)
    row[0], row[1], row[2] = fx * FT, fy * FT, fz * FT
    for i in range(3):
        row[3 + i] = x[_X_PQR + i]
        row[6 + i] = x[_X_PQRDOT + i]
        row[9 + i] = x[_X_EULER + i]
    row[12] = x[_X_VC] * FT
    row[13] = x[_X_HSL] * FT
    row[14] = x[_X_AGL] * FT
    row[15] = x[_X_HDOT] * FT
    row[16] = x[_X_PSIDOT]
    row[17] = x[_X_GAMMA]
    row[18] = x[_X_ALPHA]
    row[19] = x[_X_BETA]
    on_ground = False
    for i in range(GEAR_UNITS):
        if x[_X_WOW + i] > 0.5:
            on_ground = True
    row[20] = 1.0 if on_ground else 0.0

    # Watchdog: beyond these limits the state has stopped making physical sense.
    for i in range(21):
        if not math.isfinite(row[i]):
            st[_ENDED] = 1.0
            return END_NONFINITE
    rate = abs(row[3])
    for i in (4, 5):  # Python's max: the first of equals
        if abs(row[i]) > rate:
            rate = abs(row[i])
    if rate > MAX_RATE_RAD_S:
        st[_ENDED] = 1.0
        return END_RATES
    if math.sqrt(row[0] ** two + row[1] ** two + row[2] ** two) > MAX_SPECIFIC_FORCE:
        st[_ENDED] = 1.0
        return END_FORCE
    code = 0
    was_on_ground = st[_WAS_ON_GROUND] != 0.0
    if on_ground and not was_on_ground:
        if par[_GROUND_CONTACT] == 0.0:
            st[_ENDED] = 1.0
            return END_UNEXPECTED_CONTACT
        if -row[15] > MAX_SINK_AT_CONTACT_MPS:
            st[_ENDED] = 1.0
            return END_HARD_CONTACT
        code |= EV_TOUCHDOWN
    if not on_ground and was_on_ground:
        code |= EV_LIFTOFF
    if row[14] < -1.0:
        st[_ENDED] = 1.0
        return code | END_BELOW_TERRAIN
    st[_WAS_ON_GROUND] = row[20]

    pin = st[_PIN:_POUT]
    pout = st[_POUT:_ST_SIZE]
    pin[0] = t
    for i in range(3):  # phi, theta, psi, then p, q, r
        pin[1 + i] = row[9 + i]
        pin[4 + i] = row[3 + i]
    pin[7], pin[8], pin[9] = row[17], row[18], row[19]  # gamma, alpha, beta
    pin[10], pin[11], pin[12], pin[13] = row[16], row[12], row[14], row[20]
    if pilot_step(ppar, pst, pin, pout) >= 0:
        code |= EV_SEGMENT
    for i in range(4):
        row[21 + i] = pout[i]
    st[_K] = k + 1.0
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
        :func:`flight_step`'s constants and state.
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
        self._pack_into = struct.Struct(f"{len(STATE_PROPERTIES)}d").pack_into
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
        # The controls' writes, (index into ``st``, setter): the pilot's output (elevator,
        # aileron, rudder, throttle, brake), the throttle to every engine and the brake to
        # both wheels.
        self._writes = (
            (_POUT, set_elevator),
            (_POUT + 1, set_aileron),
            (_POUT + 2, set_rudder),
            *((_POUT + 3, set_throttle) for set_throttle in set_throttles),
            *((_POUT + 4, set_brake) for set_brake in set_brakes),
        )
        self._set_initial_conditions()
        self.trim = self._trim()
        self.pilot = ScriptedPilot(scenario, self.dt, self.trim)
        self.row = np.zeros(CUE_SIZE)
        self.par = np.zeros(_PAR_SIZE)
        self.par[_DT], self.par[_N_STEPS] = self.dt, self.n_steps
        self.par[_GROUND_CONTACT] = 1.0 if scenario.ground_contact else 0.0
        self.par[_TWO] = 2.0
        self.par[_EYE : _EYE + 3] = eyepoint
        self.st = np.zeros(_ST_SIZE)
        self.st[_WAS_ON_GROUND] = 1.0 if scenario.initial.on_ground else 0.0
        self._x = np.zeros(len(STATE_PROPERTIES))
        self._sample = AircraftCues(0.0, self.row)
        self.k = 0
        self.end: FlightEnd | None = None
        self.events: list[tuple[float, str, str]] = []

    @property
    def was_on_ground(self) -> bool:
        """Whether the main gear was on the ground at the last sample."""
        return self.st[_WAS_ON_GROUND] != 0.0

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
        if code and self._report(code):
            return None
        sample = self._sample
        sample.t = self.k * self.dt
        self._act()
        self.k += 1
        return sample

    def _sense(self) -> int:
        """Read the JSBSim state into ``x`` and run :func:`flight_step`; return its code."""
        x = self._x
        # struct packs the values straight into x's buffer (checking its size): about a
        # microsecond a step less than ``x[:] = [...]``, which converts them one by one.
        self._pack_into(x, 0, *map(operator.call, self._getters))
        return flight_step(self.par, self.st, x, self.row, self.pilot.par, self.pilot.st)

    def _act(self) -> None:
        """Write the pilot's controls to JSBSim and run it one step."""
        st = self.st.tolist()
        for i, set_value in self._writes:
            set_value(st[i])
        self.fdm.run()

    def _report(self, code: int) -> bool:
        """Turn :func:`flight_step`'s code into events and an end; True if it ended."""
        end = code & END_MASK
        if end == END_ALREADY:
            return True
        t = self.k * self.dt
        row = self.row.tolist()
        if code & EV_TOUCHDOWN:
            sink = -row[15]
            self.events.append((t, "touchdown", f"main gear contact, sink rate {sink:.2f} m/s"))
        if code & EV_LIFTOFF:
            self.events.append((t, "liftoff", f"airborne at {row[12] / KT:.1f} kt"))
        if end:
            self.end = self._end(end, t, row)
            return True
        if code & EV_SEGMENT:
            self.events.append((t, "segment", f"segment {self.pilot.fired} started"))
        return False

    def _end(self, end: int, t: float, row: list[float]) -> FlightEnd:
        if end == END_COMPLETED:
            return FlightEnd("completed", t, "scenario completed")
        if end == END_NONFINITE:
            return FlightEnd("fault_nonfinite", t, "the flight model's state is not finite")
        if end == END_RATES:
            rate = max(abs(row[3]), abs(row[4]), abs(row[5]))
            return FlightEnd(
                "fault_rates", t, f"body rate {math.degrees(rate):.0f} deg/s is beyond sense"
            )
        if end == END_FORCE:
            f = math.sqrt(row[0] ** 2 + row[1] ** 2 + row[2] ** 2)
            return FlightEnd(
                "fault_rates", t, f"specific force {f / 9.80665:.1f} g is beyond sense"
            )
        if end == END_UNEXPECTED_CONTACT:
            return FlightEnd("crash", t, "the aircraft touched the ground unexpectedly")
        if end == END_HARD_CONTACT:
            return FlightEnd("crash", t, f"ground contact at {-row[15]:.1f} m/s sink rate")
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
