"""``washout-sim replay`` end to end: MCAP and CSV input, resampling, park on NaN, determinism.

Every run goes through the CLI (``run_cli``); the CLI runs of this module are started
together in one fixture (they are independent processes) to keep the module fast. Payloads
are compared with the plain ``mcap`` reader, values with ``read_recording``. The example
CSV (``aircraft_scenarios/example-cues.csv``) is synthetic, written from the formulas in
its comment lines; its values are checked here against those formulas.
"""

from __future__ import annotations

import json
import math
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from tests.conftest import ROOT, run_cli
from washout_sim.maths.frames import G
from washout_sim.platform import load_platform
from washout_sim.record import RecordingError, read_recording
from washout_sim.run.cues_input import read_cues_csv, resample

EXAMPLE = ROOT / "aircraft_scenarios" / "example-cues.csv"
SCENARIO = "pull-up"  # the shortest bundled flight (22 s)
SIGNALS = ("/washout/command", "/platform/actuators", "/platform/pose", "/platform/cues")
MOTION_TOPICS = (*SIGNALS, "/platform/pose/foxglove", "/platform/legs")
SIGNAL_TOPICS = ("/aircraft/cues", *SIGNALS)
T_NAN = 4.0  # the NaN row goes in here: mid-roll, the platform is displaced and tilted


def _messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Topic -> [(log_time, payload bytes)], in file order."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def _schemas(path: Path) -> dict[str, tuple[str, str]]:
    """Topic -> (schema name, schema encoding)."""
    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    out = {}
    for c in s.channels.values():
        schema = s.schemas[c.schema_id]
        out[c.topic] = (schema.name, schema.encoding)
    return out


def _run_meta(path: Path) -> dict:
    rec = read_recording(path)
    return {k: json.loads(v) for k, v in rec.metadata["run"].items()}


def _csv_table(path: Path) -> dict[str, np.ndarray]:
    """The CSV read independently of our reader: column name -> values."""
    rows = [ln.split(",") for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return {name: np.array([float(r[j]) for r in rows[1:]]) for j, name in enumerate(rows[0])}


def _nan_csv(tmp: Path) -> tuple[Path, float]:
    """The example with ``f_x`` of the first row after T_NAN replaced by ``nan``."""
    lines = EXAMPLE.read_text().splitlines()
    for i, ln in enumerate(lines):
        if ln[:1].isdigit() and float(ln.split(",")[0]) > T_NAN:
            cells = ln.split(",")
            cells[1] = "nan"
            lines[i] = ",".join(cells)
            out = tmp / "nan-cues.csv"
            out.write_text("\n".join(lines) + "\n")
            return out, float(cells[0])
    raise AssertionError("no row after T_NAN")


@pytest.fixture(scope="module")
def runs(flown, tmp_path_factory) -> dict[str, tuple[Path, object]]:
    """Every CLI run of this module: name -> (output MCAP, CompletedProcess)."""
    d = tmp_path_factory.mktemp("replay")
    fly_rec = flown[SCENARIO]
    nan_csv, t_nan = _nan_csv(d)
    jobs = {
        "mcap_a": ("replay", str(fly_rec)),
        "mcap_b": ("replay", str(fly_rec)),
        "mcap_60": ("replay", str(fly_rec), "--rate-hz", "60"),
        "csv_a": ("replay", str(EXAMPLE)),
        "csv_b": ("replay", str(EXAMPLE)),
        "csv_60": ("replay", str(EXAMPLE), "--rate-hz", "60"),
        "nan": ("replay", str(nan_csv)),
    }

    def one(name: str, args: tuple[str, ...]):
        out = d / f"{name}.mcap"
        return name, (out, run_cli(*args, "-o", str(out), "--rerun", "off", "-q", cwd=d))

    def simona_chain():
        # A flight with the simona washout, then its replay with the same options.
        fly = one("fly_simona", ("fly", SCENARIO, "--washout", "simona"))
        again = ("replay", str(d / "fly_simona.mcap"), "--washout", "simona")
        return [fly, one("simona_replay", again)]

    with ThreadPoolExecutor(max_workers=3) as pool:
        chain = pool.submit(simona_chain)
        done = dict(pool.map(lambda kv: one(*kv), jobs.items()))
        done.update(chain.result())
    for name, (_, res) in done.items():
        assert res.returncode == 0, (name, res.stdout, res.stderr)
    done["_t_nan"] = t_nan  # type: ignore[assignment]
    done["_nan_csv"] = nan_csv  # type: ignore[assignment]
    return done


# -- the recording: same topics as fly, one message per step at the loop rate --------------
@pytest.mark.parametrize("name", ["mcap_a", "csv_a"])
def test_replay_records_the_topics_of_fly(runs, flown, name: str):
    out, res = runs[name]
    fly, rep = _schemas(flown[SCENARIO]), _schemas(out)
    assert fly.keys() == rep.keys()
    assert fly == rep  # same schema (name, encoding) on every topic
    assert f"recording: {out}" in res.stdout and "correlation" in res.stdout
    cues = read_recording(out).signals["/aircraft/cues"]
    assert set(cues) == {"specific_force", "angular_velocity", "attitude"}


@pytest.mark.parametrize(
    ("name", "rate"), [("mcap_a", 120), ("mcap_60", 60), ("csv_a", 120), ("csv_60", 60)]
)
def test_one_message_per_step_at_the_loop_rate(runs, flown, name: str, rate: int):
    out, _ = runs[name]
    if name.startswith("csv"):
        duration = float(_csv_table(EXAMPLE)["t"][-1] - _csv_table(EXAMPLE)["t"][0])
    else:
        duration = read_recording(flown[SCENARIO]).log_time_ns["/aircraft/cues"][-1] / 1e9
    n = math.floor(duration * rate + 1e-9) + 1
    msgs = _messages(out)
    expect_t = [round(k / rate * 1e9) for k in range(n)]
    for topic in (*SIGNAL_TOPICS, "/platform/pose/foxglove"):
        assert [t for t, _ in msgs[topic]] == expect_t, topic
    meta = _run_meta(out)
    assert meta["rate_hz"] == rate
    src = EXAMPLE.name if name.startswith("csv") else f"{SCENARIO}.mcap"
    assert meta["source"] == f"replay:{src}"


def test_csv_is_resampled_by_linear_interpolation(runs):
    """Every grid value interpolates the CSV rows around it (independent parse of the file),
    and a few points match the formulas the example was written from."""
    tab = _csv_table(EXAMPLE)
    t_src = tab["t"] - tab["t"][0]
    for name, rate in (("csv_a", 120), ("csv_60", 60)):
        rec = read_recording(runs[name][0])
        t = rec.log_time_ns["/aircraft/cues"] / 1e9
        np.testing.assert_allclose(t, np.arange(t.size) / rate, atol=1e-9)
        c = rec.signals["/aircraft/cues"]
        cols = {
            "specific_force": ("f_x", "f_y", "f_z"),
            "angular_velocity": ("p", "q", "r"),
            "attitude": ("roll", "pitch", "yaw"),
        }
        for field, names in cols.items():
            for j, col in enumerate(names):
                want = np.interp(np.arange(t.size) / rate, t_src, tab[col])
                np.testing.assert_allclose(c[field][:, j], want, rtol=1e-12, atol=1e-12)
        f, w, att = c["specific_force"], c["angular_velocity"], c["attitude"]
        k = round(1.25 * rate)
        # Peak of the surge pulse, 1.5 sin^2(pi/2): linear interpolation over <= 20 ms
        # loses at most |f''| h^2 / 8 = 2 (pi/1.5)^2 1.5 (0.02)^2 / 8 = 6.6e-4 m/s^2.
        assert f[k, 0] == pytest.approx(1.5, abs=7e-4)
        k = round(4.0 * rate)
        phi = math.radians(20.0)  # the bank hold, 3.5..4.5 s
        assert att[k, 0] == pytest.approx(phi, abs=1e-6)
        assert f[k, 2] == pytest.approx(-G / math.cos(phi), abs=1e-5)
        psi_dot = G * math.tan(phi) / 60.0  # coordinated turn at V = 60 m/s
        want_w = [0.0, psi_dot * math.sin(phi), psi_dot * math.cos(phi)]
        np.testing.assert_allclose(w[k], want_w, atol=1e-6)
        k = round(6.0 * rate)  # the last row is on the grid
        assert k == t.size - 1
        np.testing.assert_array_equal(f[k], [tab["f_x"][-1], tab["f_y"][-1], tab["f_z"][-1]])


def test_mcap_resampled_to_60_hz_takes_every_other_sample(runs, flown):
    """A 120 Hz recording replayed at 60 Hz: every grid point falls on a recorded sample
    (to the ns of the log times), so the resampled cues are those samples, exactly."""
    fly = read_recording(flown[SCENARIO]).signals["/aircraft/cues"]
    rep = read_recording(runs["mcap_60"][0]).signals["/aircraft/cues"]
    for field in ("specific_force", "angular_velocity", "attitude"):
        np.testing.assert_array_equal(rep[field], fly[field][::2], err_msg=field)


# -- determinism, and what the options change ---------------------------------------------
@pytest.mark.parametrize("pair", [("mcap_a", "mcap_b"), ("csv_a", "csv_b")])
def test_same_input_same_recording(runs, pair):
    a, b = (_messages(runs[p][0]) for p in pair)
    assert a.keys() == b.keys()
    for topic in a:
        assert a[topic] == b[topic], topic


def test_replay_reproduces_a_simona_flight_and_options_change_it(runs, flown):
    """Replay with the flight's own options (simona) reproduces its motion topics; the same
    aircraft cues with other options (the paper flight: its replay equals it, test_e2e)
    give other motion."""
    fly = _messages(runs["fly_simona"][0])
    same = _messages(runs["simona_replay"][0])
    paper = _messages(flown[SCENARIO])
    # The flight does not depend on the washout: the same aircraft cues in both flights.
    assert fly["/aircraft/cues"] == paper["/aircraft/cues"]
    for topic in MOTION_TOPICS:
        assert same[topic] == fly[topic], topic
        assert paper[topic] != fly[topic], topic
    meta = [_run_meta(runs[r][0]) for r in ("fly_simona", "simona_replay")]
    assert meta[0]["params_hash"] == meta[1]["params_hash"]
    assert meta[0]["params_hash"] != _run_meta(flown[SCENARIO])["params_hash"]


# -- a non-finite sample parks the platform -----------------------------------------------
def test_nan_sample_parks_the_platform_and_the_run_goes_on(runs):
    out, res = runs["nan"]
    t_nan_row = runs["_t_nan"]
    tab = _csv_table(runs["_nan_csv"])
    rate = 120
    rec = read_recording(out)
    n = math.floor((tab["t"][-1] - tab["t"][0]) * rate + 1e-9) + 1
    assert rec.log_time_ns["/aircraft/cues"].size == n  # to the end of the input
    # The grid points whose interpolation uses the NaN row: strictly between its neighbours.
    i = int(np.flatnonzero(np.isnan(tab["f_x"]))[0])
    tg = np.arange(n) / rate
    expect_bad = (tg > tab["t"][i - 1] + 1e-9) & (tg < tab["t"][i + 1] - 1e-9)
    flags = rec.signals["/washout/command"]["input_fault"] == 1.0
    np.testing.assert_array_equal(flags, expect_bad)
    k0 = int(np.flatnonzero(expect_bad)[0])
    t0 = k0 / rate
    assert tab["t"][i - 1] < t0 < t_nan_row

    ev = rec.events
    first = {e["kind"]: e for e in reversed(ev)}  # first event of each kind
    for kind in ("replay.input_fault", "fault_nonfinite", "park"):
        assert first[kind]["t_s"] == pytest.approx(t0, abs=1e-9), kind
    assert "non-finite" in first["replay.input_fault"]["detail"]
    assert f"{expect_bad.sum()} samples" in first["replay.input_fault"]["detail"]
    ends = [e for e in ev if e["kind"] == "park" and e["detail"].startswith("ended")]
    assert len(ends) == 1
    t_end = ends[0]["t_s"]
    assert t0 < t_end < tg[-1]

    geom = load_platform("default")
    act = rec.signals["/platform/actuators"]
    L = act["commanded_length"]
    parked = rec.signals["/platform/pose"]["parked"] == 1.0
    np.testing.assert_array_equal(parked, tg >= t0 - 1e-9)
    # Displaced when it happened (so the park really moves), at neutral once parked.
    assert np.abs(L[k0 - 1] - geom.neutral_lengths_m).max() > 5e-3
    after = tg >= t_end - 1e-9
    np.testing.assert_allclose(L[after] - geom.neutral_lengths_m, 0.0, rtol=0, atol=1e-12)
    # Within the limits throughout; the return within the park's own limits.
    dt = 1.0 / rate
    m = geom.guard_margin_m
    assert L.min() >= geom.min_length_m + m - 1e-9 and L.max() <= geom.max_length_m - m + 1e-9
    v = np.diff(L, axis=0) / dt
    a = np.diff(L, n=2, axis=0) / dt**2
    assert np.abs(v).max() <= geom.max_velocity_mps * (1 + 1e-9)
    assert np.abs(a).max() <= geom.max_acceleration_mps2 * (1 + 1e-9)
    assert np.abs(a[k0 - 1 :]).max() <= geom.park_acceleration_mps2 * (1 + 1e-9)
    assert np.isfinite(act["length"]).all()
    assert np.isfinite(rec.signals["/platform/cues"]["specific_force"]).all()
    # The summary says so.
    assert "input fault" in res.stdout
    assert re.search(rf"{expect_bad.sum()} non-finite samples.*t = {t0:.3f} s", res.stdout)


# -- the CSV reader and the resampler, in-process -----------------------------------------
def test_csv_layout_variants_read_the_same(tmp_path: Path):
    """Column order, extra columns (ignored), a byte-order mark, CRLF, quotes, comments
    anywhere: the same cues."""
    base = read_cues_csv(EXAMPLE)
    tab = _csv_table(EXAMPLE)
    order = ["yaw", "r", "t", "note", "f_z", "q", "f_y", "pitch", "p", "roll", "f_x"]
    rows = ["# reordered copy of the example", ",".join(order)]
    for k in range(tab["t"].size):
        vals = {c: repr(float(v[k])) for c, v in tab.items()}
        vals["note"] = '"a, quoted note"'
        rows.append(",".join(vals[c] for c in order))
        if k == 10:
            rows.append("  # a comment between samples")
    p = tmp_path / "variant.csv"
    p.write_bytes(("\ufeff" + "\r\n".join(rows) + "\r\n").encode("utf-8"))
    got = read_cues_csv(p)
    np.testing.assert_array_equal(got.t, base.t)
    np.testing.assert_array_equal(got.f_A, base.f_A)
    np.testing.assert_array_equal(got.w_A, base.w_A)
    np.testing.assert_array_equal(got.attitude, base.attitude)


@settings(max_examples=100, deadline=None)
@given(
    steps_100us=st.lists(st.integers(10, 300), min_size=1, max_size=60),
    t0=st.sampled_from([0.0, 3.5, 1234.0]),
    rate=st.sampled_from([50.0, 60.0, 120.0, 1000.0 / 7.0]),
    bad=st.sets(st.integers(0, 60), max_size=4),
    data=st.data(),
)
def test_resample_interpolates_and_never_hides_a_fault(steps_100us, t0, rate, bad, data):
    """Against a brute-force oracle: each grid point is the linear interpolation of its two
    bracketing samples (the sample itself when it falls on one), and NaN exactly when a
    sample it uses is not finite."""
    t = t0 + np.concatenate([[0], np.cumsum(steps_100us)]) * 1e-4
    n = t.size
    x = np.array(data.draw(st.lists(st.floats(-50, 50), min_size=n, max_size=n)))[:, None]
    x = np.hstack([x, 2.0 * x - 1.0])
    bad_idx = sorted(i for i in bad if i < n)
    x[bad_idx, 0] = np.nan
    x[bad_idx[:1], 1] = np.inf
    tg, xg = resample(t, x, rate)
    m = math.floor((t[-1] - t[0]) * rate + 1e-9) + 1
    assert tg.shape == (m,) and xg.shape == (m, 2)
    src = t - t[0]
    for k, tk in enumerate(tg):
        assert tk == k / rate and tk <= src[-1] + 1e-9
        j = max(i for i in range(n) if src[i] <= tk + 1e-9)  # the sample at or before tk
        for c in range(2):
            if abs(src[j] - tk) <= 1e-9:
                used, want = [j], x[j, c]
            else:
                w = (tk - src[j]) / (src[j + 1] - src[j])
                used, want = [j, j + 1], (1 - w) * x[j, c] + w * x[j + 1, c]
            if not np.isfinite(x[used, c]).all():
                assert np.isnan(xg[k, c]), (k, c)
            else:
                assert xg[k, c] == pytest.approx(want, rel=1e-12, abs=1e-12), (k, c)


# -- the recording reader: what a record-by-record walk finds, whatever the chunk layout -----
# ``b`` and ``c``: messages of one byte layout, under other names
_READER_FIELDS = (
    ("a", [("v", 3), ("s", 1)]),
    ("b", [("p", 3), ("q", 3)]),
    ("c", [("x", 3), ("y", 3)]),
)


def _write_signals(path: Path, plan, chunk_size: int, rng) -> dict:
    """An uncompressed MCAP of mcap's own writer with the signal channels of
    ``_READER_FIELDS`` and ``/events``; ``plan`` is the record sequence (a channel name, or
    ``"event"``). Returns per channel the values and log times written, and the events."""
    from mcap.writer import CompressionType, Writer

    from washout_sim.record.proto_signals import SignalLayout

    layouts = {n: SignalLayout(f"test.{n}", fields) for n, fields in _READER_FIELDS}
    want = {n: ([], []) for n in layouts}
    events = []
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType.NONE)
        w.start()
        cids = {}
        for n, lay in layouts.items():
            sid = w.register_schema(lay.full_name, "protobuf", lay.schema)
            cids[n] = w.register_channel(f"/{n}", "protobuf", sid)
        sid = w.register_schema("test.Event", "jsonschema", b'{"type": "object"}')
        ev = w.register_channel("/events", "json", sid)
        for k, what in enumerate(plan):
            t = 1000 * k
            if what == "event":
                events.append({"t_s": t / 1e9, "kind": "x", "detail": "y" * int(rng.integers(30))})
                w.add_message(ev, t, json.dumps(events[-1]).encode(), t)
                continue
            lay = layouts[what]
            v = rng.normal(size=lay.size)
            v[rng.random(lay.size) < 0.05] = np.nan
            want[what][0].append(v)
            want[what][1].append(t)
            w.add_message(cids[what], t, lay.encode(v), t)
        w.finish()
    return {"signals": want, "events": events, "layouts": layouts}


def _check_read(path: Path, written: dict) -> None:
    from washout_sim.record.reader import read_signal_fields

    full = read_recording(path)
    part = read_signal_fields(path, {f"/{n}": (fields[-1][0],) for n, fields in _READER_FIELDS})
    assert full.events == part.events == written["events"]
    for n, lay in written["layouts"].items():
        values, times = written["signals"][n]
        if not times:
            continue
        values = np.array(values)
        np.testing.assert_array_equal(full.log_time_ns[f"/{n}"], times)
        np.testing.assert_array_equal(part.log_time_ns[f"/{n}"], times)
        start = 0
        for name, size in lay.fields:
            col = values[:, start : start + size]
            col = col[:, 0] if size == 1 else col
            start += size
            assert _bit_equal(full.signals[f"/{n}"][name], col)
            if name == lay.fields[-1][0]:
                assert _bit_equal(part.signals[f"/{n}"][name], col)


def _bit_equal(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == np.asarray(b, dtype=np.float64).tobytes()


@settings(max_examples=60, deadline=None)
@given(
    group=st.lists(st.sampled_from("abc"), min_size=1, max_size=5),
    steps=st.integers(1, 80),
    breaks=st.sets(st.integers(0, 400), max_size=6),
    chunk_size=st.sampled_from([300, 2000, 20_000, 1 << 20]),
    seed=st.integers(0, 2**16),
)
def test_reader_takes_any_record_sequence_as_a_record_walk_would(
    tmp_path_factory, group, steps, breaks, chunk_size, seed
):
    """Loop steps repeat a group of records (the reader takes such repeats at once); events,
    dropped records and chunk ends break the repeats anywhere. Every value, log time and
    event comes back exactly as written, through both readers."""
    rng = np.random.default_rng(seed)
    plan = [name for _ in range(steps) for name in group]
    for i in sorted(breaks, reverse=True):
        if i < len(plan):
            if i % 2:
                plan.insert(i, "event")
            else:
                del plan[i]
    path = tmp_path_factory.mktemp("reader") / "signals.mcap"
    _check_read(path, _write_signals(path, plan, chunk_size, rng))


def _records(path: Path) -> tuple[bytearray, list[tuple[int, int, int]]]:
    """The file's bytes and, per message record in its single chunk, (offset, channel id,
    log time); the chunk's CRC is zeroed (no CRC), so records may be edited in place."""
    import struct

    blob = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        (chunk,) = make_reader(f).get_summary().chunk_indexes
    at = chunk.chunk_start_offset
    blob[at + 33 : at + 37] = bytes(4)  # uncompressed CRC: 0 = none
    pos = at + 9 + 8 * 3 + 4 + 4 + 8  # the records: after the chunk's fields ("" compression)
    end = at + chunk.chunk_length
    out = []
    while pos < end:
        op, length = struct.unpack_from("<BQ", blob, pos)
        if op == 5:
            cid, _, t = struct.unpack_from("<HIQ", blob, pos + 9)
            out.append((pos, cid, t))
        pos += 9 + length
    return blob, out


def test_a_changed_record_head_inside_repeats_is_read_as_a_record_walk_reads_it(tmp_path):
    """Channels ``b`` and ``c`` have one message layout: a ``b`` record relabelled ``c``
    in the middle of a run of repeats moves that message to ``c``, in file order; a record
    whose length no longer ends where the next begins is a corrupt file."""
    rng = np.random.default_rng(1)
    path = tmp_path / "repeats.mcap"
    written = _write_signals(path, ["a", "b", "c"] * 50, 1 << 20, rng)
    blob, recs = _records(path)
    ids = {n: recs[i][1] for i, n in enumerate("abc")}
    k = 31  # the 32nd loop step: well inside the run
    pos, cid, t = next(r for r in recs if r[1] == ids["b"] and r[2] == 1000 * (3 * k + 1))
    blob[pos + 9 : pos + 11] = ids["c"].to_bytes(2, "little")
    moved = tmp_path / "moved.mcap"
    moved.write_bytes(bytes(blob))
    vb, tb = written["signals"]["b"]
    vc, tc = written["signals"]["c"]
    written["signals"]["c"] = (vc[:k] + [vb[k]] + vc[k:], tc[:k] + [tb[k]] + tc[k:])
    written["signals"]["b"] = (vb[:k] + vb[k + 1 :], tb[:k] + tb[k + 1 :])
    _check_read(moved, written)

    blob[pos + 1 : pos + 9] = (int.from_bytes(blob[pos + 1 : pos + 9], "little") + 1).to_bytes(
        8, "little"
    )
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(blob))
    with pytest.raises(RecordingError, match="broken.mcap: .*undecodable|broken.mcap: corrupt"):
        read_recording(broken)


def test_a_channel_with_two_message_sizes_is_undecodable(tmp_path):
    """Repeats whose records of one channel differ in size go message by message: the
    topic's arrays have no fixed size, as the protobuf decoding says."""
    from mcap.writer import CompressionType, Writer

    from washout_sim.record.proto_signals import SignalLayout

    small, large = SignalLayout("test.v", [("v", 2)]), SignalLayout("test.v", [("v", 3)])
    path = tmp_path / "sizes.mcap"
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start()
        cid = w.register_channel(
            "/v", "protobuf", w.register_schema("test.v", "protobuf", small.schema)
        )
        for k in range(40):
            w.add_message(cid, 2 * k, small.encode([k, k]), 2 * k)
            w.add_message(cid, 2 * k + 1, large.encode([k, k, k]), 2 * k + 1)
        w.finish()
    with pytest.raises(RecordingError, match=r"topic /v: undecodable .*fixed size"):
        read_recording(path)


def test_each_stretch_of_faulty_samples_has_one_event_at_its_first_sample(tmp_path):
    """Three stretches of NaN samples (1, 3 and 40 samples; one across a block's end) on
    the loop's own grid: one ``replay.input_fault`` event each, at its first sample, in
    order, counting its samples; the flags mark exactly those samples."""
    from washout_sim.run.runs import replay_cues

    rate, n = 120, 600
    t = np.arange(n) / rate
    f = np.tile([0.0, 0.0, -G], (n, 1))
    stretches = [(100, 1), (150, 3), (230, 40)]  # (first sample, samples): 230..269 spans 240
    bad = np.zeros(n, dtype=bool)
    for k0, m in stretches:
        bad[k0 : k0 + m] = True
    f[bad, 0] = np.nan
    lines = ["t,f_x,f_y,f_z,p,q,r"] + [
        ",".join(repr(float(v)) for v in (t[k], *f[k])) + ",0.0,0.0,0.0" for k in range(n)
    ]
    csv = tmp_path / "stretches.csv"
    csv.write_text("\n".join(lines) + "\n")
    out = tmp_path / "stretches.mcap"
    replay_cues(csv, output=out, rerun="off", progress=False, rate_hz=rate)
    rec = read_recording(out)
    faults = [e for e in rec.events if e["kind"] == "replay.input_fault"]
    assert [round(e["t_s"] * rate) for e in faults] == [k0 for k0, _ in stretches]
    for e, (_, m) in zip(faults, stretches, strict=True):
        assert f"{m} samples" in e["detail"], e
    flags = rec.signals["/washout/command"]["input_fault"] == 1.0
    np.testing.assert_array_equal(flags, bad)
