"""MCAP recording contract (ARCHITECTURE sec. 5): writer, reader, safe writing, recovery.

Files are read back with the plain ``mcap`` reader and generic decoders (protobuf classes
built from the embedded FileDescriptorSet; ``json`` for ``/events``), not with our reader,
wherever the point is that the file is self-describing.
"""

from __future__ import annotations

import errno
import io
import json
import math
import shutil
import signal
import struct
import subprocess

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap.records import Chunk, Footer, Message, MessageIndex
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_protobuf.decoder import DecoderFactory

from washout_sim.infra.process_signals import deferred_signals, install_signal_handlers
from washout_sim.maths.frames import euler_to_matrix
from washout_sim.record import (
    McapRecorder,
    RecordingError,
    euler_to_quat_xyzw,
    leg_use,
    partial_path_for,
    read_recording,
    recover,
)
from washout_sim.record._chunk import MessageKind, OpenChunk, StepLayout, chunk_index
from washout_sim.record.foxglove import POSE_STEP, FoxgloveTemplates
from washout_sim.record.geometry import loop_order
from washout_sim.record.proto_signals import SignalLayout
from washout_sim.record.rerun_server import rerun_executable

DT_NS = 8_333_333  # one step at the default 120 Hz loop rate (ARCHITECTURE sec. 1)

CUES = [("specific_force", 3), ("angular_velocity", 3), ("airspeed", 1)]
ACT = [("length", 6), ("velocity", 6)]
POSE = [("position", 3), ("attitude", 3)]


def _legs(rng, n=6):
    base = rng.normal(size=(n, 3))
    top = rng.normal(size=(n, 3))
    return base, top


def _steps_of(values, t0=0):
    """Log times of ``len(values)`` loop steps from step ``t0``."""
    return (t0 + np.arange(len(values))) * DT_NS


def _write_run(path, n_steps=240, seed=0, block=60, **kw):
    """A small run: 3 signal topics, events, pose, in blocks of ``block`` steps as ``fly``
    writes them (a step with events ends its block); returns what was written."""
    rng = np.random.default_rng(seed)
    data = {
        "/aircraft/cues": rng.normal(size=(n_steps, 7)),
        "/platform/actuators": rng.normal(size=(n_steps, 12)),
        "/platform/pose": rng.normal(size=(n_steps, 6)),
    }
    base, top = _legs(rng)
    events = []
    meta = {"run": {"scenario": "test", "loop_rate_hz": "120"}, "software": {"v": "0"}}
    att = [("scenario.toml", "application/toml", b'name = "test"\n')]
    with McapRecorder(path, metadata=meta, attachments=att, **kw) as rec:
        chans = {
            "/aircraft/cues": rec.add_signal("/aircraft/cues", CUES, units={"airspeed": "m/s"}),
            "/platform/actuators": rec.add_signal("/platform/actuators", ACT),
            "/platform/pose": rec.add_signal("/platform/pose", POSE),
        }
        pose = data["/platform/pose"]
        q = euler_to_quat_xyzw(pose[:, 3:])
        use = np.tile(np.linspace(0.0, 1.0, 6), (n_steps, 1))
        tops = np.broadcast_to(top, (n_steps, 6, 3))
        k0 = 0
        while k0 < n_steps:
            k1 = min(k0 + block, n_steps)
            ev = [k for k in range(k0, k1) if k % 100 == 50]
            k1 = ev[0] + 1 if ev else k1
            rows = [(ch, data[topic][k0:k1]) for topic, ch in chans.items()]
            parts = (pose[k0:k1, :3], q[k0:k1], base, tops[k0:k1], use[k0:k1])
            rec.write_steps(_steps_of(rows[0][1], k0), rows, parts)
            if ev:
                t = ev[0] * DT_NS
                events.append((t, "limiter.stroke", f"leg {ev[0] % 6} clipped"))
                rec.event(t, *events[-1][1:])
            k0 = k1
    return {"data": data, "events": events, "meta": meta, "att": att, "base": base, "top": top}


class JsonDecoderFactory(McapDecoderFactory):
    """Generic JSON decoding: the message encoding says it all."""

    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def _message_class(schema_name: str, fds_bytes: bytes):
    """Generic: a protobuf class from an embedded FileDescriptorSet (no project code)."""
    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(fds_bytes).file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def _bits(values) -> list[int]:
    """IEEE bit patterns: equality that tells NaN payloads and -0.0 apart."""
    return np.asarray(values, dtype=np.float64).view(np.uint64).tolist()


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    written = _write_run(path)
    return path, written


# -- self-description, read with the generic mcap reader --------------------------------
def test_every_channel_has_embedded_schema(run_file):
    path, _ = run_file
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {ch.topic: ch for ch in summary.channels.values()}
    assert set(topics) == {
        "/aircraft/cues",
        "/platform/actuators",
        "/platform/pose",
        "/events",
        "/platform/pose/foxglove",
        "/tf",
        "/platform/legs",
    }
    for ch in topics.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.schema_id != 0 and len(schema.data) > 0
        if ch.topic == "/events":
            assert (ch.message_encoding, schema.encoding) == ("json", "jsonschema")
            json.loads(schema.data)
        else:
            assert (ch.message_encoding, schema.encoding) == ("protobuf", "protobuf")
            _message_class(schema.name, schema.data)  # a complete descriptor set
    assert summary.schemas[topics["/aircraft/cues"].schema_id].name == "washout_sim.aircraft.cues"
    assert summary.schemas[topics["/tf"].schema_id].name == "foxglove.FrameTransform"
    assert summary.schemas[topics["/platform/pose/foxglove"].schema_id].name == (
        "foxglove.PoseInFrame"
    )
    assert summary.schemas[topics["/platform/legs"].schema_id].name == "foxglove.SceneUpdate"


def test_signal_topics_generic_protobuf(run_file):
    path, w = run_file
    got: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        for _, channel, msg, obj in reader.iter_decoded_messages(
            topics=["/aircraft/cues", "/platform/actuators", "/platform/pose"]
        ):
            assert msg.publish_time == msg.log_time
            got.setdefault(channel.topic, []).append((msg.log_time, msg.sequence, obj))
    layouts = {"/aircraft/cues": CUES, "/platform/actuators": ACT, "/platform/pose": POSE}
    for topic, layout in layouts.items():
        rows = got[topic]
        n = w["data"][topic].shape[0]
        # one message per step, log_time = k * dt in integer ns, sequence counts up
        assert [r[0] for r in rows] == [k * DT_NS for k in range(n)]
        assert [r[1] for r in rows] == list(range(n))
        for k, (_, _, obj) in enumerate(rows):
            flat = []
            for name, size in layout:
                v = getattr(obj, name)
                assert len(v) == size if size > 1 else isinstance(v, float)
                flat.extend([v] if size == 1 else v)
            assert _bits(flat) == _bits(w["data"][topic][k])


def test_signal_schema_is_the_field_list(run_file):
    """proto3, package + message from the topic, field i = i-th field, double or packed."""
    path, _ = run_file
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    for topic, layout in {"/aircraft/cues": CUES, "/platform/actuators": ACT}.items():
        ch = by_topic[topic]
        schema = summary.schemas[ch.schema_id]
        (fd,) = descriptor_pb2.FileDescriptorSet.FromString(schema.data).file
        assert fd.syntax == "proto3" and fd.package == "washout_sim." + topic.split("/")[1]
        (msg,) = fd.message_type
        assert f"{fd.package}.{msg.name}" == schema.name
        F = descriptor_pb2.FieldDescriptorProto
        assert [(x.name, x.number, x.type) for x in msg.field] == [
            (name, i, F.TYPE_DOUBLE) for i, (name, _) in enumerate(layout, start=1)
        ]
        labels = [x.label for x in msg.field]
        assert labels == [F.LABEL_REPEATED if k > 1 else F.LABEL_OPTIONAL for _, k in layout]
    assert by_topic["/aircraft/cues"].metadata == {"units.airspeed": "m/s"}


def test_metadata_and_attachment(run_file):
    path, w = run_file
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        atts = [(a.name, a.media_type, a.data) for a in reader.iter_attachments()]
    assert meta == w["meta"]
    assert atts == w["att"]


def test_protobuf_topics_generic_decoder(run_file):
    path, w = run_file
    msgs: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, msg, obj in reader.iter_decoded_messages(
            topics=["/tf", "/platform/pose/foxglove", "/platform/legs"]
        ):
            msgs.setdefault(channel.topic, []).append((msg.log_time, obj))
    n = w["data"]["/platform/pose"].shape[0]
    pose = w["data"]["/platform/pose"]
    # /tf: static world -> base (180 deg about x) at t=0, then base -> platform every step
    tf = msgs["/tf"]
    first = tf[0][1]
    assert (tf[0][0], first.parent_frame_id, first.child_frame_id) == (0, "world", "base")
    r = first.rotation
    assert (r.x, r.y, r.z, r.w) == (1.0, 0.0, 0.0, 0.0)
    moving = tf[1:]
    assert len(moving) == n
    for k, (t, m) in enumerate(moving):
        assert t == k * DT_NS and m.timestamp.seconds * 10**9 + m.timestamp.nanos == t
        assert (m.parent_frame_id, m.child_frame_id) == ("base", "platform")
        tr = m.translation
        assert [tr.x, tr.y, tr.z] == pose[k, :3].tolist()
    poses = msgs["/platform/pose/foxglove"]
    assert len(poses) == n
    for k, (_, m) in enumerate(poses):
        assert m.frame_id == "base"
        q = m.pose.orientation
        np.testing.assert_allclose(
            [q.x, q.y, q.z, q.w], euler_to_quat_xyzw(pose[k, 3:]), rtol=0, atol=1e-15
        )
    scenes = msgs["/platform/legs"]
    assert len(scenes) == n
    ent = scenes[-1][1].entities[0]
    assert ent.frame_id == "base"
    legs = ent.lines[0]
    assert legs.type == 2 and len(legs.points) == 12 and len(legs.colors) == 12  # LINE_LIST
    pts = np.array([[p.x, p.y, p.z] for p in legs.points])
    np.testing.assert_array_equal(pts[0::2], w["base"])
    np.testing.assert_array_equal(pts[1::2], w["top"])
    # colour ramp: leg use 0 -> green, 1 -> red; both ends of a leg the same colour
    cols = np.array([[c.r, c.g, c.b] for c in legs.colors])
    np.testing.assert_allclose(cols[0], [0, 1, 0])
    np.testing.assert_allclose(cols[-1], [1, 0, 0])
    np.testing.assert_array_equal(cols[0::2], cols[1::2])
    assert np.all(np.diff(cols[0::2, 0]) > 0)


def test_statistics_and_rate(run_file):
    path, w = run_file
    n = w["data"]["/platform/pose"].shape[0]
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    stats = summary.statistics
    by_topic = {summary.channels[cid].topic: c for cid, c in stats.channel_message_counts.items()}
    assert by_topic["/aircraft/cues"] == by_topic["/platform/pose/foxglove"] == n
    assert by_topic["/tf"] == n + 1
    assert by_topic["/events"] == len(w["events"])
    assert stats.message_start_time == 0 and stats.message_end_time == (n - 1) * DT_NS
    assert stats.metadata_count == 2 and stats.attachment_count == 1


def test_rerun_mcap_check_accepts_file(run_file):
    """Independent structural check by Rerun's MCAP loader (Rust)."""
    path, _ = run_file
    res = subprocess.run(
        [rerun_executable(), "mcap", "check", str(path)], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stdout + res.stderr


# -- our reader ----------------------------------------------------------------------------
def test_read_recording_matches_written(run_file):
    path, w = run_file
    rec = read_recording(path)
    cues = rec.signals["/aircraft/cues"]
    d = w["data"]["/aircraft/cues"]
    np.testing.assert_array_equal(cues["specific_force"], d[:, 0:3])
    np.testing.assert_array_equal(cues["angular_velocity"], d[:, 3:6])
    assert cues["airspeed"].shape == (d.shape[0],)
    np.testing.assert_array_equal(cues["airspeed"], d[:, 6])
    act = rec.signals["/platform/actuators"]
    assert act["length"].shape == (d.shape[0], 6)
    np.testing.assert_array_equal(act["velocity"], w["data"]["/platform/actuators"][:, 6:])
    assert rec.log_time_ns["/platform/pose"].dtype == np.int64
    np.testing.assert_array_equal(rec.log_time_ns["/platform/pose"], np.arange(d.shape[0]) * DT_NS)
    assert [(round(e["t_s"] * 1e9), e["kind"], e["detail"]) for e in rec.events] == w["events"]
    assert rec.metadata == w["meta"]
    assert rec.attachments == {"scenario.toml": w["att"][0][2]}
    # protobuf topics are not signals
    assert set(rec.signals) == {"/aircraft/cues", "/platform/actuators", "/platform/pose"}


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)
hostile = st.one_of(
    finite_or_not,
    st.sampled_from([0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1e308, -1e308, math.inf]),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(hostile, min_size=5, max_size=5))
def test_template_bytes_are_protobuf(values):
    """The template encoding parses (protobuf library, generic class) to the same bits, equals
    what protobuf serialises where no field is zero (protobuf omits zeros), and decodes back."""
    layout = SignalLayout("washout_sim.t.x", [("a", 1), ("b", 3), ("c", 1)])
    data = layout.encode(values)
    cls = _message_class(layout.full_name, layout.schema)
    m = cls.FromString(data)
    assert _bits([m.a, *m.b, m.c]) == _bits(values)
    ref = cls(a=values[0], b=values[1:4], c=values[4])
    assert _bits(list(cls.FromString(ref.SerializeToString()).b)) == _bits(values[1:4])
    if all(v != 0 for v in values):
        assert data == ref.SerializeToString()
    cols = layout.decode(data * 3)
    assert _bits(cols["b"][2]) == _bits(values[1:4]) and cols["b"].shape == (3, 3)
    assert _bits(cols["a"]) == _bits([values[0]] * 3)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.lists(hostile, min_size=3, max_size=3), min_size=1, max_size=30))
def test_non_finite_round_trip_through_file(tmp_path, rows):
    """Generic decode gives every value back exactly; our reader maps non-finite to NaN."""
    path = tmp_path / "nan.mcap"
    path.unlink(missing_ok=True)
    with McapRecorder(path, metadata={}) as rec:
        ch = rec.add_signal("/x", [("v", 2), ("s", 1)])
        rec.write_steps(np.arange(len(rows)), [(ch, np.array(rows))])
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        objs = [o for _, _, _, o in reader.iter_decoded_messages(topics=["/x"])]
    assert [_bits([*o.v, o.s]) for o in objs] == [_bits(r) for r in rows]
    got = read_recording(path).signals["/x"]
    want = np.array(rows)
    want[~np.isfinite(want)] = np.nan
    np.testing.assert_array_equal(np.column_stack([got["v"], got["s"]]), want)


# -- errors ----------------------------------------------------------------------------
def test_read_recording_errors(tmp_path, run_file):
    good, _ = run_file
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"this is not an mcap file at all, really")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    blob = good.read_bytes()
    cases = {garbage: "not an MCAP", empty: "not an MCAP"}
    for frac in (0.1, 0.5, 0.9, 0.999):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(blob[: int(len(blob) * frac)])
        cases[cut] = ""
    flipped = bytearray(blob)
    flipped[_chunk_ends(good)[1][0] - 100] ^= 0xFF  # inside the second chunk's data (CRC'd)
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(flipped))
    cases[bad] = ""
    for p, text in cases.items():
        with pytest.raises(RecordingError) as ei:
            read_recording(p)
        assert isinstance(ei.value, ValueError)
        assert p.name in str(ei.value) and text in str(ei.value)


def test_writer_rejects_bad_input(tmp_path):
    with McapRecorder(tmp_path / "a.mcap", metadata={}) as rec:
        ch = rec.add_signal("/a", [("v", 3)])
        with pytest.raises(ValueError, match=r"expected \(2, 3\) values"):
            rec.write_steps([0, 1], [(ch, np.zeros((2, 2)))])
        with pytest.raises(ValueError, match=r"expected \(2, 3\) values"):
            rec.write_steps([0, 1], [(ch, np.zeros((3, 3)))])
        with pytest.raises(ValueError, match="expected 3 values"):
            rec.write(ch, 0, [1.0, 2.0])
        with pytest.raises(ValueError, match=">= 0"):
            rec.write_steps([-1, 0], [(ch, np.zeros((2, 3)))])
        with pytest.raises(ValueError, match="one message per channel"):
            rec.write_steps([0], [(ch, np.zeros((1, 3))), (ch, np.zeros((1, 3)))])
        legs = np.zeros((6, 3))
        good = (np.zeros((2, 3)), np.zeros((2, 4)), legs, np.zeros((2, 6, 3)), np.zeros((2, 6)))
        for i, wrong in enumerate([(2, 4), (2, 3), (5, 3), (2, 5, 3), (2, 7)]):
            pose = tuple(np.zeros(wrong) if j == i else a for j, a in enumerate(good))
            with pytest.raises(ValueError, match="pose: expected"):
                rec.write_steps([0, 1], [(ch, np.zeros((2, 3)))], pose)
        with pytest.raises(ValueError, match="already registered"):
            rec.add_signal("/a", [("v", 1)])
        with pytest.raises(ValueError, match="start with"):
            rec.add_signal("b", [("v", 1)])
        for bad in ([], [("v", 0)], [("v", 1), ("v", 2)], [("", 1)], [("v", 1.5)]):
            with pytest.raises(ValueError):
                rec.add_signal("/c", bad)
        # protobuf names: identifiers only, no clashing JSON names
        for bad in ([('we"ird %s', 1)], [("a-b", 1)], [("class", 1)], [("a_b", 1), ("aB", 1)]):
            with pytest.raises(ValueError):
                rec.add_signal("/c", bad)
        with pytest.raises(ValueError, match="unknown fields"):
            rec.add_signal("/d", [("v", 1)], units={"w": "m"})
    with pytest.raises(RuntimeError, match="closed"):
        rec.write_steps([1], [(ch, np.zeros((1, 3)))])
    with pytest.raises(RuntimeError, match="closed"):
        rec.event(1, "kind")
    with open(tmp_path / "a.mcap", "rb") as f:  # nothing of the rejected calls was written
        assert make_reader(f).get_summary().statistics.message_count == 1  # world -> base
    with pytest.raises(TypeError, match="str"):
        McapRecorder(tmp_path / "b.mcap", metadata={"run": {"rate": 120}})
    assert not partial_path_for(tmp_path / "b.mcap").exists()


def _messages(path) -> list[tuple]:
    """Every message in file order: (topic, log time, publish time, sequence, bytes)."""
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        return [
            (c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
            for _, c, m in reader.iter_messages(log_time_order=False)
        ]


@pytest.mark.parametrize("block", [1, 7, 60, 240])
def test_blocks_of_any_size_write_the_same_messages(tmp_path, block):
    """A run written in blocks of 1, 7, 60 or 240 steps has the same messages, byte for
    byte, as one written a step at a time through ``write`` and one-step blocks."""
    _write_run(tmp_path / "blocks.mcap", block=block)
    path = tmp_path / "steps.mcap"
    rng = np.random.default_rng(0)  # the draws of _write_run(seed=0)
    data = [rng.normal(size=(240, w)) for w in (7, 12, 6)]
    base, top = _legs(rng)
    q = euler_to_quat_xyzw(data[2][:, 3:])
    use = np.linspace(0.0, 1.0, 6)[None]
    meta = {"run": {"scenario": "test", "loop_rate_hz": "120"}, "software": {"v": "0"}}
    att = [("scenario.toml", "application/toml", b'name = "test"\n')]
    with McapRecorder(path, metadata=meta, attachments=att) as rec:
        chans = [
            rec.add_signal("/aircraft/cues", CUES, units={"airspeed": "m/s"}),
            rec.add_signal("/platform/actuators", ACT),
            rec.add_signal("/platform/pose", POSE),
        ]
        for k in range(240):
            t = k * DT_NS
            for ch, d in zip(chans[:2], data[:2], strict=True):
                rec.write(ch, t, d[k])
            pose = (data[2][k : k + 1, :3], q[k : k + 1], base, top[None], use)
            rec.write_steps([t], [(chans[2], data[2][k : k + 1])], pose)
            if k % 100 == 50:
                rec.event(t, "limiter.stroke", f"leg {k % 6} clipped")
    got, want = _messages(tmp_path / "blocks.mcap"), _messages(path)
    assert len(got) == 240 * 6 + 2 + 1 and got == want  # + events, static transform


def test_topic_names_become_protobuf_names(tmp_path):
    with McapRecorder(tmp_path / "n.mcap", metadata={}) as rec:
        a = rec.add_signal("/3d/for-x", [("v", 1)])
        b = rec.add_signal("/a", [("v", 1)], schema_name="my.pkg.Msg")
        rec.write_steps([0], [(a, [[1.0]]), (b, [[2.0]])])
    with open(tmp_path / "n.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    names = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert names["/3d/for-x"] == "washout_sim._3d.for_x" and names["/a"] == "my.pkg.Msg"
    got = read_recording(tmp_path / "n.mcap").signals
    assert got["/3d/for-x"]["v"].tolist() == [1.0] and got["/a"]["v"].tolist() == [2.0]


# -- safe writing ------------------------------------------------------------------------
def test_partial_then_rename(tmp_path):
    final = tmp_path / "run.mcap"
    final.write_bytes(b"previous run")
    part = partial_path_for(final)
    assert part == tmp_path / ".run.mcap.partial"
    with McapRecorder(final, metadata={}) as rec:
        ch = rec.add_signal("/a", [("v", 1)])
        v = np.arange(500.0)[:, None]
        rec.write_steps(_steps_of(v), [(ch, v)])
        assert part.exists()
        assert final.read_bytes() == b"previous run"  # replaced only by the final rename
    assert not part.exists()
    np.testing.assert_array_equal(read_recording(final).signals["/a"]["v"], np.arange(500.0))


def test_exception_in_block_still_finishes(tmp_path):
    final = tmp_path / "crash.mcap"
    with pytest.raises(ZeroDivisionError):
        with McapRecorder(final, metadata={"run": {"a": "b"}}) as rec:
            ch = rec.add_signal("/a", [("v", 1)])
            rec.write_steps(np.arange(10), [(ch, np.arange(10.0)[:, None])])
            1 / 0  # noqa: B018
    assert not partial_path_for(final).exists()
    assert read_recording(final).signals["/a"]["v"].size == 10


def test_interrupted_block_leaves_the_file_as_before_it(tmp_path, monkeypatch):
    """A Ctrl-C in the middle of framing a block (here: once its records are framed, before
    they are committed) writes none of the block, and the file still finishes valid with
    every earlier block."""
    import washout_sim.record._chunk as chunk_module

    final = tmp_path / "stopped.mcap"
    frame = chunk_module._frame_steps

    def interrupted(rows, *args):
        frame(rows, *args)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        with McapRecorder(final, metadata={}) as rec:
            a, b = rec.add_signal("/a", [("v", 1)]), rec.add_signal("/b", [("v", 1)])
            v = np.arange(60.0)[:, None]
            rec.write_steps(_steps_of(v), [(a, v), (b, v)])
            monkeypatch.setattr(chunk_module, "_frame_steps", interrupted)
            rec.write_steps(_steps_of(v, 60), [(a, v), (b, v)])
    assert [m[:4] for m in _messages(final)[1:]] == [
        (topic, k * DT_NS, k * DT_NS, k) for k in range(60) for topic in ("/a", "/b")
    ]


def test_abort_deletes_partial(tmp_path):
    final = tmp_path / "x.mcap"
    final.write_bytes(b"keep me")
    with McapRecorder(final, metadata={}) as rec:
        rec.add_signal("/a", [("v", 1)])
        rec.abort()
    assert not partial_path_for(final).exists()
    assert final.read_bytes() == b"keep me"


def test_existing_partial_is_not_clobbered(tmp_path):
    final = tmp_path / "x.mcap"
    partial_path_for(final).write_bytes(b"leftover of a killed run")
    with pytest.raises(FileExistsError, match="recover"):
        McapRecorder(final, metadata={})
    assert partial_path_for(final).read_bytes() == b"leftover of a killed run"


def test_identical_runs_give_identical_bytes(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    _write_run(a, n_steps=100, seed=3)
    _write_run(b, n_steps=100, seed=3)
    assert a.read_bytes() == b.read_bytes()


def _messages_on_disk(path) -> list[int]:
    """Log times of the messages in intact chunks of a possibly unfinished file."""
    times = []
    with open(path, "rb") as f:
        try:
            for r in StreamReader(f, emit_chunks=True).records:
                if isinstance(r, Chunk):
                    times += [m.log_time for m in breakup_chunk(r, True) if hasattr(m, "log_time")]
        except Exception:
            pass
    return times


@pytest.mark.parametrize("block", [1, 60])
@pytest.mark.parametrize("interval_s", [0.25, 0.5, 1.0])
def test_flush_interval_bounds_unwritten_data(tmp_path, interval_s, block):
    """While running, what is on disk lags the newest message by at most two chunks: the
    open one and the one the writer thread may still be writing (each the interval and one
    block of steps: a chunk closes after the block that passes the interval), never more:
    a chunk is handed to the thread only once the one before is written."""
    final = tmp_path / "live.mcap"
    with McapRecorder(final, metadata={}, flush_interval_s=interval_s) as rec:
        chans = [rec.add_signal(f"/s{i}", [("v", 7)]) for i in range(6)]
        base, top = _legs(np.random.default_rng(1))
        checked = 0
        for k0 in range(0, 4 * 120, block):
            k = np.arange(k0, k0 + block)
            v = np.repeat(k[:, None], 7, axis=1).astype(float)
            n = block
            pose = ([[0, 0, -1.0]] * n, [[0, 0, 0, 1.0]] * n, base, [top] * n, np.zeros((n, 6)))
            rec.write_steps(k * DT_NS, [(ch, v) for ch in chans], pose)
            if block > 1 or k0 % 37 == 0:
                on_disk = _messages_on_disk(rec.partial_path)  # what a SIGKILL would leave
                newest = max(on_disk, default=0)
                assert k[-1] * DT_NS - newest <= 2 * (interval_s * 1e9 + block * DT_NS)
                checked += 1
        assert checked >= 8
        rec.abort()


# -- recovery ----------------------------------------------------------------------------
def _chunk_ends(path) -> list[tuple[int, int]]:
    """(end offset, cumulative message count) after each chunk of a complete file."""
    out = []
    total = 0
    with open(path, "rb") as f:
        for r in StreamReader(f, emit_chunks=True).records:
            if isinstance(r, Chunk):
                total += sum(1 for m in breakup_chunk(r) if hasattr(m, "log_time"))
                out.append((f.tell(), total))
            if isinstance(r, Footer):
                break
    return out


@pytest.mark.parametrize("frac", [0.02, 0.2, 0.5, 0.77, 0.95])
def test_recover_truncated(tmp_path, run_file, frac):
    good, _ = run_file
    blob = good.read_bytes()
    cut_at = int(len(blob) * frac)
    broken = tmp_path / ".run.mcap.partial"
    broken.write_bytes(blob[:cut_at])
    out = tmp_path / "run.mcap"
    rep = recover(broken, out)
    # all messages of the chunks that end before the cut survive, nothing else
    ends = _chunk_ends(good)
    expect = max([c for end, c in ends if end <= cut_at], default=0)
    # /tf world->base sits in the first chunk: counts include it
    assert rep.messages_kept == expect
    assert rep.complete is False and rep.bytes_read <= cut_at
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), JsonDecoderFactory()])
        assert reader.get_summary().statistics.message_count == expect
        assert sum(1 for _ in reader.iter_decoded_messages()) == expect
    rec = read_recording(out)  # a valid, complete file
    assert rec.metadata["run"]["scenario"] == "test"
    assert rec.attachments["scenario.toml"].startswith(b"name")


def test_recover_complete_file_is_lossless(tmp_path, run_file):
    good, _ = run_file
    out = tmp_path / "copy.mcap"
    rep = recover(good, out)
    with open(good, "rb") as f:
        n = make_reader(f).get_summary().statistics.message_count
    assert rep.complete and rep.messages_kept == n and rep.stop_reason == "footer"
    a, b = read_recording(good), read_recording(out)
    for topic in a.signals:
        for k in a.signals[topic]:
            np.testing.assert_array_equal(a.signals[topic][k], b.signals[topic][k])
    assert a.events == b.events and a.metadata == b.metadata


def test_recover_refuses_to_overwrite(tmp_path, run_file):
    good, _ = run_file
    out = tmp_path / "exists.mcap"
    out.write_bytes(b"precious")
    with pytest.raises(FileExistsError):
        recover(good, out)
    assert out.read_bytes() == b"precious"
    recover(good, out, force=True)
    assert read_recording(out).signals
    with pytest.raises(ValueError, match="different"):
        recover(out, out, force=True)
    junk = tmp_path / "junk"
    junk.write_bytes(b"nope nope nope nope")
    with pytest.raises(ValueError, match="not an MCAP"):
        recover(junk, tmp_path / "j.mcap")


def test_recover_header_only(tmp_path):
    """Killed before the first chunk: metadata and attachments still come back."""
    final = tmp_path / "early.mcap"
    rec = McapRecorder(final, metadata={"run": {"a": "1"}}, attachments=[("s", "text/plain", b"x")])
    ch = rec.add_signal("/a", [("v", 1)])
    rec.write_steps([0], [(ch, [[1.0]])])  # still in the open chunk
    broken = shutil.copy(rec.partial_path, tmp_path / "copy.partial")
    rec.abort()
    rep = recover(broken, final)
    assert rep.messages_kept == 0 and rep.last_time_ns is None
    got = read_recording(final)
    assert got.metadata == {"run": {"a": "1"}} and got.attachments == {"s": b"x"}


# -- signals ---------------------------------------------------------------------------
def test_install_signal_handlers():
    before_int = signal.getsignal(signal.SIGINT)
    before_term = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as ei:
        with install_signal_handlers():
            signal.raise_signal(signal.SIGTERM)
    assert ei.value.code == 143
    with pytest.raises(KeyboardInterrupt):
        with install_signal_handlers():
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before_int
    assert signal.getsignal(signal.SIGTERM) is before_term


def test_deferred_signals_deliver_after_the_block():
    """A SIGTERM inside the block lets the block finish, then stops (once, however many)."""
    done = []
    with pytest.raises(SystemExit) as ei:
        with install_signal_handlers():
            with deferred_signals():
                signal.raise_signal(signal.SIGTERM)
                signal.raise_signal(signal.SIGTERM)
                done.append("rest of the block")
            done.append("after the block")  # not reached: the held signal is delivered first
    assert ei.value.code == 143 and done == ["rest of the block"]
    before = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with deferred_signals():  # an ignored signal stays ignored
            signal.raise_signal(signal.SIGTERM)
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, before)


def test_nested_deferred_signals_deliver_after_the_outer_block():
    """A block inside another holds too, and the signal comes after the outer one, once;
    the handlers are the same objects as before."""
    done = []
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with deferred_signals():
            with deferred_signals():
                signal.raise_signal(signal.SIGINT)
                done.append("inner")
            done.append("outer")  # the inner block's end delivers nothing
            signal.raise_signal(signal.SIGINT)
        done.append("after")  # not reached
    assert done == ["inner", "outer"]
    assert signal.getsignal(signal.SIGINT) is before
    later = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_signals():  # the depth went back to 0: a later block holds again
            signal.raise_signal(signal.SIGINT)
            later.append("held")
    assert later == ["held"]


def test_signal_during_close_is_deferred(tmp_path, monkeypatch):
    """A SIGTERM while the file is being finished is delivered after, not in the middle."""
    final = tmp_path / "late.mcap"
    rec = McapRecorder(final, metadata={})
    ch = rec.add_signal("/a", [("v", 1)])
    rec.write_steps(np.arange(100), [(ch, np.arange(100.0)[:, None])])
    real_finish = rec._w.finish

    def finish_with_signal():
        signal.raise_signal(signal.SIGTERM)
        real_finish()

    monkeypatch.setattr(rec._w, "finish", finish_with_signal)
    with install_signal_handlers():
        with pytest.raises(SystemExit):
            rec.close()
    assert read_recording(final).signals["/a"]["v"].size == 100


# -- geometry helpers ------------------------------------------------------------------
def _quat_to_matrix(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


angles = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles)
def test_quaternion_matches_euler_matrix(phi, theta, psi):
    """Same rotation as R = Rz(psi) Ry(theta) Rx(phi) (frames.euler_to_matrix, seed eq. 1)."""
    e = np.array([phi, theta, psi])
    q = euler_to_quat_xyzw(e)
    assert abs(np.linalg.norm(q) - 1) < 1e-14
    np.testing.assert_allclose(_quat_to_matrix(q), euler_to_matrix(e), atol=1e-14)


def test_quaternion_vectorised():
    e = np.random.default_rng(2).uniform(-1, 1, size=(20, 3))
    np.testing.assert_array_equal(euler_to_quat_xyzw(e)[7], euler_to_quat_xyzw(e[7]))
    assert tuple(euler_to_quat_xyzw([math.pi, 0, 0]).round(15)) == (1.0, 0.0, 0.0, 0.0)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0.5, 2.0), st.floats(0.05, 1.0), st.lists(st.floats(-1, 2), min_size=6, max_size=6)
)
def test_leg_use(lo, stroke, ls):
    hi = lo + stroke
    L = lo + np.array(ls) * stroke
    u = leg_use(L, lo, hi)
    assert np.all((u >= 0) & (u <= 1))
    mid = leg_use([lo, hi, 0.5 * (lo + hi)] * 2, lo, hi)
    np.testing.assert_allclose(mid, [1, 1, 0] * 2, rtol=0, atol=1e-12)
    inside = (L >= lo) & (L <= hi)
    want = 1 - np.minimum(L - lo, hi - L)[inside] / (stroke / 2)
    np.testing.assert_allclose(u[inside], want, rtol=0, atol=1e-12)
    assert np.all(u[~inside] == 1)
    assert leg_use([np.nan] * 6, lo, hi).tolist() == [1.0] * 6
    with pytest.raises(ValueError):
        leg_use(L, hi, lo)


def test_events_are_json(run_file):
    """``/events`` stays JSON: one ASCII object per message, as its schema says."""
    path, w = run_file
    with open(path, "rb") as f:
        texts = [m.data.decode("ascii") for _, _, m in make_reader(f).iter_messages(["/events"])]
    assert len(texts) == len(w["events"]) > 0
    assert [sorted(json.loads(t)) for t in texts] == [["detail", "kind", "t_s"]] * len(texts)


def _chunk_records(path):
    """(chunk, its records) in file order and the message indexes, by the mcap stream reader."""
    chunks, indexes = [], []
    with open(path, "rb") as f:
        for r in StreamReader(f, emit_chunks=True).records:
            if isinstance(r, Chunk):
                chunks.append(r)
            elif isinstance(r, MessageIndex):
                indexes.append((len(chunks) - 1, r))
    return chunks, indexes


def test_chunks_interleave_steps_and_indexes_point_at_messages(run_file):
    """Records in a chunk are in log-time order, one step's topics together; every message
    index entry is the offset of a message of its channel at its log time."""
    path, w = run_file
    chunks, indexes = _chunk_records(path)
    assert len(chunks) >= 3
    times, per_step = [], {}
    for c in chunks:
        for m in breakup_chunk(c, validate_crc=True):
            if isinstance(m, Message):
                times.append(m.log_time)
                per_step.setdefault(m.log_time, []).append(m.channel_id)
    assert times == sorted(times)
    n = w["data"]["/aircraft/cues"].shape[0]
    # each step's messages sit together, one per channel (t = 0 also has the static /tf)
    assert len(per_step) == n
    assert all(len(set(v)) == len(v) for t, v in per_step.items() if t > 0)
    seen = 0
    for ci, idx in indexes:
        raw = _decompressed(chunks[ci])
        for t, off in idx.records:
            op, _, cid, _, log_time = struct.unpack_from("<BQHIQ", raw, off)
            assert (op, cid, log_time) == (0x05, idx.channel_id, t)
            seen += 1
    assert seen == len(times)


def _decompressed(chunk) -> bytes:
    import zstandard

    return zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)


steps_call = st.tuples(
    st.just("steps"),
    st.integers(0, 3),  # dt, ms
    st.integers(1, 4),  # steps in the block
    st.sampled_from([("a",), ("b",), ("a", "b"), ("b", "a"), ()]),  # signals, in order
    st.booleans(),  # with the pose
)
calls = st.lists(
    st.one_of(st.tuples(st.just("event"), st.integers(0, 3)), steps_call),
    min_size=1,
    max_size=60,
)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(calls, st.sampled_from([0.002, 0.05, 10.0]), st.sampled_from([600, 1 << 20]))
def test_any_call_sequence_is_recorded_in_order(tmp_path, seq, flush_s, chunk_size):
    """Whatever the blocks (their signals, order, pose, size) and events between them, and
    wherever chunks close, the file has every message in call order with its time,
    per-channel sequence and values."""
    path = tmp_path / "seq.mcap"
    path.unlink(missing_ok=True)
    rng = np.random.default_rng(len(seq))
    base, top = _legs(rng)
    want = []
    t = 0
    with McapRecorder(path, metadata={}, flush_interval_s=flush_s, chunk_size=chunk_size) as rec:
        ch = {"a": rec.add_signal("/a", [("v", 3)]), "b": rec.add_signal("/b", [("s", 1)])}
        for what, dt, *block in seq:
            t += dt * 1_000_000
            if what == "event":
                rec.event(t, "kind", str(t))
                want.append(("/events", t, str(t)))
                continue
            n, names, with_pose = block
            if not names and not with_pose:
                continue
            ts = t + np.arange(n) * 1_000_000
            t = int(ts[-1])
            rows = {w: rng.normal(size=(n, ch[w].size)) for w in names}
            p = rng.normal(size=(n, 3))
            pose = (p, [[0.0, 0.0, 0.0, 1.0]] * n, base, [top] * n, rng.uniform(size=(n, 6)))
            rec.write_steps(ts, [(ch[w], rows[w]) for w in names], pose if with_pose else None)
            for k in range(n):
                want += [("/" + w, int(ts[k]), _bits(rows[w][k])) for w in names]
                if with_pose:
                    tps = ("/platform/pose/foxglove", "/tf", "/legs")
                    want += [(tp, int(ts[k]), _bits(p[k])) for tp in tps]
    got = []
    seqs: dict[str, list[int]] = {}
    with open(path, "rb") as f:
        factories = [DecoderFactory(), JsonDecoderFactory()]
        reader = make_reader(f, decoder_factories=factories, validate_crcs=True)
        for _, c, m, o in reader.iter_decoded_messages(log_time_order=False):
            topic = "/legs" if c.topic == "/platform/legs" else c.topic
            seqs.setdefault(topic, []).append(m.sequence)
            if topic == "/a":
                got.append((topic, m.log_time, _bits(o.v)))
            elif topic == "/b":
                got.append((topic, m.log_time, _bits([o.s])))
            elif topic == "/events":
                got.append((topic, m.log_time, json.loads(m.data)["detail"]))
            elif topic == "/platform/pose/foxglove":
                p = o.pose.position
                got.append((topic, m.log_time, _bits([p.x, p.y, p.z])))
            elif topic == "/tf" and o.child_frame_id == "platform":
                tr = o.translation
                got.append((topic, m.log_time, _bits([tr.x, tr.y, tr.z])))
            elif topic == "/legs":
                pts = o.entities[0].lines[0].points
                assert _bits([pts[2].x, pts[2].y, pts[2].z]) == _bits(base[1])
                got.append((topic, m.log_time, got[-1][2] if got else None))
    assert [g[:2] for g in got] == [w[:2] for w in want]
    assert [g[2] for g in got if g[0] != "/legs"] == [w[2] for w in want if w[0] != "/legs"]
    for topic, s_ in seqs.items():
        assert s_ == list(range(len(s_))), topic


# -- Foxglove templates against the protobuf library ------------------------------------
def _reference_scene(t_ns, base, top, use, base_order, top_order, thickness=0.03):
    """The SceneUpdate as the protobuf library builds it (what the recorder used to do)."""
    msg = SceneUpdate()
    ent = msg.entities.add(frame_id="base", id="stewart")
    ent.timestamp.seconds, ent.timestamp.nanos = divmod(t_ns, 10**9)
    ent.metadata.add(key="colour", value="legs green (mid-stroke) to red (at a limit)")
    legs = ent.lines.add(type=LinePrimitive.LINE_LIST, thickness=thickness)
    legs.pose.orientation.w = 1.0
    for i in range(6):
        r = min(max(use[i], 0.0), 1.0) if use[i] == use[i] else 1.0
        for p in (base[i], top[i]):
            legs.points.add(x=p[0], y=p[1], z=p[2])
            legs.colors.add(r=r, g=1.0 - r, b=0.0, a=1.0)
    for pts, order, rgb in ((base, base_order, (0.5, 0.5, 0.5)), (top, top_order, (0.2, 0.4, 1))):
        line = ent.lines.add(type=LinePrimitive.LINE_LOOP, thickness=0.5 * thickness)
        line.pose.orientation.w = 1.0
        line.color.r, line.color.g, line.color.b, line.color.a = (*rgb, 1.0)
        for k in order:
            line.points.add(x=pts[k][0], y=pts[k][1], z=pts[k][2])
    return msg


def _encode_kind(wire, columns, values, t_ns):
    """Payloads of one template kind, framed as the recorder frames a block of steps."""
    chunk = OpenChunk()
    kind = MessageKind(1, wire, columns, ["ts"])
    chunk.add_steps(StepLayout([(kind, 0)]), t_ns, values)
    body, t0, t1, index = chunk.take()
    body = bytes(body)
    times, offs = index[1][:, 0], index[1][:, 1]
    assert (times == t_ns).all() and (t0, t1) == (int(t_ns.min()), int(t_ns.max()))
    return [body[o + 31 : o + kind.size] for o in offs.tolist()]


finite = st.floats(-1e6, 1e6, allow_nan=False)
stamps = st.integers(0, 2**64 - 1)  # any MCAP log time


N_USE = POSE_STEP.width("leg_use")  # the last field of a pose step
N_GEO = POSE_STEP.size - N_USE


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.lists(finite, min_size=N_GEO, max_size=N_GEO), min_size=1, max_size=4),
    st.lists(st.lists(hostile, min_size=N_USE, max_size=N_USE), min_size=4, max_size=4),
    st.lists(stamps, min_size=4, max_size=4),
)
def test_foxglove_templates_parse_as_the_protobuf_messages(geo, uses, stamps_):
    """Position, quaternion and joints any finite values, leg use anything (NaN too), any
    log time: the templates' bytes parse as what the protobuf library builds."""
    n = len(geo)
    values = np.column_stack([np.array(geo), np.array(uses[:n])])
    assert POSE_STEP.names[-1] == "leg_use"
    step = POSE_STEP.rows(values)
    t_ns = np.array(stamps_[:n], dtype=np.uint64)
    base, top = step["legs_base_B"][0], step["legs_top_B"][0]
    bo, to = loop_order(base), loop_order(top)
    fox = FoxgloveTemplates("base", "platform", bo, to)
    source = np.zeros((n, fox.width))
    source[:, : values.shape[1]] = values
    fox.colours(source)
    poses = _encode_kind(fox.pose, fox.pose_columns, source, t_ns)
    tfs = _encode_kind(fox.tf, fox.tf_columns, source, t_ns)
    scenes = _encode_kind(fox.scene, fox.scene_columns, source, t_ns)
    for k in range(n):
        t = int(t_ns[k])
        secs, nanos = divmod(t, 10**9)
        v = step[k]
        ref_pose = PoseInFrame(frame_id="base")
        ref_pose.timestamp.seconds, ref_pose.timestamp.nanos = secs, nanos
        p, q = ref_pose.pose.position, ref_pose.pose.orientation
        p.x, p.y, p.z = v["p_BP_B"].tolist()
        q.x, q.y, q.z, q.w = v["quat_xyzw"].tolist()
        assert PoseInFrame.FromString(poses[k]) == ref_pose
        ref_tf = FrameTransform(parent_frame_id="base", child_frame_id="platform")
        ref_tf.timestamp.seconds, ref_tf.timestamp.nanos = secs, nanos
        tr, rot = ref_tf.translation, ref_tf.rotation
        tr.x, tr.y, tr.z = v["p_BP_B"].tolist()
        rot.x, rot.y, rot.z, rot.w = v["quat_xyzw"].tolist()
        assert FrameTransform.FromString(tfs[k]) == ref_tf
        b, tp, use = v["legs_base_B"].tolist(), v["legs_top_B"].tolist(), v["leg_use"].tolist()
        ref = _reference_scene(t, b, tp, use, bo.tolist(), to.tolist())
        assert SceneUpdate.FromString(scenes[k]) == ref


def test_reader_decodes_protobuf_library_bytes(tmp_path):
    """Another writer's canonical protobuf (zeros omitted, so no fixed template) reads the
    same through the generic fallback."""
    from mcap.writer import Writer

    layout = SignalLayout("other.Sig", [("v", 3), ("s", 1)])
    cls = _message_class(layout.full_name, layout.schema)
    path = tmp_path / "pb.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(layout.full_name, "protobuf", layout.schema)
        cid = w.register_channel("/pb", "protobuf", sid)
        for k in range(4):
            v = [float(k), 0.0, math.inf]
            data = cls(v=v, s=-float(k)).SerializeToString()
            w.add_message(cid, k, data, k)
        w.finish()
    got = read_recording(path).signals["/pb"]
    np.testing.assert_array_equal(got["s"], [0.0, -1.0, -2.0, -3.0])
    np.testing.assert_array_equal(got["v"][:, 0], np.arange(4.0))
    assert (got["v"][:, 1] == 0).all() and np.isnan(got["v"][:, 2]).all()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_compressions_read_back(tmp_path, compression):
    path = tmp_path / f"{compression}.mcap"
    with McapRecorder(path, metadata={}, compression=compression, chunk_size=4096) as rec:
        ch = rec.add_signal("/a", [("v", 2)])
        for k0 in range(0, 300, 30):
            k = np.arange(k0, k0 + 30)
            rec.write_steps(k * DT_NS, [(ch, np.column_stack([k, -k]))])
    with open(path, "rb") as f:
        reader = make_reader(f)
        chunks = reader.get_summary().chunk_indexes
        assert len(chunks) > 1
        assert {c.compression for c in chunks} == {"" if compression == "none" else compression}
        assert sum(1 for _ in reader.iter_messages(topics=["/a"])) == 300
    got = read_recording(path).signals["/a"]["v"]
    np.testing.assert_array_equal(got, np.column_stack([np.arange(300), -np.arange(300)]))


def test_reader_accepts_other_writers_layout(tmp_path):
    """A file from mcap's own Writer (unchunked) with our schema reads the same."""
    from mcap.writer import Writer

    from washout_sim.record.json_signals import signal_schema

    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start()
        schema = signal_schema("x", [("v", 3), ("s", 1)])
        sid = w.register_schema("x", "jsonschema", json.dumps(schema).encode())
        cid = w.register_channel("/x", "json", sid)
        for k in range(5):
            doc = {"v": [k, None, 1.5], "s": -k}
            w.add_message(cid, 10 * k, json.dumps(doc).encode(), 10 * k)
        w.finish()
    got = read_recording(path)
    np.testing.assert_array_equal(got.signals["/x"]["s"], -np.arange(5.0))
    assert np.isnan(got.signals["/x"]["v"][:, 1]).all()
    np.testing.assert_array_equal(got.log_time_ns["/x"], 10 * np.arange(5))


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_hostile_bytes_raise_recording_error_only(tmp_path, run_file, data):
    """Any truncation or byte damage gives a result or RecordingError, never another error."""
    good, _ = run_file
    blob = bytearray(good.read_bytes())
    cut = data.draw(st.integers(0, len(blob)))
    flips = data.draw(st.lists(st.integers(0, len(blob) - 1), max_size=4))
    for i in flips:
        blob[i] ^= data.draw(st.integers(1, 255))
    path = tmp_path / "hostile.mcap"
    path.write_bytes(bytes(blob[:cut]))
    try:
        read_recording(path)
    except RecordingError as e:
        assert path.name in str(e)
    # recovery of an undamaged prefix always yields a valid file
    path.write_bytes(good.read_bytes()[:cut])
    out = tmp_path / "recovered.mcap"
    try:
        rep = recover(path, out, force=True)
    except ValueError:
        with open(good, "rb") as f:
            next(iter(StreamReader(f).records))  # the header record
            header_end = f.tell()
        assert cut < header_end  # not even a header: nothing to recover
        return
    with open(out, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == rep.messages_kept


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.integers(1, 40),
    st.lists(st.tuples(st.integers(0, 40), st.sampled_from(["a", "b"])), max_size=6),
)
def test_events_inside_a_block_are_the_messages_of_split_calls(tmp_path, n, events):
    """``write_steps(..., events=...)`` writes what the block split at its events writes
    (steps before, ``event``, steps after), message for message: the one-call path of
    ``RunRecorder.write_block``."""
    events = sorted((min(k, n), kind) for k, kind in events)
    rng = np.random.default_rng(n)
    v = rng.normal(size=(n, 4))
    base, top = rng.normal(size=(6, 3)), rng.normal(size=(n, 6, 3))
    pose = (rng.normal(size=(n, 3)), rng.normal(size=(n, 4)), base, top, rng.random((n, 6)))
    t = np.arange(n) * DT_NS + 5
    ev = [(k, int(t[min(k, n - 1)]) + 1, kind, f"at {k}") for k, kind in events]
    paths = [tmp_path / f"{name}-{len(list(tmp_path.iterdir()))}.mcap" for name in "ab"]
    with McapRecorder(paths[0], metadata={}) as rec:
        ch = rec.add_signal("/s", [("x", 3), ("y", 1)])
        rec.write_steps(t, [(ch, v)], pose, ev)
    with McapRecorder(paths[1], metadata={}) as rec:
        ch = rec.add_signal("/s", [("x", 3), ("y", 1)])
        a = 0
        for k, t_ev, kind, detail in ev:
            if k > a:
                rec.write_steps(
                    t[a:k], [(ch, v[a:k])], tuple(p[a:k] if p is not base else p for p in pose)
                )
            rec.event(t_ev, kind, detail)
            a = max(a, k)
        if n > a:
            rec.write_steps(
                t[a:], [(ch, v[a:])], tuple(p[a:] if p is not base else p for p in pose)
            )
    assert _messages(paths[0]) == _messages(paths[1])


def test_open_chunk_lets_a_huge_block_go_and_keeps_the_bytes_it_handed_out():
    """The chunk buffer is reused, but a block far larger than a chunk is not held for the
    rest of the run; the body handed out stays intact until it has been written."""
    signal_layout = SignalLayout("t.big", [("v", 4)])
    kind = MessageKind(1, signal_layout.wire, signal_layout.columns)
    layout = StepLayout([(kind, 0)])
    chunk = OpenChunk(capacity=4096)
    n = 2000  # 2000 records of 68 bytes: 33 times the capacity
    values = np.arange(4.0 * n).reshape(n, 4)
    chunk.add_steps(layout, np.arange(n, dtype=np.uint64), values)
    body, t0, t1, index = chunk.take()
    assert chunk._buf.size == 4096 and len(body) == n * layout.size
    assert (t0, t1) == (0, n - 1)
    chunk.add_steps(layout, np.array([5], dtype=np.uint64), -values[:1])  # the new buffer
    assert _payloads(bytes(body), index[1][:, 1], layout.size) == [
        signal_layout.encode(values[k]) for k in range(n)
    ]


def _payloads(body: bytes, offsets: np.ndarray, size: int) -> list[bytes]:
    return [body[o + 31 : o + size] for o in offsets.tolist()]


def test_the_writer_thread_changes_no_byte(tmp_path, monkeypatch):
    """A run written through the writer thread (ChunkPipe) is byte for byte the run written
    with each chunk written where it is closed; a chunk's buffer is not reused while the
    thread may still read it (the next chunks are framed meanwhile)."""
    from washout_sim.record import chunk_pipe

    threaded = tmp_path / "threaded.mcap"
    _write_run(threaded, n_steps=900, block=7, flush_interval_s=0.05)

    def write_here(self, prefix, body, calls, buffer):
        self._mcap.write_chunk(bytes(body), *chunk_index(calls), prefix=prefix)
        self._mcap.flush()

    monkeypatch.setattr(chunk_pipe.ChunkPipe, "put", write_here)
    direct = tmp_path / "direct.mcap"
    _write_run(direct, n_steps=900, block=7, flush_interval_s=0.05)
    assert threaded.read_bytes() == direct.read_bytes()
    with open(threaded, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) > 20  # many chunks went through the thread


class _FailingFile(io.BytesIO):
    """A file whose writes fail (ENOSPC) once ``room`` bytes are in."""

    def __init__(self, room: int) -> None:
        super().__init__()
        self.room = room

    def write(self, b) -> int:
        if self.tell() + len(b) > self.room:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(b)


def test_a_failed_write_in_the_thread_reaches_the_loop_and_stops_writing():
    """The OSError of a chunk written in the thread is raised at the next chunk put (or at
    finish), and no chunk after it is written."""
    from washout_sim.record._mcap_file import McapFile
    from washout_sim.record.chunk_pipe import ChunkPipe

    f = _FailingFile(room=4000)
    mcap = McapFile(f, compression="")
    mcap.start(profile="", library="test")
    cid = mcap.register_channel("/x", "json", 0)
    pipe = ChunkPipe(mcap)
    chunk = OpenChunk(capacity=4096)
    with pytest.raises(OSError) as exc:
        for k in range(100):
            chunk.add_message(cid, k, b"x" * 1000)
            buf = chunk.buffer
            body, calls = chunk.take_records(chunk.new_buffer())
            pipe.put(mcap.take_prefix(), body, calls, buf)
    assert exc.value.errno == errno.ENOSPC
    size = f.tell()
    with pytest.raises(OSError):
        pipe.finish()
    assert f.tell() == size <= 4000  # nothing after the failure


def test_close_does_the_summary_while_the_file_syncs_and_renames_it_whatever_it_raises(tmp_path):
    """``close(while_syncing=...)`` runs the work once, before the rename; the recording is
    complete and under its final name even when the work fails, and then its error comes."""
    seen = []
    for name, fails in (("ok.mcap", False), ("late.mcap", True)):
        final = tmp_path / name
        rec = McapRecorder(final, metadata={})
        ch = rec.add_signal("/a", [("v", 1)])
        rec.write_steps(np.arange(10) * DT_NS, [(ch, np.arange(10.0)[:, None])])

        def work(final=final, fails=fails):
            seen.append(final.exists())  # not renamed yet
            if fails:
                raise ValueError("the summary failed")

        if fails:
            with pytest.raises(ValueError, match="summary failed"):
                rec.close(while_syncing=work)
        else:
            assert rec.close(while_syncing=work) == final
        assert read_recording(final).signals["/a"]["v"].tolist() == list(range(10))
        assert not partial_path_for(final).exists()
    assert seen == [False, False]
