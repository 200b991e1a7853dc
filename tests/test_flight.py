"""JSBSim flight runner: same-step cues, pilot, scenarios, watchdog, determinism (real JSBSim)."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import SCENARIOS
from washout_sim.flight import runner
from washout_sim.flight.fdm import FdmError, available_aircraft, open_fdm
from washout_sim.flight.pilot import PilotInput, TargetSchedule
from washout_sim.flight.runner import CUE_SLICES, Flight, fly
from washout_sim.flight.scenario import Segment, list_scenarios, load_scenario
from washout_sim.infra.config_error import ConfigError
from washout_sim.maths.frames import FT, KT, G


@pytest.fixture(scope="module")
def flights():
    """Each bundled scenario flown once: name -> (t, cues, end, events)."""
    return {name: fly(load_scenario(name)) for name in SCENARIOS}


def col(cues: np.ndarray, name: str) -> np.ndarray:
    return cues[:, CUE_SLICES[name]]


def test_bundled_scenarios_are_the_issue_list():
    assert {p.stem for p in list_scenarios()} >= set(SCENARIOS)


def test_aircraft_ship_with_the_wheel():
    assert {"c172p", "737", "f16"} <= set(available_aircraft())


def test_same_step_specific_force_equals_jsbsim_pilot_accel_one_step_later(tmp_path: Path):
    """JSBSim's a-pilot lags the state by one step (REFERENCE.md); ours must not.

    Our f_A at step k is computed from the forces and rates of step k; JSBSim publishes the
    same quantity only after the next run(). Up to its mixing of step-k accelerations with
    step-(k+1) rates in the centripetal term, they must agree.
    """
    sc = load_scenario("pull-up")  # large, fast-changing cues
    fl = Flight(sc, tmp_path)
    ours, jsb = [], []
    for _ in range(int(8.0 * sc.rate_hz)):
        s = fl.step()
        assert s is not None
        ours.append(s["specific_force"].copy())
        fdm = fl.fdm
        jsb.append(
            [fdm[f"accelerations/a-pilot-{a}-ft_sec2"] * FT for a in "xyz"]
        )  # after run(): sample k's value
    ours_a, jsb_a = np.array(ours), np.array(jsb)
    # jsb_a[k] was read after stepping from sample k, i.e. it is JSBSim's value for sample k.
    err = np.abs(ours_a - jsb_a).max()
    assert err < 0.05, err
    # And it is really one step behind the state: using it as same-step would be worse.
    lagged = np.abs(ours_a[1:] - jsb_a[:-1]).max()
    assert lagged > 5 * err


def test_level_flight_specific_force(flights):
    t, c, end, _ = flights["level-to-climb"]
    m = (t > 1.0) & (t < 9.0)
    f = col(c, "specific_force")[m]
    assert np.abs(f - [0.0, 0.0, -G]).max() < 0.2


def test_level_to_climb_climbs(flights):
    t, c, end, _ = flights["level-to-climb"]
    assert end.completed
    gamma = np.degrees(col(c, "flight_path_rad")[:, 0])
    assert abs(gamma[t < 9.0]).max() < 0.5
    assert abs(gamma[t > 25.0].mean() - 5.0) < 0.5
    alt = col(c, "altitude_m")[:, 0]
    assert alt[-1] - alt[0] > 50.0
    # The pull into the climb is a positive load-factor onset: f_z more negative than -g.
    assert col(c, "specific_force")[(t > 10) & (t < 14), 2].min() < -G - 1.0


def test_steady_level_turn_specific_force(flights):
    """|f_A| = g / cos(phi) in a steady level turn (issue 2), within 3 %."""
    t, c, end, _ = flights["coordinated-turn"]
    assert end.completed
    m = (t > 20.0) & (t < 38.0)
    phi = col(c, "attitude")[m, 0]
    assert np.degrees(phi).min() > 28.0
    f = np.linalg.norm(col(c, "specific_force")[m], axis=1)
    ratio = f / (G / np.cos(phi))
    assert np.abs(ratio - 1.0).max() < 0.03
    # Coordinated: little lateral specific force.
    assert np.abs(col(c, "specific_force")[m, 1]).max() < 0.5


def test_yaw_ramp_heading_rate(flights):
    t, c, end, _ = flights["yaw-ramp"]
    m = (t >= 10.0) & (t <= 20.0)
    rate = np.degrees(col(c, "heading_rate_rad_s")[m, 0])
    assert np.abs(rate - 15.0).max() <= 1.5
    assert abs(np.degrees(col(c, "heading_rate_rad_s")[-1, 0])) < 1.0  # and back


def test_pull_up_is_sharp(flights):
    t, c, end, _ = flights["pull-up"]
    assert end.completed
    nz = -col(c, "specific_force")[:, 2] / G
    assert nz.max() > 3.5
    assert np.degrees(col(c, "attitude")[:, 1]).max() > 25.0
    onset = np.diff(nz) * (1.0 / t[1])
    assert onset.max() > 2.0  # g/s


def test_takeoff_lifts_off(flights):
    t, c, end, events = flights["takeoff"]
    assert end.completed
    kinds = [k for _, k, _ in events]
    assert "liftoff" in kinds
    assert col(c, "on_ground")[0, 0] == 1.0
    assert col(c, "height_agl_m")[-1, 0] > 15.0
    assert col(c, "on_ground")[-1, 0] == 0.0
    # The ground roll accelerates forward: f_x > 0 in the body.
    assert col(c, "specific_force")[(t > 4) & (t < 12), 0].mean() > 1.0


def test_touchdown_bump(flights):
    t, c, end, events = flights["touchdown"]
    assert end.completed
    touch = [et for et, k, _ in events if k == "touchdown"]
    assert touch, events
    assert col(c, "on_ground")[-1, 0] == 1.0
    # The main-gear contact is a vertical bump: |f_z + g| peaks right after contact.
    m = (t >= touch[0]) & (t < touch[0] + 1.0)
    assert np.abs(col(c, "specific_force")[m, 2] + G).max() > 0.5


def test_turbulence_moves_the_aircraft(flights):
    t, c, end, _ = flights["turbulence-cruise"]
    assert end.completed
    fz = col(c, "specific_force")[:, 2]
    assert fz.std() > 0.5  # moderate turbulence: several tenths of a g
    assert abs(fz.mean() + G) < 0.3  # still level on average
    alt = col(c, "altitude_m")[:, 0]
    assert np.ptp(alt) < 100.0


def test_one_sample_per_step_at_the_loop_rate(flights):
    for name, (t, _c, end, _) in flights.items():
        sc = load_scenario(name)
        assert end.completed, (name, end)
        assert len(t) == sc.n_steps
        np.testing.assert_allclose(np.diff(t), 1.0 / sc.rate_hz, rtol=1e-12)


def test_deterministic(flights):
    """Same scenario, same samples, bit for bit (turbulence is seeded)."""
    t, c, _, _ = fly(load_scenario("turbulence-cruise"))
    t0, c0, _, _ = flights["turbulence-cruise"]
    assert np.array_equal(c, c0)


def _by_steps(sc, wd: Path):
    """Samples, times (ns) and events with the index of the sample each comes before, as
    ``fly`` recorded them step by step (an ending step's events go with the end)."""
    fl, rows, t_ns, events = Flight(sc, wd), [], [], []
    while (s := fl.step()) is not None:
        events += [(len(rows), *e) for e in fl.events[len(events) :]]
        rows.append(s.row.copy())
        t_ns.append(round(s.t * 1e9))
    return np.array(rows), np.array(t_ns), events, fl.end


def _by_fill(sc, wd: Path, seed: int):
    """The same through :meth:`Flight.fill`, into blocks of random sizes."""
    fl, rng = Flight(sc, wd), np.random.default_rng(seed)
    rows, t_ns, events = [], [], []
    while fl.end is None:
        size = int(rng.integers(1, 97))
        blk, times = np.full((size, runner.CUE_SIZE), np.nan), np.zeros(size, np.int64)
        i = 0
        while i < size and fl.end is None:
            n_events = len(fl.events)
            j = fl.fill(blk, times, i, size)
            if fl.end is None:
                events += [(len(rows) + j - 1, *e) for e in fl.events[n_events:]]
            i = j
        rows += list(blk[:i])
        t_ns += list(times[:i])
    return np.array(rows), np.array(t_ns), events, fl.end


@pytest.mark.parametrize(
    ("name", "contact", "kinds"),
    [
        ("takeoff", True, {"segment", "liftoff"}),
        ("touchdown", True, {"segment", "touchdown"}),
        ("touchdown", False, {"segment"}),
    ],
)
def test_fill_flies_the_samples_times_and_events_that_step_does(
    tmp_path: Path, name, contact, kinds
):
    """Filling blocks of any size gives :meth:`Flight.step`'s samples bit for bit, their
    times as ``round(t * 1e9)``, each event before the same sample, and the same end
    (takeoff: a liftoff and segments; touchdown: a touchdown; without ground contact a
    crash that ends the flight early)."""
    sc = dataclasses.replace(load_scenario(name), ground_contact=contact)
    rows, t_ns, events, end = _by_steps(sc, tmp_path)
    assert {kind for _, _, kind, _ in events} == kinds
    for seed in (1, 2):
        f_rows, f_t, f_events, f_end = _by_fill(sc, tmp_path, seed)
        assert np.array_equal(f_rows, rows) and np.array_equal(f_t, t_ns)
        assert f_events == events and f_end == end
    assert end.kind == ("completed" if contact else "crash")


def test_watchdog_ends_an_unexpected_ground_contact(tmp_path: Path):
    sc = dataclasses.replace(load_scenario("touchdown"), ground_contact=False)
    t, c, end, events = fly(sc)
    assert end.kind == "crash"
    assert "ground" in end.message
    assert len(t) < sc.n_steps
    assert np.isfinite(c).all()


def _replace_getter(fl: Flight, name: str, getter) -> None:
    """Fault injection: the flight reads ``name`` from ``getter`` from now on."""
    i = runner.STATE_PROPERTIES.index(name)
    fl._getters = (*fl._getters[:i], getter, *fl._getters[i + 1 :])


def test_the_kernel_steps_the_arrays_the_flight_holds_now(tmp_path: Path):
    """Its arrays are arguments, not addresses taken once: a rebound ``st`` or ``par`` is
    the one that steps."""
    fl = Flight(load_scenario("level-to-climb"), tmp_path)
    assert fl.step() is not None
    old_st = fl.st
    fl.st = old_st.copy()
    fl.par = fl.par.copy()
    runner.FLIGHT_PAR.view(fl.par)["n_steps"] = 3.0
    assert fl.step() is not None and fl.step() is not None
    assert runner.FLIGHT_ST.view(fl.st)["k"] == 3.0 and runner.FLIGHT_ST.view(old_st)["k"] == 1.0
    assert fl.step() is None and fl.end is not None and fl.end.completed and fl.k == 3


def test_watchdog_ends_a_nonfinite_state(tmp_path: Path):
    fl = Flight(load_scenario("level-to-climb"), tmp_path)
    for _ in range(10):
        assert fl.step() is not None
    _replace_getter(fl, "velocities/q-rad_sec", lambda: math.nan)
    assert fl.step() is None
    assert fl.end is not None and fl.end.kind == "fault_nonfinite"
    assert fl.k == 10 and fl.step() is None and fl.k == 10


@pytest.mark.parametrize("name", [n for n in runner.STATE_PROPERTIES if not n.startswith("gear/")])
def test_watchdog_sees_every_nonfinite_input(tmp_path: Path, name: str):
    """Each property read reaches a checked cue: NaN or inf in any one ends the flight."""
    fl = Flight(dataclasses.replace(load_scenario("level-to-climb"), duration_s=1.0), tmp_path)
    assert fl.step() is not None
    bad = math.inf if len(name) % 2 else math.nan
    _replace_getter(fl, name, lambda: bad)
    assert fl.step() is None
    assert fl.end is not None and fl.end.kind == "fault_nonfinite", fl.end


def test_watchdog_does_not_call_huge_finite_values_nonfinite(tmp_path: Path):
    """Finite values so large that their sum overflows are not a non-finite state."""
    fl = Flight(load_scenario("level-to-climb"), tmp_path)
    huge = 1.7e308  # ft or ft/s; times FT, four of them sum past the largest double
    for name in (
        "position/h-sl-ft",
        "position/h-agl-ft",
        "velocities/vc-fps",
        "velocities/h-dot-fps",
    ):
        _replace_getter(fl, name, lambda: huge)
    s = fl.step()
    assert s is not None and fl.end is None
    checked = s.row[: runner.CUE_LAYOUT.at("elevator")]  # what the watchdog checks
    assert np.isfinite(s.row).all() and math.isinf(sum(checked.tolist()))


def test_kernels_run_as_plain_python(tmp_path: Path):
    """With NUMBA_DISABLE_JIT=1 the kernels are ordinary Python and give the same bits."""
    sc = dataclasses.replace(load_scenario("takeoff"), duration_s=1.5)
    out = tmp_path / "cues.npy"
    code = (
        "import dataclasses, sys, numpy as np\n"
        "from washout_sim.flight.runner import fly\n"
        "from washout_sim.flight.scenario import load_scenario\n"
        "sc = dataclasses.replace(load_scenario('takeoff'), duration_s=1.5)\n"
        "np.save(sys.argv[1], fly(sc)[1])\n"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, env=env, cwd=root)
    _, cues, end, _ = fly(sc)
    assert end.completed
    assert np.array_equal(np.load(out), cues)


def test_missing_property_is_an_error_naming_it(tmp_path: Path, monkeypatch):
    """A property the aircraft lacks (a typo, or another aircraft's) is never created."""
    missing = "velocities/no-such-rate"
    monkeypatch.setattr(runner, "STATE_PROPERTIES", (*runner.STATE_PROPERTIES, missing))
    with pytest.raises(FdmError, match=missing):
        Flight(load_scenario("level-to-climb"), tmp_path)


_times = st.floats(0.0, 20.0, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(
    segs=st.lists(
        st.tuples(
            _times,
            st.sampled_from([0.0, 0.5, 3.0]),
            st.sampled_from(["bank_deg", "heading_rate_deg_s", "throttle", "pitch_deg"]),
            st.floats(-10.0, 10.0, allow_nan=False),
        ),
        max_size=4,
    ),
    times=st.lists(_times, min_size=1, max_size=8),
)
def test_schedule_targets_equal_value_per_key(segs, times):
    """``targets(t)`` is ``value(key, t)`` for every key set, during and after ramps."""
    segs = sorted(segs)
    sched = TargetSchedule(
        tuple(Segment(at_s=a, ramp_s=r, targets=((k, v),)) for a, r, k, v in segs),
        {"flight_path_deg": 0.0, "bank_deg": 0.0, "airspeed_kt": 100.0},
    )
    for t in sorted(times):
        while sched.update(PilotInput(t=t)) is not None:
            pass
        got = sched.targets(t)
        assert got == {k: sched.value(k, t) for k in sched.ramps}


def test_schedule_fires_in_order_and_ramps_each_key_by_name():
    """Segments fire one per update, in order, each when its trigger holds; a new mode of
    an axis ramps from the aircraft's value and clears the other mode (its record's
    fields, read back by name)."""
    sched = TargetSchedule(
        (
            Segment(at_s=1.0, ramp_s=2.0, targets=(("heading_rate_deg_s", 3.0),)),
            Segment(airspeed_above_kt=100.0, ramp_s=0.0, targets=(("throttle", 0.5),)),
        ),
        {"bank_deg": 10.0, "airspeed_kt": 90.0},
    )
    assert sched.update(PilotInput(t=0.5)) is None and sched.next == 0
    assert sched.update(PilotInput(t=1.25, psi_dot=math.radians(1.0), airspeed=60.0)) == 0
    assert sched.update(PilotInput(t=1.5, airspeed=50.0)) is None  # 97 kt: not above 100
    assert sched.ramps == {
        "heading_rate_deg_s": (1.0, 3.0, 1.25, 2.0),  # from the aircraft's 1 deg/s
        "airspeed_kt": (90.0, 90.0, 0.0, 0.0),
    }  # bank cleared: heading rate is the other mode of the roll axis
    assert sched.value("heading_rate_deg_s", 2.25) == 2.0  # halfway
    assert sched.update(PilotInput(t=2.0, airspeed=100.0 * KT), throttle=0.2) == 1
    assert sched.ramps["throttle"] == (0.2, 0.5, 2.0, 0.0)
    assert sched.fired == [(0, 1.25), (1, 2.0)]
    assert sched.update(PilotInput(t=9.0)) is None


def test_schedule_rejects_a_segment_naming_more_targets_than_keys():
    keys = ("bank_deg",) * 8
    with pytest.raises(ValueError, match="at most 7 targets"):
        TargetSchedule((Segment(at_s=0.0, targets=tuple((k, 0.0) for k in keys)),), {})


def test_open_fdm_rejects_unknown_aircraft(tmp_path: Path):
    with pytest.raises(FdmError, match="unknown aircraft"):
        open_fdm("no-such-plane", 1 / 120, tmp_path)


def test_jsbsim_writes_nothing_in_the_working_directory(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fly(dataclasses.replace(load_scenario("level-to-climb"), duration_s=1.0))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "text, key",
    [
        ('aircraft = "c172p"\nduration_s = 10\nbogus = 1\n', "bogus"),
        ('aircraft = "c172p"\nduration_s = "ten"\n', "duration_s"),
        ('aircraft = "c172p"\nduration_s = -1\n', "duration_s"),
        ('aircraft = "nope"\nduration_s = 10\n', "aircraft"),
        (
            'aircraft = "c172p"\nduration_s = 10\n[initial]\nairspeed_kt = true\n',
            "initial.airspeed_kt",
        ),
        ('aircraft = "c172p"\nduration_s = 10\n[[segment]]\nbank_deg = 10\n', "segment[0].at_s"),
        (
            'aircraft = "c172p"\nduration_s = 10\n[[segment]]\nat_s = 1\nbank_deg = 10\n'
            "heading_rate_deg_s = 3\n",
            "segment[0].heading_rate_deg_s",
        ),
        (
            'aircraft = "c172p"\nduration_s = 10\n[[segment]]\nat_s = 1\nbank_deg = 100\n',
            "bank_deg",
        ),
        ('aircraft = "c172p"\nduration_s = 10\n[turbulence]\nseverity = "wild"\n', "severity"),
    ],
)
def test_bad_scenarios_name_file_and_key(tmp_path: Path, text: str, key: str):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    msg = str(ei.value)
    assert msg.startswith(str(p)), msg
    assert key in msg, msg
    assert ei.value.line is not None


def test_scenario_syntax_error_has_its_line(tmp_path: Path):
    p = tmp_path / "bad.toml"
    p.write_text('aircraft = "c172p"\nduration_s = 10\n[initial\n')
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    assert ei.value.line == 3


def test_a_cue_row_starts_with_what_the_motion_loop_runs_on():
    """The recording contract's motion input (f_A, then w_A) is the head of a flight's
    cue row, so every consumer takes them by name (``contract.F_A``, ``W_A``)."""
    from washout_sim.flight.runner import CUE_FIELDS
    from washout_sim.record.contract import MOTION_INPUT

    assert CUE_FIELDS[: len(MOTION_INPUT.names)] == MOTION_INPUT.widths()
