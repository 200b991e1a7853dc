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
)
from washout_sim.flight.scenario import TURBULENCE_SEVERITY, Scenario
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


def _flight_kernel():
    """:func:`~washout_sim.flight.flight_kernel.flight_step`, built ahead of time if it is
    (:mod:`washout_sim.infra.aot`: then this process imports no numba), else the JIT's."""
    from washout_sim.infra.aot import kernel

    built = kernel("flight_step")
    if built is not None:
        return built
    from washout_sim.flight.flight_kernel import flight_step

    return flight_step


def sample_times(t_ns: np.ndarray, i: int, k0: int, k1: int, dt: float) -> None:
    """Write the times of samples ``k0 .. k1 - 1`` into ``t_ns[i:]``, ns: ``(k dt) 1e9``
    rounded half to even, as Python's ``round()`` of the same float."""
    t_ns[i : i + k1 - k0] = np.rint(np.arange(k0, k1) * dt * 1e9)


def _fits(a: object, size: int) -> bool:
    return (
        isinstance(a, np.ndarray)
        and a.dtype == np.float64
        and a.shape == (size,)
        and a.flags.c_contiguous
        and a.flags.aligned
    )


def _check_rows(rows: np.ndarray, t_ns: np.ndarray, i: int, n: int) -> None:
    ok = (
        isinstance(rows, np.ndarray)
        and rows.dtype == np.float64
        and rows.ndim == 2
        and rows.shape[1] == CUE_SIZE
        and rows.flags.c_contiguous
        and rows.flags.aligned
        and isinstance(t_ns, np.ndarray)
        and t_ns.dtype == np.int64
        and t_ns.shape[0] >= n
        and 0 <= i <= n <= rows.shape[0]
    )
    if not ok:
        raise ValueError(
            f"Flight.fill needs rows: C-contiguous float64 (m, {CUE_SIZE}), t_ns: int64 (m,), "
            f"0 <= i <= n <= m (got rows {getattr(rows, 'shape', None)}, i={i}, n={n})"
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
        self._kernel = _flight_kernel()
        self._ok_par = self._ok_st = self._ok_row = None  # the arrays last found fit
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
            The rows to fill, ``i <= n <= m``.

        Returns
        -------
        int
            The index after the last sample written, ``i`` plus the steps taken (:attr:`k`
            grew by as many): ``n``, or less when the flight has ended (:attr:`end` set;
            that step's sample is not written) or when a step added :attr:`events` (they
            belong before its sample, the last one written). An exception (a stop) leaves
            the samples of the steps taken written, not their times
            (:func:`sample_times` writes them).
        """
        st, par, table, act = self.st, self.par, self._table, self._act
        _check_rows(rows, t_ns, i, n)
        if par is not self._ok_par or st is not self._ok_st:
            self._check(par, st)
        pack, at, getters, call = self._pack_into, self._values_at, self._getters, operator.call
        kernel, k0, n_events = self._kernel, self.k, len(self.events)
        for j in range(i, n):
            pack(st, at, *map(call, getters))
            row = rows[j]
            code = kernel(par, st, row, table)
            if code and self._report(code, row):
                break
            act()
            self.k += 1
            if code and len(self.events) > n_events:
                break
        sample_times(t_ns, i, k0, self.k, self.dt)
        return i + self.k - k0

    def _sense(self) -> int:
        """Read the JSBSim state into ``st`` and run :func:`flight_step`; return its code."""
        st, par, row = self.st, self.par, self.row
        if par is not self._ok_par or st is not self._ok_st or row is not self._ok_row:
            self._check(par, st, row)
        # struct packs the values straight into st's buffer (checking its size): about a
        # microsecond a step less than ``x[:] = [...]``, which converts them one by one.
        self._pack_into(st, self._values_at, *map(operator.call, self._getters))
        return self._kernel(par, st, row, self._table)

    def _check(self, par: np.ndarray, st: np.ndarray, row: np.ndarray | None = None) -> None:
        """That the arrays are what the kernel was built for (one built ahead of time
        checks nothing: a wrong array would be a crash); remembered until one changes."""
        arrays = [("par", par, FLIGHT_PAR.size), ("st", st, FLIGHT_ST.size)]
        if row is not None:
            arrays.append(("row", row, CUE_SIZE))
        for name, a, size in arrays:
            if not _fits(a, size):
                raise ValueError(f"Flight.{name} must be a C-contiguous float64 array of {size}")
        self._ok_par, self._ok_st = par, st
        if row is not None:
            self._ok_row = row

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
