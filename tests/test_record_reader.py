"""The reader's two walks of a chunk's records -- compiled (``record._chunk_scan``) and in
Python (``NUMBA_DISABLE_JIT=1``, or where the compiled walk declines a chunk) -- and its
reads of the file a record plus a little at a time: the same recording bit for bit, the
same errors.

Files are framed here record by record (``mcap.records``), so a chunk can hold anything:
schema and channel records between messages, messages of several sizes on one channel,
channels without a schema, damage under a correct CRC.
"""

from __future__ import annotations

import json
import struct
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.data_stream import RecordBuilder
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Metadata, Schema

from washout_sim.record import _chunk_scan, reader
from washout_sim.record._mcap_file import MAGIC, MESSAGE_HEAD
from washout_sim.record.json_signals import signal_schema
from washout_sim.record.proto_signals import SignalLayout
from washout_sim.record.reader import RecordingError, read_recording, read_signal_fields

_OP_MESSAGE = 0x05
_PROTO = SignalLayout("t.Sig", [("v", 3), ("s", 1)])
_JSON = signal_schema("j", [("v", 1)])


def _record(rec) -> bytes:
    b = RecordBuilder()
    rec.write(b)
    return b.end()


def _message(cid: int, t: int, payload: bytes) -> bytes:
    return MESSAGE_HEAD.pack(_OP_MESSAGE, 22 + len(payload), cid, 7, t, t) + payload


def _schemas() -> bytes:
    return _record(
        Schema(id=1, name=_PROTO.full_name, encoding="protobuf", data=_PROTO.schema)
    ) + _record(Schema(id=2, name="j", encoding="jsonschema", data=json.dumps(_JSON).encode()))


def _channel(cid: int) -> bytes:
    """Channel ``cid``: protobuf signals if odd, JSON signals if even, ``/events`` if 0."""
    if cid == 0:
        topic, sid, enc = "/events", 2, "json"
    else:
        topic, sid, enc = f"/c{cid}", 1 if cid % 2 else 2, "protobuf" if cid % 2 else "json"
    return _record(Channel(id=cid, topic=topic, message_encoding=enc, schema_id=sid, metadata={}))


def _payload(cid: int, k: int) -> bytes:
    if cid == 0:
        return json.dumps({"t_s": k / 10, "kind": "e", "detail": "x" * (k % 5)}).encode()
    if cid % 2:
        return _PROTO.encode([k, -k, 0.5 * k, float(cid)])
    return json.dumps({"v": k + cid / 8}).encode()  # sizes vary with k


def _chunk(records: bytes) -> bytes:
    crc = zlib.crc32(records)
    chunk = Chunk(
        compression="",
        data=records,
        message_start_time=0,
        message_end_time=0,
        uncompressed_crc=crc,
        uncompressed_size=len(records),
    )
    return _record(chunk)


def _mcap(chunks: list[bytes], *, top: bytes = b"") -> bytes:
    head = MAGIC + _record(Header(profile="", library="test")) + top
    return (
        head
        + b"".join(chunks)
        + _record(DataEnd(data_section_crc=0))
        + _record(Footer(summary_start=0, summary_offset_start=0, summary_crc=0))
        + MAGIC
    )


def _bits(rec) -> tuple:
    """All of a recording, with arrays as bytes (NaN payloads and -0.0 told apart)."""

    def arr(v):
        return (v.dtype.str, v.shape, v.tobytes())

    return (
        {t: {k: arr(v) for k, v in s.items()} for t, s in rec.signals.items()},
        {t: arr(v) for t, v in rec.log_time_ns.items()},
        rec.events,
        rec.metadata,
        rec.attachments,
    )


def _outcome(read, path):
    try:
        return "ok", _bits(read(path))
    except RecordingError as e:
        return "error", str(e)


def _both_walks(read, path, monkeypatch):
    """What ``read(path)`` gives with the compiled walk and with the Python walk, and how
    many chunks the compiled walk took."""
    taken = []
    scan = _chunk_scan.scan_messages

    def counted(*args):
        ok = scan(*args)
        taken.append(ok)
        return ok

    with monkeypatch.context() as m:
        m.setattr(_chunk_scan, "scan_messages", counted)
        compiled = _outcome(read, path)
    with monkeypatch.context() as m:
        m.setattr(_chunk_scan, "COMPILED", False)
        python = _outcome(read, path)
    return compiled, python, sum(taken)


# a chunk's records: messages (channel, size selector), and channel and schema records
_message_step = st.tuples(st.just("msg"), st.integers(0, 4), st.integers(0, 30))
_steps = st.lists(
    st.one_of(
        _message_step,
        st.tuples(st.just("channel"), st.integers(0, 4), st.just(0)),
        st.tuples(st.just("schemas"), st.just(0), st.just(0)),
    ),
    max_size=40,
)
_clean_steps = st.lists(_message_step, max_size=40)  # what the compiled walk takes
_damage = st.tuples(st.integers(0, 3), st.integers(0, 10**6), st.integers(1, 255))


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    chunks=st.lists(st.one_of(_clean_steps, _steps), min_size=1, max_size=4),
    first_channels=st.lists(st.integers(0, 4), unique=True, min_size=3, max_size=5),
    damage=st.one_of(st.none(), st.none(), st.none(), _damage),
)
def test_compiled_and_python_walks_read_the_same(
    tmp_path, monkeypatch, chunks, first_channels, damage
):
    """Any chunk contents, even damage the CRC does not see (it is computed after): the
    same signals, times, events and errors either way."""
    framed = []
    t = 0
    for i, steps in enumerate(chunks):
        records = [_schemas() + b"".join(_channel(c) for c in first_channels)] if i == 0 else []
        for kind, cid, k in steps:
            if kind == "msg":
                t += 1000
                records.append(_message(cid, t, _payload(cid, k)))
            elif kind == "channel":
                records.append(_channel(cid))
            else:
                records.append(_schemas())
        data = bytearray(b"".join(records))
        if damage is not None and damage[0] == i and data:
            data[damage[1] % len(data)] ^= damage[2]
        framed.append(_chunk(bytes(data)))
    path = tmp_path / "walks.mcap"
    path.write_bytes(_mcap(framed))
    for read in (
        read_recording,
        lambda p: read_signal_fields(p, {"/c1": ("v", "s?"), "/c2": ("v",), "/c3": ("s",)}),
    ):
        compiled, python, _ = _both_walks(read, path, monkeypatch)
        assert compiled == python


def test_the_compiled_walk_takes_a_recorders_chunks(tmp_path, monkeypatch):
    """The usual chunk (schemas and channels, then messages only, events among them) is
    the compiled walk's, and reads as the Python walk reads it."""
    opening = _schemas() + b"".join(_channel(c) for c in range(5))
    chunks = []
    t = 0
    for c in range(3):
        msgs = []
        for k in range(50):
            t += 1000
            msgs += [_message(cid, t, _payload(cid, k)) for cid in (1, 2, 3, 4)]
            if k % 17 == 3:
                msgs.append(_message(0, t, _payload(0, k)))
        chunks.append(_chunk((opening if c == 0 else b"") + b"".join(msgs)))
    path = tmp_path / "rec.mcap"
    path.write_bytes(_mcap(chunks))
    compiled, python, taken = _both_walks(read_recording, path, monkeypatch)
    assert compiled == python and compiled[0] == "ok"
    assert taken == 3
    signals = compiled[1][0]
    assert set(signals) == {"/c1", "/c2", "/c3", "/c4"}
    assert len(compiled[1][2]) == 9  # the events, in file order
    got = read_recording(path)
    np.testing.assert_array_equal(got.signals["/c3"]["v"][:, 0], np.tile(np.arange(50.0), 3))
    np.testing.assert_array_equal(got.log_time_ns["/c1"], 1000 * np.arange(1, 151))


def _scan(data: bytes, start: int, slot_of: dict[int, int], n_slots: int):
    slots = np.full(_chunk_scan.CHANNELS, -1, np.int64)
    for cid, s in slot_of.items():
        slots[cid] = s
    counts, sizes = np.empty(n_slots, np.int64), np.empty(n_slots, np.int64)
    n = max(len(data) - start, 0)
    stamps, ends = np.empty(n // 31, np.uint64), np.empty(n // 31, np.int64)
    payload = np.empty(n, np.uint8)
    arr = np.frombuffer(data, np.uint8)
    ok = _chunk_scan.scan_messages(arr, start, slots, counts, sizes, stamps, payload, ends)
    return ok, counts, sizes, stamps, payload, ends


def test_scan_messages_files_each_wanted_message_by_slot_in_file_order():
    data = b"".join(
        [
            _message(3, 10, b"abc"),
            _message(9, 11, b"dropped"),
            _message(4, 12, b"xy"),
            _message(3, 13, b"def"),
            _message(5, 14, b"q"),  # slot 1 too: its sizes differ
            _message(4, 15, b""),
        ]
    )
    ok, counts, sizes, stamps, payload, ends = _scan(data, 0, {3: 0, 4: 1, 5: 1}, 2)
    assert ok
    assert counts.tolist() == [2, 3] and sizes.tolist() == [3, -1]
    assert stamps[:5].tolist() == [10, 13, 12, 14, 15]
    assert payload[: ends[4]].tobytes() == b"abcdefxyq"
    assert ends[:5].tolist() == [3, 6, 8, 9, 9]
    # nothing wanted: the records are still walked and checked
    assert _scan(data, 0, {}, 0)[0] and not _scan(data[:-1], 0, {}, 0)[0]
    # from an offset: what comes before it is not looked at
    ok, counts, *_ = _scan(b"\x03junk" + data, 5, {3: 0}, 1)
    assert ok and counts.tolist() == [2]


@pytest.mark.parametrize(
    "tail",
    [
        _record(
            Channel(id=3, topic="/c", message_encoding="json", schema_id=2, metadata={})
        ),  # not a message: left to the Python walk
        MESSAGE_HEAD.pack(_OP_MESSAGE, 21, 3, 0, 0, 0)[:30],  # shorter than its fixed fields
        MESSAGE_HEAD.pack(_OP_MESSAGE, 100, 3, 0, 0, 0),  # overruns the chunk
        b"\x05\x00\x00",  # a head cut short
        MESSAGE_HEAD.pack(_OP_MESSAGE, 2**64 - 1, 3, 0, 0, 0),  # a length past any size
    ],
)
def test_scan_messages_declines_what_is_not_message_records_end_to_end(tail):
    ok, *_ = _scan(_message(3, 1, b"abc") + tail, 0, {3: 0}, 1)
    assert not ok


def test_damage_under_a_good_crc_is_the_python_walks_error(tmp_path, monkeypatch):
    """A record that overruns its chunk (the CRC is of the damaged bytes): the compiled
    walk declines, and the error is the one the reader always gave."""
    records = _schemas() + _channel(1) + _message(1, 5, _payload(1, 1))
    bad = records + MESSAGE_HEAD.pack(_OP_MESSAGE, 400, 1, 0, 6, 6) + b"short"
    path = tmp_path / "bad.mcap"
    path.write_bytes(_mcap([_chunk(bad)]))
    compiled, python, taken = _both_walks(read_recording, path, monkeypatch)
    assert compiled == python and taken == 0
    assert compiled[0] == "error" and "record overruns its chunk" in compiled[1]


@pytest.mark.parametrize("lookahead", [9, 40, 1000])
def test_small_reads_read_the_same_and_every_cut_is_an_error(tmp_path, monkeypatch, lookahead):
    """Records across the reads' boundaries (a large attachment, read or skipped over), and
    the file cut anywhere: truncated (or corrupt), never another error."""
    big = bytes(range(256)) * 20
    top = _record(Metadata(name="run", metadata={"a": "1" * 300})) + _record(
        Attachment(create_time=0, log_time=0, name="big.bin", media_type="x", data=big)
    )
    opening = _schemas() + _channel(0) + _channel(1)
    msgs = [_message(c, 10 * k, _payload(c, k)) for k in range(40) for c in (1, 0)]
    blob = _mcap([_chunk(opening + b"".join(msgs[:30])), _chunk(b"".join(msgs[30:]))], top=top)
    path = tmp_path / "f.mcap"
    path.write_bytes(blob)

    def read(attachments: bool):
        return _outcome(
            lambda p: read_signal_fields(p, {"/c1": ("v",)}, attachments=attachments), path
        )

    want = {a: read(a) for a in (False, True)}
    assert want[True][0] == "ok" and want[True][1][4] == {"big.bin": big}
    assert want[False][1][4] == {} and want[False][1][:4] == want[True][1][:4]
    assert len(want[True][1][2]) == 40  # the events
    monkeypatch.setattr(reader, "_LOOKAHEAD", lookahead)
    for a in (False, True):
        assert read(a) == want[a]
    cut = tmp_path / "cut.mcap"
    for n in range(16, len(blob), 97):
        cut.write_bytes(blob[:n])
        with pytest.raises(RecordingError) as e:
            read_recording(cut)
        assert "truncated" in str(e.value) or "corrupt" in str(e.value)
    cut.write_bytes(blob[:-1])  # the footer's magic cut short
    with pytest.raises(RecordingError, match="truncated"):
        read_recording(cut)


def test_a_chunk_shorter_than_its_fields_is_corrupt(tmp_path):
    """A chunk record whose data length runs past the record (``Chunk.read`` would read
    short): a corrupt file, said so."""
    chunk = bytearray(_chunk(_schemas()))
    data_len_at = 9 + 8 + 8 + 8 + 4 + 4  # after opcode, length, times, size, CRC, ""
    struct.pack_into("<Q", chunk, data_len_at, 10**6)
    path = tmp_path / "short.mcap"
    path.write_bytes(_mcap([bytes(chunk)]))
    with pytest.raises(RecordingError, match="corrupt MCAP file .*overruns its record"):
        read_recording(path)
