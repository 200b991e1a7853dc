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
        If the aircraft cannot be loaded or trimmed.
    """

    def __init__(self, scenario: Scenario, workdir: Path) -> None:
        self.scenario = scenario
        self.dt = scenario.dt
        self.fdm = open_fdm(scenario.aircraft, self.dt, workdir)
        n_engines = self.fdm.get_propulsion().get_num_engines()
        # Engine 0's property has no index; writing a misspelled one would silently create it.
        self.throttle_props = ["fcs/throttle-cmd-norm"] + [
            f"fcs/throttle-cmd-norm[{i}]" for i in range(1, n_engines)
        ]
        self._set_initial_conditions()
        self.trim = self._trim()
        self.pilot = ScriptedPilot(scenario, self.dt, self.trim)
        self.row = np.zeros(CUE_SIZE)
        self.pin = PilotInput()
        self.k = 0
        self.end: FlightEnd | None = None
        self.events: list[tuple[float, str, str]] = []
        self.was_on_ground = scenario.initial.on_ground

    # -- set-up ---------------------------------------------------------------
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
    def _read(self) -> None:
        """Fill :attr:`row` and :attr:`pin` from the current JSBSim state."""
        fdm, row = self.fdm, self.row
        m = fdm["inertia/mass-slugs"]
        w = (
            fdm["velocities/pi-rad_sec"],
            fdm["velocities/qi-rad_sec"],
            fdm["velocities/ri-rad_sec"],
        )
        wd = (
            fdm["accelerations/pidot-rad_sec2"],
            fdm["accelerations/qidot-rad_sec2"],
            fdm["accelerations/ridot-rad_sec2"],
        )
        # Eyepoint from the centre of gravity, structural (x aft, z up) -> body (ft).
        rx = -(fdm["metrics/eyepoint-x-in"] - fdm["inertia/cg-x-in"]) / 12.0
        ry = (fdm["metrics/eyepoint-y-in"] - fdm["inertia/cg-y-in"]) / 12.0
        rz = -(fdm["metrics/eyepoint-z-in"] - fdm["inertia/cg-z-in"]) / 12.0
        # w x r and w x (w x r), written out: this runs every step.
        cx, cy, cz = w[1] * rz - w[2] * ry, w[2] * rx - w[0] * rz, w[0] * ry - w[1] * rx
        fx = fdm["forces/fbx-total-lbs"] / m + (wd[1] * rz - wd[2] * ry) + (w[1] * cz - w[2] * cy)
        fy = fdm["forces/fby-total-lbs"] / m + (wd[2] * rx - wd[0] * rz) + (w[2] * cx - w[0] * cz)
        fz = fdm["forces/fbz-total-lbs"] / m + (wd[0] * ry - wd[1] * rx) + (w[0] * cy - w[1] * cx)
        row[0], row[1], row[2] = fx * FT, fy * FT, fz * FT
        p, q, r = (
            fdm["velocities/p-rad_sec"],
            fdm["velocities/q-rad_sec"],
            fdm["velocities/r-rad_sec"],
        )
        row[3], row[4], row[5] = p, q, r
        row[6], row[7], row[8] = (
            fdm["accelerations/pdot-rad_sec2"],
            fdm["accelerations/qdot-rad_sec2"],
            fdm["accelerations/rdot-rad_sec2"],
        )
        phi, theta, psi = (
            fdm["attitude/phi-rad"],
            fdm["attitude/theta-rad"],
            fdm["attitude/psi-rad"],
        )
        row[9], row[10], row[11] = phi, theta, psi
        vc = fdm["velocities/vc-fps"] * FT
        agl = fdm["position/h-agl-ft"] * FT
        on_ground = any(fdm[f"gear/unit[{i}]/WOW"] > 0.5 for i in range(3))
        row[12] = vc
        row[13] = fdm["position/h-sl-ft"] * FT
        row[14] = agl
        row[15] = fdm["velocities/h-dot-fps"] * FT
        row[16] = fdm["velocities/psidot-rad_sec"]
        row[17] = fdm["flight-path/gamma-rad"]
        row[18] = fdm["aero/alpha-rad"]
        row[19] = fdm["aero/beta-rad"]
        row[20] = 1.0 if on_ground else 0.0
        pin = self.pin
        pin.t = self.k * self.dt
        pin.phi, pin.theta, pin.psi, pin.p, pin.q, pin.r = phi, theta, psi, p, q, r
        pin.gamma, pin.alpha, pin.beta = row[17], row[18], row[19]
        pin.psi_dot, pin.airspeed, pin.agl, pin.on_ground = row[16], vc, agl, on_ground

    def _watchdog(self) -> FlightEnd | None:
        row, t = self.row, self.k * self.dt
        if not np.isfinite(row[:20]).all():
            return FlightEnd("fault_nonfinite", t, "the flight model's state is not finite")
        rate = max(abs(row[3]), abs(row[4]), abs(row[5]))
        if rate > MAX_RATE_RAD_S:
            return FlightEnd(
                "fault_rates", t, f"body rate {math.degrees(rate):.0f} deg/s is beyond sense"
            )
        f = math.sqrt(row[0] ** 2 + row[1] ** 2 + row[2] ** 2)
        if f > MAX_SPECIFIC_FORCE:
            return FlightEnd(
                "fault_rates", t, f"specific force {f / 9.80665:.1f} g is beyond sense"
            )
        on_ground = row[20] > 0.5
        if on_ground and not self.was_on_ground:
            sink = -row[15]
            if not self.scenario.ground_contact:
                return FlightEnd("crash", t, "the aircraft touched the ground unexpectedly")
            if sink > MAX_SINK_AT_CONTACT_MPS:
                return FlightEnd("crash", t, f"ground contact at {sink:.1f} m/s sink rate")
            self.events.append((t, "touchdown", f"main gear contact, sink rate {sink:.2f} m/s"))
        if not on_ground and self.was_on_ground:
            self.events.append((t, "liftoff", f"airborne at {row[12] / KT:.1f} kt"))
        if row[14] < -1.0:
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
        if self.k >= self.scenario.n_steps:
            self.end = FlightEnd("completed", self.k * self.dt, "scenario completed")
            return None
        self._read()
        end = self._watchdog()
        if end is not None:
            self.end = end
            return None
        c = self.pilot.step(self.pin)
        if self.pilot.fired is not None:
            self.events.append((self.pin.t, "segment", f"segment {self.pilot.fired} started"))
        fdm, row = self.fdm, self.row
        fdm["fcs/elevator-cmd-norm"] = c.elevator
        fdm["fcs/aileron-cmd-norm"] = c.aileron
        fdm["fcs/rudder-cmd-norm"] = c.rudder
        for prop in self.throttle_props:
            fdm[prop] = c.throttle
        fdm["fcs/left-brake-cmd-norm"] = c.brake
        fdm["fcs/right-brake-cmd-norm"] = c.brake
        row[21], row[22], row[23], row[24] = c.elevator, c.aileron, c.rudder, c.throttle
        sample = AircraftCues(self.k * self.dt, row)
        fdm.run()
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
