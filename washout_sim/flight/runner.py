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
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import jsbsim
import numpy as np

from washout_sim.flight.fdm import FdmError, captured_output, open_fdm
from washout_sim.flight.pilot import Controls, PilotInput, ScriptedPilot
from washout_sim.flight.scenario import TURBULENCE_SEVERITY, Scenario
from washout_sim.frames import FT, KT

__all__ = ["CUE_FIELDS", "AircraftCues", "FlightEnd", "Flight", "fly"]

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
#: JSBSim properties :meth:`Flight._read` reads every step.
STATE_PROPERTIES: tuple[str, ...] = (
    "inertia/mass-slugs",
    "inertia/cg-x-in",
    "inertia/cg-y-in",
    "inertia/cg-z-in",
    "metrics/eyepoint-x-in",
    "metrics/eyepoint-y-in",
    "metrics/eyepoint-z-in",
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

    Parameters
    ----------
    scenario : Scenario
    workdir : pathlib.Path
        Where JSBSim may write output files.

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
        self._get = {name: self._node(pm, name).get_double_value for name in STATE_PROPERTIES}
        self._wow = tuple(self._get[f"gear/unit[{i}]/WOW"] for i in range(GEAR_UNITS))
        n_engines = self.fdm.get_propulsion().get_num_engines()
        # Engine 0's property has no index.
        throttle_props = ["fcs/throttle-cmd-norm"] + [
            f"fcs/throttle-cmd-norm[{i}]" for i in range(1, n_engines)
        ]
        self._set_elevator = self._node(pm, "fcs/elevator-cmd-norm").set_double_value
        self._set_aileron = self._node(pm, "fcs/aileron-cmd-norm").set_double_value
        self._set_rudder = self._node(pm, "fcs/rudder-cmd-norm").set_double_value
        self._set_throttles = [self._node(pm, p).set_double_value for p in throttle_props]
        self._set_brakes = [
            self._node(pm, p).set_double_value
            for p in ("fcs/left-brake-cmd-norm", "fcs/right-brake-cmd-norm")
        ]
        self._set_initial_conditions()
        self.trim = self._trim()
        self.pilot = ScriptedPilot(scenario, self.dt, self.trim)
        self.row = np.zeros(CUE_SIZE)
        # Item stores through a memoryview skip numpy's scalar indexing: under half the cost.
        self._row_view = memoryview(self.row)
        self.pin = PilotInput()
        self.k = 0
        self.end: FlightEnd | None = None
        self.events: list[tuple[float, str, str]] = []
        self.was_on_ground = scenario.initial.on_ground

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
    def _read(self) -> tuple[float, ...]:
        """Fill :attr:`row` and :attr:`pin` from the current JSBSim state.

        Returns
        -------
        tuple of float
            The values written to ``row[:21]`` (all but the controls): the watchdog's input.
        """
        get = self._get
        m = get["inertia/mass-slugs"]()
        w = (
            get["velocities/pi-rad_sec"](),
            get["velocities/qi-rad_sec"](),
            get["velocities/ri-rad_sec"](),
        )
        wd = (
            get["accelerations/pidot-rad_sec2"](),
            get["accelerations/qidot-rad_sec2"](),
            get["accelerations/ridot-rad_sec2"](),
        )
        # Eyepoint from the centre of gravity, structural (x aft, z up) -> body (ft).
        rx = -(get["metrics/eyepoint-x-in"]() - get["inertia/cg-x-in"]()) / 12.0
        ry = (get["metrics/eyepoint-y-in"]() - get["inertia/cg-y-in"]()) / 12.0
        rz = -(get["metrics/eyepoint-z-in"]() - get["inertia/cg-z-in"]()) / 12.0
        # w x r and w x (w x r), written out: this runs every step.
        cx, cy, cz = w[1] * rz - w[2] * ry, w[2] * rx - w[0] * rz, w[0] * ry - w[1] * rx
        fx = get["forces/fbx-total-lbs"]() / m + (wd[1] * rz - wd[2] * ry) + (w[1] * cz - w[2] * cy)
        fy = get["forces/fby-total-lbs"]() / m + (wd[2] * rx - wd[0] * rz) + (w[2] * cx - w[0] * cz)
        fz = get["forces/fbz-total-lbs"]() / m + (wd[0] * ry - wd[1] * rx) + (w[0] * cy - w[1] * cx)
        p = get["velocities/p-rad_sec"]()
        q = get["velocities/q-rad_sec"]()
        r = get["velocities/r-rad_sec"]()
        phi = get["attitude/phi-rad"]()
        theta = get["attitude/theta-rad"]()
        psi = get["attitude/psi-rad"]()
        vc = get["velocities/vc-fps"]() * FT
        agl = get["position/h-agl-ft"]() * FT
        psi_dot = get["velocities/psidot-rad_sec"]()
        gamma = get["flight-path/gamma-rad"]()
        alpha = get["aero/alpha-rad"]()
        beta = get["aero/beta-rad"]()
        on_ground = any(wow() > 0.5 for wow in self._wow)
        state = (
            fx * FT,
            fy * FT,
            fz * FT,
            p,
            q,
            r,
            get["accelerations/pdot-rad_sec2"](),
            get["accelerations/qdot-rad_sec2"](),
            get["accelerations/rdot-rad_sec2"](),
            phi,
            theta,
            psi,
            vc,
            get["position/h-sl-ft"]() * FT,
            agl,
            get["velocities/h-dot-fps"]() * FT,
            psi_dot,
            gamma,
            alpha,
            beta,
            1.0 if on_ground else 0.0,
        )
        view = self._row_view
        for i, value in enumerate(state):
            view[i] = value
        pin = self.pin
        pin.t = self.k * self.dt
        pin.phi, pin.theta, pin.psi, pin.p, pin.q, pin.r = phi, theta, psi, p, q, r
        pin.gamma, pin.alpha, pin.beta = gamma, alpha, beta
        pin.psi_dot, pin.airspeed, pin.agl, pin.on_ground = psi_dot, vc, agl, on_ground
        return state

    def _watchdog(self, state: tuple[float, ...]) -> FlightEnd | None:
        """Check ``state`` (as :meth:`_read` returns it): the end it calls for, or ``None``."""
        t = self.k * self.dt
        # A finite sum has only finite terms (inf and NaN propagate); a non-finite one may
        # also be an overflow, so only then test term by term.
        if not math.isfinite(sum(state)) and not all(map(math.isfinite, state)):
            return FlightEnd("fault_nonfinite", t, "the flight model's state is not finite")
        rate = max(abs(state[3]), abs(state[4]), abs(state[5]))
        if rate > MAX_RATE_RAD_S:
            return FlightEnd(
                "fault_rates", t, f"body rate {math.degrees(rate):.0f} deg/s is beyond sense"
            )
        f = math.sqrt(state[0] ** 2 + state[1] ** 2 + state[2] ** 2)
        if f > MAX_SPECIFIC_FORCE:
            return FlightEnd(
                "fault_rates", t, f"specific force {f / 9.80665:.1f} g is beyond sense"
            )
        on_ground = state[20] > 0.5
        if on_ground and not self.was_on_ground:
            sink = -state[15]
            if not self.scenario.ground_contact:
                return FlightEnd("crash", t, "the aircraft touched the ground unexpectedly")
            if sink > MAX_SINK_AT_CONTACT_MPS:
                return FlightEnd("crash", t, f"ground contact at {sink:.1f} m/s sink rate")
            self.events.append((t, "touchdown", f"main gear contact, sink rate {sink:.2f} m/s"))
        if not on_ground and self.was_on_ground:
            self.events.append((t, "liftoff", f"airborne at {state[12] / KT:.1f} kt"))
        if state[14] < -1.0:
            return FlightEnd("crash", t, "the aircraft is below the terrain")
        self.was_on_ground = on_ground
        return None

    def step(self) -> AircraftCues | None:
        """Read sample ``k``, let the pilot act, advance JSBSim one step.

        Returns
        -------
        AircraftCues or None
            The sample, or ``None`` once the flight has ended (see :attr:`end`).
        """
        if self.end is not None:
            return None
        if self.k >= self.n_steps:
            self.end = FlightEnd("completed", self.k * self.dt, "scenario completed")
            return None
        end = self._watchdog(self._read())
        if end is not None:
            self.end = end
            return None
        c = self.pilot.step(self.pin)
        if self.pilot.fired is not None:
            self.events.append((self.pin.t, "segment", f"segment {self.pilot.fired} started"))
        self._set_elevator(c.elevator)
        self._set_aileron(c.aileron)
        self._set_rudder(c.rudder)
        for set_throttle in self._set_throttles:
            set_throttle(c.throttle)
        for set_brake in self._set_brakes:
            set_brake(c.brake)
        view = self._row_view
        view[21], view[22], view[23], view[24] = c.elevator, c.aileron, c.rudder, c.throttle
        sample = AircraftCues(self.k * self.dt, self.row)
        self.fdm.run()
        self.k += 1
        return sample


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
