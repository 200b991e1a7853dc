"""Scenario files: one manoeuvre each, as TOML, validated strictly.

Format (keys carry their unit; see the README for the full reference)::

    name = "level-to-climb"
    description = "Level flight, then a climb (the seed paper's Fig. 4-6 case)"
    aircraft = "c172p"
    duration_s = 40.0
    rate_hz = 120              # loop rate; JSBSim steps at the same rate
    ground_contact = false     # true when touching the ground is part of the manoeuvre

    [initial]
    altitude_ft = 3000.0       # above sea level (ignored when on_ground)
    airspeed_kt = 100.0        # calibrated
    heading_deg = 0.0
    flight_path_deg = 0.0
    on_ground = false
    terrain_elevation_ft = 0.0

    [turbulence]               # optional: JSBSim's MIL-F-8785C (Tustin) model
    severity = "moderate"      # light | moderate | severe
    wind_at_20ft_kt = 15.0
    seed = 1

    [[segment]]                # targets from this point on; unnamed ones carry over
    at_s = 10.0                # or: airspeed_above_kt = 55 / agl_below_ft = 20
    ramp_s = 2.0               # reach the new targets linearly over this time
    flight_path_deg = 5.0      # or pitch_deg
    bank_deg = 0.0             # or heading_rate_deg_s
    airspeed_kt = 100.0        # or throttle (0..1)
    brake = 0.0                # 0..1, on the ground
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from washout_sim.flight.fdm import available_aircraft
from washout_sim.infra.bundled import bundled_path, bundled_scenarios, data_dir, nothing_found
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import TableReader, load_toml

__all__ = [
    "Initial",
    "Turbulence",
    "Segment",
    "Scenario",
    "load_scenario",
    "scenario_dir",
    "find_scenario",
    "list_scenarios",
    "TARGET_KEYS",
]

#: Pilot targets a segment may set, with (unit suffix stripped) valid ranges.
TARGET_KEYS: dict[str, tuple[float, float]] = {
    "flight_path_deg": (-30.0, 45.0),
    "pitch_deg": (-30.0, 60.0),
    "bank_deg": (-80.0, 80.0),
    "heading_rate_deg_s": (-40.0, 40.0),
    "airspeed_kt": (30.0, 600.0),
    "throttle": (0.0, 1.0),
    "brake": (0.0, 1.0),
}
#: Pairs of targets that are alternatives for the same pilot axis.
EXCLUSIVE = (
    ("flight_path_deg", "pitch_deg"),
    ("bank_deg", "heading_rate_deg_s"),
    ("airspeed_kt", "throttle"),
)
TURBULENCE_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}


@dataclass(frozen=True)
class Initial:
    """Initial conditions (edge units: ft, kt, deg)."""

    altitude_ft: float = 3000.0
    airspeed_kt: float = 100.0
    heading_deg: float = 0.0
    flight_path_deg: float = 0.0
    on_ground: bool = False
    terrain_elevation_ft: float = 0.0
    latitude_deg: float = 37.6189
    longitude_deg: float = -122.3750


@dataclass(frozen=True)
class Turbulence:
    """JSBSim MIL-F-8785C turbulence (``atmosphere/turb-type`` 3)."""

    severity: str = "moderate"
    wind_at_20ft_kt: float = 15.0
    seed: int = 1


@dataclass(frozen=True)
class Segment:
    """Pilot targets from a trigger on; targets not named carry over from earlier segments."""

    at_s: float | None = None
    airspeed_above_kt: float | None = None
    agl_below_ft: float | None = None
    ramp_s: float = 0.0
    targets: tuple[tuple[str, float], ...] = ()

    def target(self, key: str) -> float | None:
        """The value this segment sets for ``key``, if any."""
        return dict(self.targets).get(key)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario."""

    name: str
    description: str
    aircraft: str
    duration_s: float
    rate_hz: float = 120.0
    ground_contact: bool = False
    initial: Initial = field(default_factory=Initial)
    turbulence: Turbulence | None = None
    segments: tuple[Segment, ...] = ()
    path: Path | None = None

    @property
    def dt(self) -> float:
        """Loop step, s."""
        return 1.0 / self.rate_hz

    @property
    def n_steps(self) -> int:
        """Number of loop steps in the run."""
        return int(round(self.duration_s * self.rate_hz))


def scenario_dir() -> Path | None:
    """The folder of bundled scenarios of this install
    (:func:`washout_sim.infra.bundled.data_dir`)."""
    d = data_dir()
    return None if d is None else bundled_path(d)


def list_scenarios() -> list[Path]:
    """Paths of the bundled scenarios, sorted by name (empty for an install without them)."""
    return [bundled_path(f) for f in bundled_scenarios()]


def find_scenario(name_or_path: str) -> Path:
    """Resolve a scenario name (``level-to-climb``) or a path to a ``.toml`` file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ConfigError("scenario file not found", file=str(p))
        return p
    bundled = bundled_scenarios()
    for f in bundled:
        if f.name == f"{name_or_path}.toml":
            return bundled_path(f)
    if not bundled:
        raise ConfigError(f"unknown scenario {name_or_path!r}: {nothing_found()}")
    names = ", ".join(f.name.removesuffix(".toml") for f in bundled)
    raise ConfigError(f"unknown scenario {name_or_path!r}; bundled: {names}")


def _segment(r: TableReader) -> Segment:
    triggers = [k for k in ("at_s", "airspeed_above_kt", "agl_below_ft") if r.has(k)]
    if len(triggers) != 1:
        raise r.error(
            "at_s", "a segment needs exactly one trigger: at_s, airspeed_above_kt or agl_below_ft"
        )
    trig = {k: r.number(k, lo=0.0) for k in triggers}
    ramp = r.number("ramp_s", 0.0, lo=0.0, hi=600.0)
    targets = []
    for key, (lo, hi) in TARGET_KEYS.items():
        if r.has(key):
            targets.append((key, r.number(key, lo=lo, hi=hi)))
    for a, b in EXCLUSIVE:
        if r.has(a) and r.has(b):
            raise r.error(b, f"set either {a} or {b} in one segment, not both")
    r.check_unknown()
    return Segment(ramp_s=ramp, targets=tuple(targets), **trig)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A bundled scenario's name or a path to a TOML file.

    Raises
    ------
    ConfigError
        Naming the file, line and key, for syntax errors, unknown keys, wrong types,
        values out of range and unknown aircraft.
    """
    path = find_scenario(str(name_or_path))
    data, text = load_toml(path)
    r = TableReader(data, file=path, text=text)
    name = r.string("name", path.stem)
    description = r.string("description", "")
    aircraft = r.string("aircraft")
    known = available_aircraft()
    if aircraft not in known:
        raise r.error("aircraft", f"unknown aircraft {aircraft!r} (JSBSim ships {len(known)})")
    duration = r.number("duration_s", lo=0.0, hi=3600.0, lo_open=True)
    rate = r.number("rate_hz", 120.0, lo=10.0, hi=1000.0)
    ground = r.boolean("ground_contact", False)
    ri = r.table("initial")
    d = Initial()
    initial = Initial(
        altitude_ft=ri.number("altitude_ft", d.altitude_ft, lo=-1000.0, hi=60000.0),
        airspeed_kt=ri.number("airspeed_kt", d.airspeed_kt, lo=0.0, hi=800.0),
        heading_deg=ri.number("heading_deg", d.heading_deg, lo=-360.0, hi=360.0),
        flight_path_deg=ri.number("flight_path_deg", d.flight_path_deg, lo=-30.0, hi=30.0),
        on_ground=ri.boolean("on_ground", d.on_ground),
        terrain_elevation_ft=ri.number(
            "terrain_elevation_ft", d.terrain_elevation_ft, lo=-1000.0, hi=20000.0
        ),
        latitude_deg=ri.number("latitude_deg", d.latitude_deg, lo=-89.0, hi=89.0),
        longitude_deg=ri.number("longitude_deg", d.longitude_deg, lo=-180.0, hi=180.0),
    )
    ri.check_unknown()
    if not initial.on_ground and initial.airspeed_kt < 30.0:
        raise ri.error("airspeed_kt", "an airborne start needs at least 30 kt")
    turbulence = None
    if r.has("turbulence"):
        rt = r.table("turbulence")
        dt_ = Turbulence()
        seed = rt.number("seed", dt_.seed, lo=0, hi=2**31 - 1)
        if seed != int(seed):
            raise rt.error("seed", "must be an integer")
        turbulence = Turbulence(
            severity=rt.string("severity", dt_.severity, choices=TURBULENCE_SEVERITY),
            wind_at_20ft_kt=rt.number("wind_at_20ft_kt", dt_.wind_at_20ft_kt, lo=0.0, hi=100.0),
            seed=int(seed),
        )
        rt.check_unknown()
    segments = tuple(_segment(s) for s in r.tables("segment"))
    r.check_unknown()
    return Scenario(
        name=name,
        description=description,
        aircraft=aircraft,
        duration_s=duration,
        rate_hz=rate,
        ground_contact=ground,
        initial=initial,
        turbulence=turbulence,
        segments=segments,
        path=path,
    )
