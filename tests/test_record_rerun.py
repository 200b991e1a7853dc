"""Rerun output: .rrd files pass ``rerun rrd verify`` and read back (with Rerun's own reader)
equal to what was logged; the .mcap -> Rerun view uses the same code path; server modes bind
127.0.0.1 only.
"""

from __future__ import annotations

import json
import math
import subprocess
import urllib.request

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from washout_sim.maths.frames import euler_to_matrix
from washout_sim.record import (
    McapRecorder,
    RerunLogger,
    euler_to_quat_xyzw,
    geometry_from_run_metadata,
    leg_use,
    open_viewer,
    use_to_rgb,
    view,
)
from washout_sim.record import rerun_layout as lay
from washout_sim.record.rerun_server import rerun_executable

DT_NS = 8_333_333


def _hexapod():
    """A generic 6-6 hexapod (pairs of joints 120 deg apart); numbers only need to be sane."""
    a = np.deg2rad([0, 120, 240])
    base = np.array([[np.cos(t + d), np.sin(t + d), 0.0] for t in a for d in (-0.15, 0.15)])
    plat = np.array(
        [
            [0.6 * np.cos(t + d), 0.6 * np.sin(t + d), 0.0]
            for t in a + np.pi / 3
            for d in (-0.2, 0.2)
        ]
    )
    return {
        "base_joints_B": base,
        "platform_joints_P": plat,
        "pilot_head_P": np.array([0.1, 0.0, -0.9]),
        "min_length": 1.0,
        "max_length": 1.6,
        "tilt_rate_limit_rad_s": math.radians(3.0),
    }


GEOMETRY = _hexapod()


def _steps(n, seed=0):
    rng = np.random.default_rng(seed)
    p = np.column_stack([0.05 * rng.normal(size=(n, 2)), -1.2 + 0.05 * rng.normal(size=n)])
    att = 0.1 * rng.normal(size=(n, 3))
    R = euler_to_matrix(att)
    top = p[:, None, :] + np.einsum("nij,kj->nki", R, GEOMETRY["platform_joints_P"])
    lengths = np.linalg.norm(top - GEOMETRY["base_joints_B"], axis=2)
    d = {
        "f_aircraft": rng.normal(size=(n, 3)),
        "w_aircraft": rng.normal(size=(n, 3)),
        "f_cab": rng.normal(size=(n, 3)),
        "w_cab": rng.normal(size=(n, 3)),
        "tilt": rng.normal(size=(n, 2)),
        "tilt_rate": rng.normal(size=(n, 2)),
        "lengths": lengths,
        "p_BP_B": p,
        "attitude": att,
        "legs_top_B": top,
    }
    return np.arange(n, dtype=np.int64) * DT_NS, d


def _read_rrd(path):
    """{entity: {"t": int64 (n,), component: list of rows}} for temporal data, plus statics."""
    temporal: dict[str, dict] = {}
    static: dict[str, dict] = {}
    reader = RrdReader(path)
    for ch in reader.stream():
        rb = ch.to_record_batch()
        cols = [c for c in rb.schema.names if ":" in c]
        if ch.is_static:
            static.setdefault(ch.entity_path, {}).update(
                {c: rb.column(c).to_pylist()[-1] for c in cols}
            )
            continue
        e = temporal.setdefault(ch.entity_path, {"t": []})
        e["t"].append(rb.column(lay.TIMELINE).cast(pa.int64()).to_numpy())
        for c in cols:
            e.setdefault(c, []).extend(rb.column(c).to_pylist())
    for e in temporal.values():
        t = np.concatenate(e.pop("t"))
        order = np.argsort(t, kind="stable")
        e["t"] = t[order]
        for c in list(e):
            if c != "t":
                e[c] = [e[c][i] for i in order]
    return temporal, static, reader


def _verify(path):
    res = subprocess.run(
        [rerun_executable(), "rrd", "verify", str(path)], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stdout + res.stderr


def _check_series(temporal, t, d):
    for k, a in enumerate(lay.AXES):
        sf = temporal[f"{lay.SPECIFIC_FORCE}/{a}"]
        np.testing.assert_array_equal(sf["t"], t)
        want = np.column_stack([d["f_aircraft"][:, k], d["f_cab"][:, k]])
        np.testing.assert_array_equal(np.array(sf["Scalars:scalars"]), want)
        w = temporal[f"{lay.ANGULAR_VELOCITY}/{a}"]
        want = np.column_stack([d["w_aircraft"][:, k], d["w_cab"][:, k]])
        np.testing.assert_array_equal(np.array(w["Scalars:scalars"]), want)
    np.testing.assert_array_equal(np.array(temporal[lay.TILT_ANGLE]["Scalars:scalars"]), d["tilt"])
    rate = np.array(temporal[lay.TILT_RATE]["Scalars:scalars"])
    np.testing.assert_array_equal(rate[:, :2], d["tilt_rate"])
    lim = GEOMETRY["tilt_rate_limit_rad_s"]
    assert np.all(rate[:, 2] == lim) and np.all(rate[:, 3] == -lim)
    lengths = np.array(temporal[lay.LENGTHS]["Scalars:scalars"])
    np.testing.assert_allclose(lengths[:, :6], d["lengths"], rtol=0, atol=1e-12)
    assert np.all(lengths[:, 6] == GEOMETRY["min_length"])
    assert np.all(lengths[:, 7] == GEOMETRY["max_length"])
    plat = temporal[lay.PLATFORM]
    np.testing.assert_array_equal(plat["t"], t)
    tr = np.array([row[0] for row in plat["Transform3D:translation"]])
    np.testing.assert_allclose(tr, d["p_BP_B"], rtol=1e-6, atol=1e-7)  # float32 in Rerun
    q = np.array([row[0] for row in plat["Transform3D:quaternion"]])
    np.testing.assert_allclose(q, euler_to_quat_xyzw(d["attitude"]), rtol=0, atol=1e-7)
    legs = temporal[lay.LEGS]
    strips = np.array(legs["LineStrips3D:strips"])  # (n, 6 legs, 2 ends, 3)
    assert strips.shape == (t.size, 6, 2, 3)
    base = np.broadcast_to(GEOMETRY["base_joints_B"], (t.size, 6, 3))
    np.testing.assert_allclose(strips[:, :, 0], base, atol=1e-6)
    np.testing.assert_allclose(strips[:, :, 1], d["legs_top_B"], atol=1e-6)
    colours = np.array(legs["LineStrips3D:colors"], dtype=np.uint32)  # packed RGBA
    rgb = np.stack([(colours >> 24) & 255, (colours >> 16) & 255, (colours >> 8) & 255], -1)
    use = leg_use(d["lengths"], GEOMETRY["min_length"], GEOMETRY["max_length"])
    np.testing.assert_array_equal(rgb, np.round(use_to_rgb(use) * 255))


def _blueprint_views(reader) -> set[tuple[str, str]]:
    """(view class, origin) of every view in the .rrd's blueprint."""
    views = set()
    for ch in reader.stream(store=reader.blueprints()[0]):
        rb = ch.to_record_batch()
        if "ViewBlueprint:class_identifier" in rb.schema.names:
            kind = rb.column("ViewBlueprint:class_identifier").to_pylist()[-1][0]
            origin = rb.column("ViewBlueprint:space_origin").to_pylist()[-1][0]
            views.add((kind, origin))
    return views


EXPECTED_VIEWS = {
    ("3D", lay.WORLD),
    ("TextLog", lay.EVENTS),
    ("TimeSeries", lay.LENGTHS),
    ("TimeSeries", lay.TILT_ANGLE),
    ("TimeSeries", lay.TILT_RATE),
    *{("TimeSeries", f"{lay.SPECIFIC_FORCE}/{a}") for a in lay.AXES},
    *{("TimeSeries", f"{lay.ANGULAR_VELOCITY}/{a}") for a in lay.AXES},
}


def test_save_verify_and_read_back(tmp_path):
    rrd = tmp_path / "run.rrd"
    n = 300  # not a multiple of flush_every: close() must send the rest
    t, d = _steps(n)
    with RerunLogger("save", rrd_path=rrd, geometry=GEOMETRY, recording_name="unit") as lg:
        for k in range(n):
            lg.log_step(int(t[k]), **{key: v[k] for key, v in d.items()})
            if k == 130:
                assert not rrd.exists()  # written under a temporary name until close
        lg.log_event(int(t[50]), "limiter.stroke", "leg 3")
    _verify(rrd)
    temporal, static, reader = _read_rrd(rrd)
    _check_series(temporal, t, d)
    assert _blueprint_views(reader) == EXPECTED_VIEWS  # the layout is saved with the data
    # one timeline, simulation time: no wall-clock log_time/log_tick to confuse batch views
    assert {tl for ch in reader.stream() for tl in ch.timeline_names} == {lay.TIMELINE}
    events = temporal[lay.EVENTS]
    assert events["t"].tolist() == [t[50]] and events["TextLog:text"] == [["limiter.stroke: leg 3"]]
    # static frames: z-up viewer world, base rotated 180 deg about x, head fixed in {P}
    assert static[lay.WORLD]["ViewCoordinates:xyz"] is not None
    assert static[lay.BASE]["Transform3D:quaternion"] == [[1.0, 0.0, 0.0, 0.0]]
    np.testing.assert_allclose(
        static[lay.HEAD]["Transform3D:translation"][0], GEOMETRY["pilot_head_P"], atol=1e-7
    )
    names = static[f"{lay.SPECIFIC_FORCE}/x"]["SeriesLines:names"]
    assert names == ["aircraft", "cab"]


def test_batch_path_equals_step_path(tmp_path):
    """log_batch (used by view) computes legs from the pose and logs the same data."""
    n = 250
    t, d = _steps(n, seed=4)
    rrd = tmp_path / "batch.rrd"
    with RerunLogger("save", rrd_path=rrd, geometry=GEOMETRY, flush_every=60) as lg:
        lg.log_batch(t, **{k: v for k, v in d.items() if k != "legs_top_B"})
    _verify(rrd)
    temporal, _, _ = _read_rrd(rrd)
    _check_series(temporal, t, d)
    with pytest.raises(ValueError, match="lengths"):
        with RerunLogger("save", rrd_path=tmp_path / "bad.rrd", geometry=GEOMETRY) as lg:
            lg.log_batch(t, **{**d, "lengths": d["lengths"][:, :5]})


def _write_view_mcap(path, n, seed=7):
    t, d = _steps(n, seed)
    g = GEOMETRY
    run = {
        "platform.base_joints_m": json.dumps(g["base_joints_B"].tolist()),
        "platform.platform_joints_m": json.dumps(g["platform_joints_P"].tolist()),
        "platform.pilot_head_m": json.dumps(g["pilot_head_P"].tolist()),
        "platform.min_length_m": json.dumps(g["min_length"]),
        "platform.max_length_m": json.dumps(g["max_length"]),
        "washout.tilt.rate_limit_deg_s": json.dumps(3.0),
    }
    with McapRecorder(path, metadata={"run": run}) as rec:
        ac = rec.add_signal("/aircraft/cues", [("specific_force", 3), ("angular_velocity", 3)])
        pc = rec.add_signal("/platform/cues", [("specific_force", 3), ("angular_velocity", 3)])
        wc = rec.add_signal("/washout/command", [("tilt", 2), ("tilt_rate", 2)])
        act = rec.add_signal("/platform/actuators", [("length", 6)])
        pose = rec.add_signal("/platform/pose", [("position", 3), ("attitude", 3)])
        for k in range(n):
            tk = int(t[k])
            rec.write(ac, tk, np.concatenate([d["f_aircraft"][k], d["w_aircraft"][k]]))
            rec.write(pc, tk, np.concatenate([d["f_cab"][k], d["w_cab"][k]]))
            rec.write(wc, tk, np.concatenate([d["tilt"][k], d["tilt_rate"][k]]))
            rec.write(act, tk, d["lengths"][k])
            rec.write(pose, tk, np.concatenate([d["p_BP_B"][k], d["attitude"][k]]))
        rec.event(int(t[10]), "fault", "servo 2")
    return t, d


def test_view_mcap_save_converts_with_layout(tmp_path):
    mcap = tmp_path / "flight.mcap"
    t, d = _write_view_mcap(mcap, 200)
    rrd = tmp_path / "flight.rrd"
    assert view(mcap, save=rrd) is None
    _verify(rrd)
    temporal, _, reader = _read_rrd(rrd)
    _check_series(temporal, t, d)  # tilt-rate limit: 3 deg/s from the metadata, in rad/s
    assert _blueprint_views(reader) == EXPECTED_VIEWS
    assert temporal[lay.EVENTS]["TextLog:text"] == [["fault: servo 2"]]


def test_geometry_from_metadata_and_validation():
    run = {
        "platform.base_joints_m": json.dumps(GEOMETRY["base_joints_B"].tolist()),
        "platform.platform_joints_m": json.dumps(GEOMETRY["platform_joints_P"].tolist()),
        "platform.pilot_head_m": "[0, 0, -1]",
        "platform.min_length_m": "1.0",
        "platform.max_length_m": "1.5",
        "washout.tilt.rate_limit_deg_s": "180",
    }
    g = geometry_from_run_metadata(run)
    assert g.tilt_rate_limit_rad_s == pytest.approx(math.pi)
    with pytest.raises(ValueError, match="pilot_head_m: missing"):
        geometry_from_run_metadata({k: v for k, v in run.items() if "pilot" not in k})
    bad = [
        {**GEOMETRY, "base_joints_B": np.zeros((5, 3))},
        {**GEOMETRY, "max_length": 0.5},
        {k: v for k, v in GEOMETRY.items() if k != "min_length"},
        {**GEOMETRY, "stroke": 1.0},
    ]
    for geo in bad:
        with pytest.raises(ValueError):
            RerunLogger("off", geometry=geo)
    with pytest.raises(ValueError, match="mode"):
        RerunLogger("file", geometry=GEOMETRY)
    with pytest.raises(ValueError, match="rrd_path"):
        RerunLogger("save", geometry=GEOMETRY)


def test_off_mode_is_a_no_op(tmp_path):
    t, d = _steps(5)
    lg = RerunLogger("off", rrd_path=tmp_path / "x.rrd", geometry=GEOMETRY)
    for k in range(5):
        lg.log_step(int(t[k]), **{key: v[k] for key, v in d.items()})
    lg.log_event(0, "x")
    lg.wait()
    lg.close()
    assert list(tmp_path.iterdir()) == [] and lg.url is None


def test_spawn_without_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="display"):
        RerunLogger("spawn", geometry=GEOMETRY)


def _listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp) listening on ``port``."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(table).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                out.add(addr)
    return out


def _get(url: str) -> int:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status


def test_serve_mode_local_only(tmp_path):
    lg = RerunLogger("serve", geometry=GEOMETRY)
    try:
        assert lg.url.startswith("http://127.0.0.1:") and "rerun%2Bhttp" in lg.url
        server = lg._server
        for port in (server.grpc_port, server.web_port):
            assert _listening_addresses(port) == {"0100007F"}  # 127.0.0.1 only
        assert _get(lg.url) == 200
        t, d = _steps(130)
        for k in range(130):
            lg.log_step(int(t[k]), **{key: v[k] for key, v in d.items()})
        lg.wait(timeout_s=0.1)
    finally:
        lg.close()
    assert not server.running


def test_open_viewer_rrd_in_web_viewer(tmp_path):
    rrd = tmp_path / "r.rrd"
    t, d = _steps(20)
    with RerunLogger("save", rrd_path=rrd, geometry=GEOMETRY) as lg:
        lg.log_batch(t, **d)
    with open_viewer(rrd, native=False) as v:
        assert v.url.startswith("http://127.0.0.1:")
        assert _get(v.url) == 200
    with pytest.raises(FileNotFoundError):
        open_viewer(tmp_path / "missing.rrd", native=False)


def test_view_mcap_web_blocks_until_interrupted(tmp_path, monkeypatch, capsys):
    """Headless view of an .mcap: web viewer on 127.0.0.1, URL printed, Ctrl-C ends it."""
    from washout_sim.record import Viewer

    mcap = tmp_path / "flight.mcap"
    _write_view_mcap(mcap, 50)
    seen = {}

    def fake_wait(self, timeout_s=None):  # stands in for the user pressing Ctrl-C
        seen["status"] = _get(self.url)
        seen["server"] = self._logger._server

    monkeypatch.setattr(Viewer, "wait", fake_wait)
    url = view(mcap, native=False)
    assert url.startswith("http://127.0.0.1:") and seen["status"] == 200
    assert url in capsys.readouterr().out
    assert not seen["server"].running  # stopped after the wait


def test_abort_leaves_an_existing_rrd_alone(tmp_path):
    """A failed run must not replace an earlier .rrd with its half-written one."""
    from washout_sim.record import RerunLogger

    rrd = tmp_path / "run.rrd"
    rrd.write_bytes(b"earlier run")
    geom = {
        "base_joints_B": np.zeros((6, 3)) + np.arange(6)[:, None],
        "platform_joints_P": np.zeros((6, 3)) + np.arange(6)[:, None],
        "pilot_head_P": np.zeros(3),
        "min_length": 1.0,
        "max_length": 1.3,
        "tilt_rate_limit_rad_s": 0.05,
    }
    log = RerunLogger("save", rrd_path=rrd, geometry=geom)
    log.abort()
    assert rrd.read_bytes() == b"earlier run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]
