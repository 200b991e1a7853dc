"""End to end through the CLI, on real JSBSim flights, reading the recordings back.

Recordings are read with the plain ``mcap`` reader and ``json`` here (not our reader) where
the contract itself is under test; the manoeuvre checks use ``read_recording``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from tests.conftest import SCENARIOS, run_cli
from washout_sim.maths.frames import G
from washout_sim.record import read_recording

SIGNAL_TOPICS = {
    "/aircraft/cues": {"specific_force": 3, "angular_velocity": 3, "angular_acceleration": 3,
                       "attitude": 3, "airspeed_mps": 1, "altitude_m": 1},
    "/washout/command": {"position": 3, "velocity": 3, "acceleration": 3, "attitude": 3,
                         "tilt": 2, "tilt_rate": 2},
    "/platform/actuators": {"commanded_length": 6, "length": 6, "velocity": 6,
                            "acceleration": 6},
    "/platform/pose": {"position": 3, "attitude": 3},
    "/platform/cues": {"specific_force": 3, "angular_velocity": 3},
}  # fmt: skip


def _messages(path: Path):
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        out: dict[str, list] = {}
        for schema, channel, message in r.iter_messages():
            out.setdefault(channel.topic, []).append((schema, channel, message))
        return summary, out


def test_help_for_every_command():
    res = run_cli("--help")
    assert res.returncode == 0
    commands = ["fly", "replay", "scenarios", "view", "metrics", "compare", "figures",
                "recover", "platform"]  # fmt: skip
    for c in commands:
        assert c in res.stdout
        sub = run_cli(c, "--help")
        assert sub.returncode == 0, (c, sub.stderr)
        assert "usage: washout-sim" in sub.stdout and len(sub.stdout) > 150
    for c in ("ik", "envelope"):
        assert run_cli("platform", c, "--help").returncode == 0


def test_scenarios_lists_every_bundled_scenario():
    res = run_cli("scenarios")
    assert res.returncode == 0
    lines = res.stdout.strip().splitlines()
    assert len(lines) == len(SCENARIOS)
    for name in SCENARIOS:
        line = next(ln for ln in lines if ln.startswith(name + " "))
        assert len(line.split()) > 4  # name, aircraft, duration and a description


def test_default_fly_writes_runs_dir(tmp_path: Path):
    """The quick start: `fly` with no argument writes runs/level-to-climb.{mcap,rrd}."""
    res = run_cli("fly", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "runs" / "level-to-climb.mcap").is_file()
    assert (tmp_path / "runs" / "level-to-climb.rrd").is_file()
    assert "runs/level-to-climb.mcap" in res.stdout
    assert "washout-sim view" in res.stdout
    assert "correlation" in res.stdout  # headline metrics
    assert not list((tmp_path / "runs").glob(".*partial"))


def test_recording_contract(flown):
    """Every topic and field, one message per step at the loop rate, schemas embedded."""
    path = flown["level-to-climb"]
    summary, msgs = _messages(path)
    n = 40 * 120
    for topic, fields in SIGNAL_TOPICS.items():
        assert topic in msgs, topic
        assert len(msgs[topic]) == n, topic
        schema, channel, _ = msgs[topic][0]
        assert channel.message_encoding == "protobuf"
        assert schema.encoding == "protobuf"
        decode = DecoderFactory().decoder_for(channel.message_encoding, schema)
        times = np.array([m.log_time for _, _, m in msgs[topic]])
        np.testing.assert_array_equal(times, np.round(np.arange(n) / 120 * 1e9).astype(np.int64))
        first = decode(msgs[topic][0][2].data)
        props = [f.name for f in first.DESCRIPTOR.fields]
        for name, size in fields.items():
            assert name in props, (topic, name)
            v = getattr(first, name)
            assert (1 if isinstance(v, float) else len(v)) == size, (topic, name)
    for topic in ("/platform/pose/foxglove", "/tf", "/platform/legs"):
        schema, channel, _ = msgs[topic][0]
        assert schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
    assert len(msgs["/platform/pose/foxglove"]) == n
    # run-level events (segment changes, watchdog) are one JSON channel, present even if empty
    events = [c for c in summary.channels.values() if c.topic == "/events"]
    assert len(events) == 1 and events[0].message_encoding == "json"
    assert summary.schemas[events[0].schema_id].encoding == "jsonschema"
    with open(path, "rb") as f:
        r = make_reader(f)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        attachments = {a.name: a.data for a in r.iter_attachments()}
    run = meta["run"]
    for key in ("scenario", "aircraft", "rate_hz", "software_version", "washout.algorithm",
                "washout.tilt.rate_limit_deg_s", "platform.max_length_m",
                "platform.base_joints_m", "params_hash"):  # fmt: skip
        assert key in run, key
    assert json.loads(run["scenario"]) == "level-to-climb"
    assert json.loads(run["rate_hz"]) == 120
    assert b'name = "level-to-climb"' in attachments["level-to-climb.toml"]


def test_every_scenario_flies_as_its_name_says(flown):
    cues = {}
    for name, path in flown.items():
        rec = read_recording(path)
        cues[name] = (rec.log_time_ns["/aircraft/cues"] / 1e9, rec.signals["/aircraft/cues"],
                      rec.events)  # fmt: skip
    t, c, _ = cues["level-to-climb"]
    level = (t > 1) & (t < 9)
    assert np.abs(c["specific_force"][level] - [0, 0, -G]).max() < 0.2
    assert math.degrees(c["flight_path_rad"][t > 25].mean()) == pytest.approx(5.0, abs=0.5)
    t, c, _ = cues["yaw-ramp"]
    m = (t >= 10) & (t <= 20)
    assert np.abs(np.degrees(c["heading_rate_rad_s"][m]) - 15.0).max() <= 1.5
    t, c, _ = cues["coordinated-turn"]
    m = (t > 20) & (t < 38)
    phi = c["attitude"][m, 0]
    ratio = np.linalg.norm(c["specific_force"][m], axis=1) / (G / np.cos(phi))
    assert np.degrees(phi).min() > 28 and np.abs(ratio - 1).max() < 0.03
    t, c, _ = cues["pull-up"]
    assert (-c["specific_force"][:, 2] / G).max() > 3.5
    t, c, ev = cues["takeoff"]
    assert any(e["kind"] == "flight.liftoff" for e in ev)
    assert c["height_agl_m"][-1] > 15
    t, c, ev = cues["touchdown"]
    assert any(e["kind"] == "flight.touchdown" for e in ev)
    assert c["on_ground"][-1] == 1.0
    t, c, _ = cues["turbulence-cruise"]
    assert c["specific_force"][:, 2].std() > 0.5


def test_platform_limits_hold_in_every_flight(flown):
    """Commanded stroke, velocity and acceleration within the limits at every step."""
    for name, path in flown.items():
        rec = read_recording(path)
        run = {k: json.loads(v) for k, v in rec.metadata["run"].items()}
        dt = 1.0 / run["rate_hz"]
        L = rec.signals["/platform/actuators"]["commanded_length"]
        margin = run["platform.guard_margin_m"]
        assert np.isfinite(L).all(), name
        assert L.min() >= run["platform.min_length_m"] + margin - 1e-9, name
        assert L.max() <= run["platform.max_length_m"] - margin + 1e-9, name
        v = np.diff(L, axis=0) / dt
        a = np.diff(L, n=2, axis=0) / dt**2
        assert np.abs(v).max() <= run["platform.max_velocity_mps"] * (1 + 1e-9), name
        assert np.abs(a).max() <= run["platform.max_acceleration_mps2"] * (1 + 1e-9), name
        achieved = rec.signals["/platform/actuators"]["length"]
        assert achieved.min() >= run["platform.min_length_m"] - 1e-9, name
        assert achieved.max() <= run["platform.max_length_m"] + 1e-9, name


def test_the_cab_moves_with_the_cue(flown):
    """Signs end to end: the pull into the climb gives an upward platform acceleration
    onset (cab f_z more negative than -g), and the sustained climb pitches the cab up
    (tilt coordination), so the cab's f_x is positive like the aircraft's."""
    rec = read_recording(flown["level-to-climb"])
    t = rec.log_time_ns["/platform/cues"] / 1e9
    fa = rec.signals["/aircraft/cues"]["specific_force"]
    fc = rec.signals["/platform/cues"]["specific_force"]
    onset = (t > 10) & (t < 12.5)
    assert fc[onset, 2].min() < -G - 0.3
    level = t < 9
    # Level flight: the cab stays put and feels what the aircraft feels (its sustained
    # f_x from the trim attitude comes back through tilt at gain k1 k2 = 0.81).
    p = rec.signals["/platform/pose"]["position"]
    assert np.abs(p[level] - p[0]).max() < 0.005
    assert np.abs(fc[level] - fa[level]).max() < 0.1
    sustained = (t > 25) & (t < 40)
    assert fa[sustained, 0].mean() > 0.5
    assert fc[sustained, 0].mean() > 0.2
    pitch = rec.signals["/platform/pose"]["attitude"][sustained, 1]
    assert pitch.mean() > 0.0


@pytest.mark.parametrize("fork", ["1", "0"], ids=["two-processes", "one-process"])
def test_same_inputs_same_recording(flown, tmp_path: Path, fork: str):
    """Determinism: message for message, payload bytes (turbulence is seeded), whether the
    motion side runs in a forked process (the default on two cores) or in one."""
    out = tmp_path / "again.mcap"
    res = run_cli(
        "fly", "turbulence-cruise", "-o", str(out), "--rerun", "off", "-q",
        env_extra={"WASHOUT_SIM_FORK": fork},
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    _, a = _messages(flown["turbulence-cruise"])
    _, b = _messages(out)
    assert a.keys() == b.keys()
    for topic in a:
        pa = [(m.log_time, m.sequence, m.data) for _, _, m in a[topic]]
        pb = [(m.log_time, m.sequence, m.data) for _, _, m in b[topic]]
        assert pa == pb, topic


def test_compiled_kernels_give_the_bits_of_the_interpreted_code(flown, tmp_path: Path):
    """numba without fast-math: the same recording, message for message, as the kernels
    interpreted by CPython (NUMBA_DISABLE_JIT), flight side and motion side alike."""
    out = tmp_path / "interpreted.mcap"
    res = run_cli(
        "fly", "yaw-ramp", "-o", str(out), "--rerun", "off", "-q",
        env_extra={"NUMBA_DISABLE_JIT": "1"},
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    _, a = _messages(flown["yaw-ramp"])
    _, b = _messages(out)
    assert a.keys() == b.keys()
    for topic in a:
        assert [m.data for _, _, m in a[topic]] == [m.data for _, _, m in b[topic]], topic


def test_bad_scenario_is_one_line_exit_2(tmp_path: Path):
    bad = tmp_path / "bad.toml"
    bad.write_text('aircraft = "c172p"\nduration_s = 10\n[initial]\naltitude_fT = 3000\n')
    out = tmp_path / "keep.mcap"
    out.write_bytes(b"precious")
    res = run_cli("fly", str(bad), "-o", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert f"{bad}:4: initial.altitude_fT:" in lines[0]
    assert "Traceback" not in res.stderr
    assert out.read_bytes() == b"precious"
    assert not list(tmp_path.glob(".*partial"))


def test_replay_of_a_fly_reproduces_its_motion_topics(flown, tmp_path: Path):
    out = tmp_path / "replay.mcap"
    res = run_cli("replay", str(flown["pull-up"]), "-o", str(out), "--rerun", "off", "-q")
    assert res.returncode == 0, res.stderr
    _, a = _messages(flown["pull-up"])
    _, b = _messages(out)
    for topic in ("/washout/command", "/platform/actuators", "/platform/pose",
                  "/platform/cues", "/platform/pose/foxglove", "/platform/legs"):  # fmt: skip
        pa = [(m.log_time, m.data) for _, _, m in a[topic]]
        pb = [(m.log_time, m.data) for _, _, m in b[topic]]
        assert pa == pb, topic


def test_metrics_compare_self_passes_and_poor_washout_fails(flown, tmp_path: Path):
    rec = flown["level-to-climb"]
    res = run_cli("metrics", str(rec), "--json")
    assert res.returncode == 0, res.stderr
    base = tmp_path / "base.json"
    base.write_text(res.stdout)
    doc = json.loads(res.stdout)
    assert doc["schema_version"] == 2 and doc["scenario"] == "level-to-climb"
    assert run_cli("compare", str(base), str(base)).returncode == 0

    poor = tmp_path / "poor.toml"
    poor.write_text(
        "".join(f"[translational.{a}]\ngain = 0.2\n" for a in "xyz")
        + "[tilt]\ngain = 0.2\n"
        + "".join(f"[rotational.{a}]\ngain = 0.2\n" for a in ("roll", "pitch", "yaw"))
    )
    cand_rec = tmp_path / "poor.mcap"
    res = run_cli("replay", str(rec), "--washout", str(poor), "-o", str(cand_rec), "--rerun",
                  "off", "-q")  # fmt: skip
    assert res.returncode == 0, res.stderr
    res = run_cli("metrics", str(cand_rec), "--json")
    cand = tmp_path / "cand.json"
    cand.write_text(res.stdout)
    res = run_cli("compare", str(base), str(cand))
    assert res.returncode == 1
    assert "REGRESSED" in res.stderr and "score" in res.stderr + res.stdout

    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    res = run_cli("compare", str(base), str(broken))
    assert res.returncode == 2
    assert str(broken) in res.stderr


@pytest.mark.parametrize("name", SCENARIOS)
def test_no_cueing_regression_against_baselines(flown, name: str, tmp_path: Path):
    """The CI gate: every scenario's metrics against its committed baseline."""
    from tests.conftest import ROOT

    baseline = ROOT / "aircraft_scenarios" / "baselines" / f"{name}.json"
    assert baseline.is_file(), f"no baseline: run scripts/update-baselines ({baseline})"
    res = run_cli("metrics", str(flown[name]), "--json")
    assert res.returncode == 0, res.stderr
    cand = tmp_path / f"{name}.json"
    cand.write_text(res.stdout)
    res = run_cli("compare", str(baseline), str(cand))
    assert res.returncode == 0, "cueing regression:\n" + res.stdout + res.stderr


def test_figures_command_writes_pngs(flown, tmp_path: Path):
    res = run_cli("figures", str(flown["yaw-ramp"]), "-o", str(tmp_path / "figs"))
    assert res.returncode == 0, res.stderr
    pngs = sorted((tmp_path / "figs").glob("*.png"))
    names = {p.name for p in pngs}
    assert {"yaw-ramp-cues-specific-force.png", "yaw-ramp-cues-angular-velocity.png"} <= names
    assert not any(n.startswith("fig") for n in names)  # not a seed-paper case
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_watchdog_end_keeps_a_valid_recording(tmp_path: Path):
    """An unexpected ground contact ends the flight cleanly: exit 1, clear message, the
    recording up to that point valid, the reason in /events."""
    from tests.conftest import ROOT

    text = (ROOT / "aircraft_scenarios" / "touchdown.toml").read_text()
    crash = tmp_path / "crash.toml"
    crash.write_text(text.replace("ground_contact = true", "ground_contact = false"))
    out = tmp_path / "crash.mcap"
    res = run_cli("fly", str(crash), "-o", str(out), "--rerun", "off", "-q")
    assert res.returncode == 1, res.stderr
    assert "watchdog: crash" in res.stdout and "ground" in res.stdout
    rec = read_recording(out)
    kinds = [e["kind"] for e in rec.events]
    assert "flight.crash" in kinds
    n = rec.log_time_ns["/aircraft/cues"].size
    assert 0 < n < 40 * 120
    for topic in SIGNAL_TOPICS:
        assert rec.log_time_ns[topic].size == n


def test_platform_tools():
    res = run_cli("platform", "ik", "--pose", "0", "0", "0", "0", "0", "0", "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    legs = doc["lengths_m"]
    assert len(legs) == 6 and max(legs) - min(legs) < 1e-9  # neutral: six equal legs
    up = run_cli("platform", "ik", "--pose", "0", "0", "-0.1", "0", "0", "0", "--json")
    legs_up = json.loads(up.stdout)["lengths_m"]
    assert all(b > a for a, b in zip(legs, legs_up, strict=True))  # heave up: longer legs
    env = run_cli("platform", "envelope")
    assert env.returncode == 0
    for dof in ("surge", "sway", "heave", "roll", "pitch", "yaw"):
        assert dof in env.stdout
    bad = run_cli("platform", "ik", "--pose", "0", "0", "0", "0", "0")
    assert bad.returncode == 2


def _metric_values(ms) -> dict:
    return {name: (m.value, m.unit) for name, m in ms.items()}


def _same_metrics(a, b) -> None:
    va, vb = _metric_values(a), _metric_values(b)
    assert va.keys() == vb.keys()
    for name in va:
        (x, ux), (y, uy) = va[name], vb[name]
        assert ux == uy, name
        assert x == y or (math.isnan(x) and math.isnan(y)), (name, x, y)
    assert a.notes == b.notes and a.thresholds == b.thresholds


@pytest.mark.parametrize("fork", ["1", "0"], ids=["two-processes", "one-process"])
def test_the_summary_metrics_are_the_recordings(tmp_path: Path, monkeypatch, fork: str):
    """fly and replay compute their summary from the blocks they ran, not by reading the
    file back: the numbers must be the recording's, bit for bit (limiter interventions,
    a replay's faulty samples and the park they cause included)."""
    from washout_sim.metrics.recording import recording_metrics
    from washout_sim.run.runs import fly_scenario, replay_cues

    monkeypatch.setenv("WASHOUT_SIM_FORK", fork)
    flown = fly_scenario("turbulence-cruise", rerun="off", progress=False,
                         output=tmp_path / "fly.mcap")  # fmt: skip
    assert flown.metrics.value("limiter.interventions") > 0  # the count is exercised
    _same_metrics(flown.metrics, recording_metrics(flown.mcap)[0])

    csv = tmp_path / "cues.csv"
    t = np.arange(1200) / 120.0
    fx = 2.0 * np.sin(1.5 * t)
    fx[300:340] = np.nan  # a fault of the host: the platform parks
    rows = np.column_stack([t, fx, 0 * t, -G + 0 * t, 0 * t, 0.1 * np.sin(t), 0 * t])
    np.savetxt(csv, rows, delimiter=",", header="t,f_x,f_y,f_z,p,q,r", comments="")
    replayed = replay_cues(csv, rerun="off", progress=False, output=tmp_path / "replay.mcap")
    _same_metrics(replayed.metrics, recording_metrics(replayed.mcap)[0])
