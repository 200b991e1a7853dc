"""Reader of washout-sim MCAP recordings into numpy arrays.

Signal topics are protobuf (:mod:`washout_sim.record.proto_signals`): a topic whose messages
all match its fixed byte template is decoded with one ``np.frombuffer``; anything else (e.g.
another writer's unpacked or zero-omitting encoding) goes through the protobuf library.
Recordings of earlier versions, whose signal topics are JSON with a JSON Schema, read the
same way as before.

The file is read in order, a record at a time plus a little more (the small records after a
chunk, its message indexes, are walked in memory: :func:`_top_records`). A chunk is
decompressed and checked against its CRC; the schema and channel records that open it are
read in Python, and its message records are walked by one compiled call
(:func:`washout_sim.record._chunk_scan.scan_messages`) that copies out the wanted channels'
messages, collector by collector. A chunk that call declines (a record other than a message
among them, one that overruns the chunk), and every chunk with ``NUMBA_DISABLE_JIT=1``, is
walked in Python (:func:`_walk_chunk`): record by record until its message records repeat
(the same channels and sizes in the same order, as the recorder writes one loop step after
another), the repeats then checked and taken with numpy (:func:`_take_repeats`). Both walks
give the same messages and the same errors (``tests/test_record_reader.py``).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard
from google.protobuf import descriptor_pool, message_factory
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Metadata, Schema
from zlib_ng.zlib_ng import crc32  # zlib's CRC-32 with SIMD (the writer's too)

from washout_sim.infra.config_error import ConfigError, open_input

from . import _chunk_scan
from ._mcap_file import MAGIC
from .proto_signals import SignalLayout, signal_layout_from_schema
from .writer import TOPIC_EVENTS

__all__ = ["Recording", "RecordingError", "read_recording", "read_run", "read_signal_fields"]

_MIN_MCAP_BYTES = 8 + 8  # leading and trailing magic
_RECORD_LIMIT = 2**32  # larger is corruption, not data (as mcap's reader assumes)
_RECORD_HEAD = struct.Struct("<BQ").unpack_from
_MESSAGE_HEAD = struct.Struct("<HIQQ").unpack_from
_OP_MESSAGE = int(Opcode.MESSAGE)
_MESSAGE_FIELDS = 22  # channel id, sequence, log time, publish time: then the data
# Offsets from the start of a message record: opcode (1 byte), record length (8), channel
# id (2), sequence (4), log time (8), publish time (8), data.
_KEY_BYTES = 11  # opcode, length, channel id: what finds the next record and files this one
_LOG_TIME_AT = 15
_DATA_AT = 9 + _MESSAGE_FIELDS
_HEAD_BYTES = _DATA_AT  # the least a message record has: 31 bytes
_INT64_MAX = 2**63 - 1
_MAX_REPEAT = 64  # message records in a repeating group at most (a loop step has ~10)


class RecordingError(ConfigError):
    """A file that cannot be read as a complete recording.

    A :class:`~washout_sim.infra.config_error.ConfigError` (bad input, located at the file), so
    the CLI reports it like any other bad input: one line, exit code 2.

    Attributes
    ----------
    path : pathlib.Path
    reason : str
    key : str or None
        What in the file is wrong (e.g. ``run.platform.min_length_m``), if one thing is.
    """

    def __init__(self, path: str | os.PathLike, reason: str, *, key: str | None = None):
        self.path = Path(path)
        super().__init__(reason, file=str(self.path), key=key)

    def __reduce__(self):
        return (_rebuild_recording_error, (self.path, self.reason, self.key))


def _rebuild_recording_error(path: Path, reason: str, key: str | None) -> RecordingError:
    return RecordingError(path, reason, key=key)


_REQUIRED = object()


@dataclass
class Recording:
    """Contents of one recording.

    Attributes
    ----------
    signals : dict of str to (dict of str to numpy.ndarray)
        Per signal topic, per field: float64 ``(n,)`` for a number field, ``(n, k)`` for an
        array field; NaN where the file has a non-finite value (NaN, +-inf, or JSON ``null``
        in old recordings).
    log_time_ns : dict of str to numpy.ndarray
        Per signal topic, int64 ``(n,)`` message log times (simulation ns).
    events : list of dict
        ``/events`` messages, each ``{"t_s", "kind", "detail"}``, in file order.
    metadata : dict of str to (dict of str to str)
        MCAP metadata records by name (e.g. ``"run"``).
    attachments : dict of str to bytes
        Attachments by name.
    path : pathlib.Path or None
        The file read (errors about its content name it).
    """

    signals: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    log_time_ns: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[dict] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    path: Path | None = None

    def _run_value(self, key: str, default):
        """The JSON-decoded ``run`` metadata value ``key`` (``default`` when absent)."""
        raw = self.metadata.get("run", {}).get(key)
        if raw is None:
            if default is _REQUIRED:
                raise RecordingError(
                    self.path or "", "missing from the run metadata", key=f"run.{key}"
                )
            return default
        try:
            return json.loads(raw)
        except ValueError:
            raise RecordingError(
                self.path or "", f"not JSON ({raw[:40]!r})", key=f"run.{key}"
            ) from None

    def run_number(self, key: str, default=_REQUIRED) -> float:
        """A finite number of the ``run`` metadata record.

        Raises
        ------
        RecordingError
            If it is missing (and no default is given), not JSON, not a number or not finite.
        """
        v = self._run_value(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
            raise RecordingError(
                self.path or "", f"must be a finite number, not {v!r:.40}", key=f"run.{key}"
            )
        return float(v)

    def run_string(self, key: str, default: str) -> str:
        """A string of the ``run`` metadata record (``default`` if absent or not a string)."""
        try:
            v = self._run_value(key, default)
        except RecordingError:
            return default
        return v if isinstance(v, str) else default

    def run_array(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        """A finite float array of ``shape`` from the ``run`` metadata record.

        Raises
        ------
        RecordingError
            If it is missing, not JSON, or not finite numbers of that shape.
        """
        v = self._run_value(key, _REQUIRED)
        try:
            arr = np.array(v, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != shape or not np.isfinite(arr).all():
            raise RecordingError(
                self.path or "",
                f"must be {shape} finite numbers, not {v!r:.40}",
                key=f"run.{key}",
            )
        return arr


class _Truncated(Exception):
    """The file ends before its footer."""


def _field_layout(schema: Schema) -> list[tuple[str, int]] | None:
    """Field names and sizes from an embedded signal JSON Schema (None if not a signal)."""
    try:
        doc = json.loads(schema.data)
        out = []
        for name, prop in doc["properties"].items():
            if prop.get("type") == "array":
                out.append((name, int(prop["maxItems"])))
            else:
                out.append((name, 1))
        return out
    except (ValueError, KeyError, TypeError, AttributeError):
        return None


def _proto_message_class(schema: Schema):
    pool = descriptor_pool.DescriptorPool()
    for fd in FileDescriptorSet.FromString(schema.data).file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


class _Messages:
    """One channel's messages gathered by a scan, in file order.

    Single messages arrive as bytes (:meth:`add`), runs of equal-size messages as byte rows
    (:meth:`add_rows`); :meth:`payload` gives them back as rows when they all have one
    size, the common case, and as a list of bytes otherwise.
    """

    __slots__ = ("_parts", "_t", "_d", "count")

    def __init__(self) -> None:
        self._parts: list[tuple] = []  # (times, data): lists of int and bytes, or arrays
        self._t: list[int] = []
        self._d: list[bytes] = []
        self.count = 0

    def add(self, log_time: int, data: bytes) -> None:
        """One message."""
        self._t.append(log_time)
        self._d.append(data)
        self.count += 1

    def add_rows(self, log_times: np.ndarray, rows: np.ndarray) -> None:
        """Messages of one size: ``log_times`` uint64 (n,), ``rows`` uint8 (n, size), copies."""
        self._close_singles()
        self._parts.append((log_times, rows))
        self.count += len(log_times)

    def _close_singles(self) -> None:
        if self._t:
            self._parts.append((self._t, self._d))
            self._t, self._d = [], []

    def times(self) -> np.ndarray:
        """The log times, int64 (n,).

        Raises
        ------
        OverflowError
            For a time beyond int64, as ``numpy.asarray(times, dtype=numpy.int64)``.
        """
        self._close_singles()
        # a list's conversion raises for a time beyond int64; the arrays' check does the same
        parts = [
            np.asarray(t, dtype=np.int64) if isinstance(t, list) else t for t, _ in self._parts
        ]
        if not parts:
            return np.empty(0, np.int64)
        if len(parts) == 1:
            t = parts[0]
        else:  # exact: every time is >= 0 (unsigned in the file)
            t = np.concatenate(parts, dtype=np.uint64, casting="unsafe")
        if t.dtype == np.uint64 and t.size and t.max() > _INT64_MAX:
            np.asarray([int(t.max())], dtype=np.int64)  # raises the same OverflowError
        return t.astype(np.int64)

    def payload(self) -> np.ndarray | list[bytes]:
        """The messages' bytes: rows, uint8 (n, size), if all have one size, else a list."""
        self._close_singles()
        sizes = set()
        for _, d in self._parts:
            sizes.update(map(len, d) if isinstance(d, list) else (d.shape[1],))
        if len(sizes) != 1:
            return [bytes(m) for _, d in self._parts for m in d]
        (size,) = sizes
        rows = [
            np.frombuffer(b"".join(d), np.uint8).reshape(len(d), size) if isinstance(d, list) else d
            for _, d in self._parts
        ]
        return rows[0] if len(rows) == 1 else np.concatenate(rows)

    def clear(self) -> None:
        """Forget every message."""
        self._parts, self._t, self._d = [], [], []
        self.count = 0


def _message_list(payload: np.ndarray | list[bytes]) -> list[bytes]:
    return payload if isinstance(payload, list) else [bytes(m) for m in payload]


class _Template:
    """:meth:`SignalLayout.decode <washout_sim.record.proto_signals.SignalLayout.decode>` for
    rows of messages, with the template's dtype and constant bytes made once."""

    def __init__(self, layout: SignalLayout) -> None:
        self.layout = layout
        wire = layout.wire
        self.dtype = wire.dtype()
        self.const = np.ones(len(wire), dtype=bool)
        for off, fmt in wire.slots.values():
            self.const[off : off + np.dtype(fmt).itemsize] = False
        self.template = np.frombuffer(bytes(wire.data), np.uint8)[self.const]
        self.slots = [f"f{i}" for i in range(len(layout.fields))]

    def decode(
        self, payload: np.ndarray | list[bytes], keep: tuple[str, ...] | None = None
    ) -> dict[str, np.ndarray] | None:
        """Columns of messages that all match the template exactly (only ``keep``'s, if
        given), else None: float64 ``(n,)`` or ``(n, k)``, copies."""
        size = len(self.const)
        if isinstance(payload, list):  # a join of the right length (as SignalLayout.decode)
            if size * len(payload) != sum(map(len, payload)):
                return None
            payload = np.frombuffer(b"".join(payload), np.uint8).reshape(len(payload), size)
        n = len(payload)
        if payload.shape[1] != size:
            return None
        if n and not (payload[:, self.const] == self.template).all():
            return None
        rec = np.ascontiguousarray(payload).reshape(-1).view(self.dtype)
        out = {}
        for (name, size_k), slot in zip(self.layout.fields, self.slots, strict=True):
            if keep is None or name in keep:
                col = np.array(rec[slot], dtype=np.float64)
                out[name] = col.reshape(n, size_k) if size_k > 1 else col.reshape(n)
        return out


def _template(schema: Schema, first, names, repeated) -> _Template | None:
    """The fixed template of a signal topic whose first message is ``first`` (None if the
    message has an empty array, or a name this writer would not emit)."""
    sizes = [len(getattr(first, k)) if r else 1 for k, r in zip(names, repeated, strict=True)]
    if not all(sizes):
        return None
    try:
        return _Template(SignalLayout(schema.name, list(zip(names, sizes, strict=True))))
    except ValueError:  # a name this writer would not emit: decode generically
        return None


def _proto_columns(
    payload: np.ndarray | list[bytes],
    schema: Schema,
    names: tuple[str, ...],
    repeated: tuple[bool, ...],
) -> dict[str, np.ndarray]:
    """Columns of a protobuf signal topic: the fixed template if it fits, else protobuf."""
    cls = _proto_message_class(schema)
    n = len(payload)
    if n == 0:
        return {k: np.empty((0, 0) if r else 0) for k, r in zip(names, repeated, strict=True)}
    first = cls.FromString(bytes(payload[0]))
    sizes = [len(getattr(first, k)) if r else 1 for k, r in zip(names, repeated, strict=True)]
    template = _template(schema, first, names, repeated)
    if template is not None:
        out = template.decode(payload)
        if out is not None:
            return out
    # generic decode: every message through the protobuf library
    spec = list(zip(names, repeated, sizes, strict=True))
    cols = {k: np.empty((n, size) if r else n) for k, r, size in spec}
    for i, data in enumerate(_message_list(payload)):
        m = cls.FromString(data)
        for k, r, size in spec:
            v = getattr(m, k)
            if r and len(v) != size:
                raise ValueError(f"field {k!r} does not have a fixed size ({size})")
            cols[k][i] = v
    return cols


def _columns(datas: list[bytes], layout: list[tuple[str, int]]) -> dict[str, np.ndarray]:
    # One json.loads over the whole topic: the C parser does the work.
    msgs = json.loads(b"[" + b",".join(datas) + b"]")
    out = {}
    for name, size in layout:
        # dtype=float maps None (JSON null) to NaN.
        arr = np.array([m[name] for m in msgs], dtype=float)
        if arr.ndim != (1 if size == 1 else 2) or (size > 1 and arr.shape[1] != size):
            raise ValueError(f"field {name!r} does not have the declared size {size}")
        if arr.size == 0 and size > 1:
            arr = arr.reshape(0, size)
        out[name] = arr
    return out


_CHUNK_FIELDS = struct.Struct("<QQQII")  # start, end, uncompressed size, CRC, name length
_U64 = struct.Struct("<Q").unpack_from


def _chunk_fields(body) -> tuple[str, memoryview, int, int]:
    """``(compression, compressed data, uncompressed size, CRC)`` of a chunk record's body
    (what ``mcap.records.Chunk.read`` gives, without copying the data)."""
    body = memoryview(body)
    if len(body) < _CHUNK_FIELDS.size:
        raise ValueError("chunk record too short")
    _, _, usize, crc, name_len = _CHUNK_FIELDS.unpack_from(body, 0)
    at = _CHUNK_FIELDS.size
    if name_len + 8 > len(body) - at:
        raise ValueError("chunk record too short")
    compression = str(body[at : at + name_len], "utf-8")
    at += name_len
    (data_len,) = _U64(body, at)
    at += 8
    if data_len > len(body) - at:
        raise ValueError("chunk data overruns its record")
    return compression, body[at : at + data_len], usize, crc


class _ChunkReader:
    """Reads the chunks of one file: decompression, CRC check, then their records.

    Every message goes to ``messages_of(channel_id)`` (a :class:`_Messages`, or None to
    drop it), each collector's in file order; what ``messages_of`` gives a channel may
    change only when a channel is added (``channels`` grows).
    """

    def __init__(self, schemas: dict, channels: dict, add_channel, messages_of) -> None:
        self.schemas, self.channels = schemas, channels
        self.add_channel, self.messages_of = add_channel, messages_of
        self.dctx = zstandard.ZstdDecompressor()
        self._known = -1  # channels the slot map was made for
        self._slot_of = np.full(_chunk_scan.CHANNELS, -1, np.int64)
        self._slots: list[_Messages] = []  # the collector of each slot
        # scan_messages' outputs, reused from chunk to chunk
        self._counts = np.empty(_chunk_scan.CHANNELS, np.int64)
        self._sizes = np.empty(_chunk_scan.CHANNELS, np.int64)
        self._payload = np.empty(0, np.uint8)
        self._stamps = np.empty(0, np.uint64)
        self._ends = np.empty(0, np.int64)

    def decompress(self, body) -> bytes:
        """The records of the chunk record ``body``, checked against its CRC."""
        compression, data, usize, crc = _chunk_fields(body)
        if compression == "zstd":
            out = self.dctx.decompress(data, max_output_size=usize)
        elif compression == "lz4":
            import lz4.frame

            out = lz4.frame.decompress(data)
        elif compression == "":
            out = bytes(data)
        else:
            raise ValueError(f"unsupported chunk compression {compression!r}")
        if crc and crc32(out) != crc:
            raise ValueError("chunk CRC mismatch")
        return out

    def read(self, body) -> None:
        """Schemas, channels and messages of the chunk record ``body``.

        The schema and channel records that open a chunk are read in Python; from its
        first message record on, :func:`~washout_sim.record._chunk_scan.scan_messages`
        walks the records compiled and copies the wanted messages out. A chunk it does
        not take (a record that is not a message, one that overruns the chunk) is walked
        in Python from there (:func:`_walk_chunk`), which reads it as it always did.
        """
        data = self.decompress(body)
        start = _walk_head(data, self.schemas, self.add_channel)
        if start == len(data):
            return
        if _chunk_scan.COMPILED:
            slot_of, slots = self._slot_map()
            n = len(data) - start
            if len(self._payload) < n:  # outputs for the largest chunk so far
                self._payload = np.empty(n, np.uint8)
                self._stamps = np.empty(n // _HEAD_BYTES, np.uint64)
                self._ends = np.empty(n // _HEAD_BYTES, np.int64)
            counts, sizes = self._counts[: len(slots)], self._sizes[: len(slots)]
            if _chunk_scan.scan_messages(
                np.frombuffer(data, np.uint8),
                start,
                slot_of,
                counts,
                sizes,
                self._stamps,
                self._payload,
                self._ends,
            ):
                _hand_out(
                    slots, counts.tolist(), sizes.tolist(), self._stamps, self._payload, self._ends
                )
                return
        _walk_chunk(data, start, self.schemas, self.add_channel, self.messages_of)

    def _slot_map(self) -> tuple[np.ndarray, list[_Messages]]:
        """The slot of each channel id (-1: dropped) and the collector of each slot."""
        if self._known != len(self.channels):
            self._slot_of.fill(-1)
            index: dict[int, int] = {}  # id of a collector -> its slot
            self._slots = []
            for cid in self.channels:
                msgs = self.messages_of(cid)
                if msgs is None:
                    continue
                if id(msgs) not in index:
                    index[id(msgs)] = len(self._slots)
                    self._slots.append(msgs)
                self._slot_of[cid] = index[id(msgs)]
            self._known = len(self.channels)
        return self._slot_of, self._slots


def _hand_out(slots, counts, sizes, stamps, payload, ends) -> None:
    """Give each collector its messages of a chunk, copies of what ``scan_messages``
    copied out."""
    first = at = 0
    for msgs, m, size in zip(slots, counts, sizes, strict=True):
        if not m:
            continue
        if size >= 0:  # one size: rows
            rows = payload[at : at + m * size].reshape(m, size).copy()
            msgs.add_rows(stamps[first : first + m].copy(), rows)
            at += m * size
        else:  # several sizes (events): one by one
            times = stamps[first : first + m].tolist()
            for t, end in zip(times, ends[first : first + m].tolist(), strict=True):
                msgs.add(t, payload[at:end].tobytes())
                at = end
        first += m


def _walk_head(data: bytes, schemas, add_channel) -> int:
    """Read the records that open a chunk up to its first message record (the schemas
    and channels of the first chunk); returns that record's offset (``len(data)`` if
    none). Errors as :func:`_walk_chunk`'s."""
    end_all = len(data)
    pos = 0
    while pos < end_all and data[pos] != _OP_MESSAGE:
        op, length = _RECORD_HEAD(data, pos)
        end = pos + 9 + length
        if end > end_all:
            raise ValueError("record overruns its chunk")
        if op == Opcode.SCHEMA:
            sch = Schema.read(ReadDataStream(io.BytesIO(data[pos + 9 : end])))
            schemas.setdefault(sch.id, sch)
        elif op == Opcode.CHANNEL:
            add_channel(Channel.read(ReadDataStream(io.BytesIO(data[pos + 9 : end]))))
        pos = end
    return pos


def _walk_chunk(data: bytes, pos: int, schemas, add_channel, messages_of) -> None:
    """Schemas, channels and messages of a decompressed chunk from ``pos`` on, walked in
    Python: a lean loop (mcap parses ~10x slower).

    Records are walked one by one until a message record repeats the channel and length
    of one of the last few message records: the records from that one on are then a group
    that may repeat, and :func:`_take_repeats` takes all its exact repeats at once (of the
    group from the latest such record, else from the one before: a channel may come twice
    in a loop step).
    """
    end_all = len(data)
    # (channel, length) -> offsets of its last two records, since the last other record
    seen: dict[tuple[int, int], tuple[int, ...]] = {}
    walked = 0  # message records in ``seen``
    while pos < end_all:
        op, length = _RECORD_HEAD(data, pos)
        start = pos
        pos += 9
        end = pos + length
        if end > end_all:
            raise ValueError("record overruns its chunk")
        if op == _OP_MESSAGE:
            cid, _, log_time, _ = _MESSAGE_HEAD(data, pos)
            if length >= _MESSAGE_FIELDS:
                key = (cid, length)
                earlier = seen.get(key, ())
                taken = 0
                for first in reversed(earlier):
                    taken = _take_repeats(data, first, start, messages_of)
                    if taken:
                        break
                if taken:
                    seen.clear()
                    walked = 0
                    pos = start + taken
                    continue
                seen[key] = (*earlier[-1:], start)
                walked += 1
                if walked > 4 * _MAX_REPEAT:  # no repeats here: forget, look afresh
                    seen.clear()
                    walked = 0
            msgs = messages_of(cid)
            if msgs is not None:
                msgs.add(log_time, data[pos + _MESSAGE_FIELDS : end])
        else:
            seen.clear()
            walked = 0
            if op == Opcode.SCHEMA:
                sch = Schema.read(ReadDataStream(io.BytesIO(data[pos:end])))
                schemas.setdefault(sch.id, sch)
            elif op == Opcode.CHANNEL:
                add_channel(Channel.read(ReadDataStream(io.BytesIO(data[pos:end]))))
        pos = end


def _take_repeats(data: bytes, first: int, start: int, messages_of) -> int:
    """Take the exact repeats, from ``start`` on, of the message records in
    ``data[first:start]``; returns the bytes taken (0 if none).

    A repeat is the same records with the same channels and lengths, laid out the same:
    the bytes of their heads that a record walk reads to find the next record (opcode and
    length) and to file it (channel id) equal the group's, so walking the records one by
    one would have found the same records there. The messages of the repeats go to
    ``messages_of`` a collector at a time, each collector's in file order.
    """
    stride = start - first
    n_max = (len(data) - start) // stride  # whole groups before the chunk ends
    head = data[first : first + _KEY_BYTES]  # of the group's first record
    if n_max == 0 or (n_max > 1 and data[start + stride : start + stride + _KEY_BYTES] != head):
        return 0  # one repeat at most: left to the walk
    group = []  # (offset in the group, record length, channel)
    pos = first
    while pos < start:
        op, length = _RECORD_HEAD(data, pos)
        if op != _OP_MESSAGE or length < _MESSAGE_FIELDS or len(group) == _MAX_REPEAT:
            return 0
        group.append((pos - first, length, _MESSAGE_HEAD(data, pos + 9)[0]))
        pos += 9 + length
    # the repeats, one row each (a view), and the head bytes each must share with the group
    rows = np.ndarray((n_max, stride), np.uint8, data, start, (stride, 1))
    fixed = np.zeros(stride, dtype=bool)
    for off, _, _ in group:
        fixed[off : off + _KEY_BYTES] = True
    same = np.frombuffer(data, np.uint8, stride, first)[fixed]
    n, block = 0, 64  # repeats checked; the next check covers up to ``block`` more
    while n < n_max:
        k = min(n_max - n, block)
        ok = (rows[n : n + k, fixed] == same).all(axis=1)
        if not ok.all():
            n += int(ok.argmin())  # the first that is not a repeat
            break
        n += k
        block *= 4
    if n == 0:
        return 0
    rows = rows[:n]
    # the messages, per collector (channels may share one), in file order within it
    slots: dict[int, tuple[_Messages, list[tuple[int, int]]]] = {}
    for off, length, cid in group:
        msgs = messages_of(cid)
        if msgs is not None:
            slots.setdefault(id(msgs), (msgs, []))[1].append((off, length))
    for msgs, where in slots.values():
        # copies, not views: a view would keep the whole chunk alive
        stamps = [rows[:, off + _LOG_TIME_AT : off + _LOG_TIME_AT + 8] for off, _ in where]
        stamps = stamps[0].copy() if len(stamps) == 1 else np.stack(stamps, axis=1)
        times = stamps.reshape(-1).view("<u8").astype(np.uint64, copy=False)  # little-endian
        sizes = {length for _, length in where}
        if len(sizes) != 1:  # one channel, several sizes: message by message
            ends = [(off + _DATA_AT, off + 9 + length) for off, length in where] * n
            for j, (a, b) in enumerate(ends):
                row = rows[j // len(where)]
                msgs.add(int(times[j]), row[a:b].tobytes())
            continue
        size = sizes.pop() - _MESSAGE_FIELDS
        if len(where) == 1:
            off = where[0][0] + _DATA_AT
            msgs.add_rows(times, rows[:, off : off + size].copy())
        else:
            parts = [rows[:, off + _DATA_AT : off + _DATA_AT + size] for off, _ in where]
            msgs.add_rows(times, np.stack(parts, axis=1).reshape(-1, size))
    return n * stride


def _open_mcap(path: Path):
    """``(file, size)`` of an input MCAP file, checked for its least possible size."""
    f = open_input(path)  # not found, a directory, unreadable: a ConfigError at the file
    size = os.fstat(f.fileno()).st_size
    if size < _MIN_MCAP_BYTES:
        f.close()
        raise RecordingError(path, f"not an MCAP file ({size} bytes, too short)")
    return f, size


_LOOKAHEAD = 32 * 1024  # bytes read past a record: the heads of the small ones after it


def _top_records(f, size: int, path: Path, skip: frozenset = frozenset()):
    """The top-level records ``(opcode, body)`` of an open MCAP file, up to its footer.

    Records whose opcode is in ``skip`` are passed over unread. No length is trusted
    beyond the file's end (never allocate for it); a missing footer is :class:`_Truncated`.

    The file is read in order, a record at a time plus :data:`_LOOKAHEAD` bytes, so the
    small records after a chunk (its message indexes, a thousand in a minute's
    recording) are walked in memory rather than with a read (and a seek) each. Blocks
    are kept small: a large new buffer costs more in page faults than its read.
    """
    buf = f.read(_LOOKAHEAD)
    if buf[: len(MAGIC)] != MAGIC:
        raise RecordingError(path, "not an MCAP file (bad magic bytes)")
    base = 0  # the file offset of buf[0]; the file is positioned at base + len(buf)
    pos = len(MAGIC)  # the file offset of the next record
    while True:
        i = pos - base
        if i + 9 > len(buf):  # the head is not (all) held: read on from it
            if i > len(buf):
                f.seek(pos)
                buf = f.read(_LOOKAHEAD)
            else:
                buf = buf[i:] + f.read(_LOOKAHEAD)
            base, i = pos, 0
            if len(buf) < 9:
                raise _Truncated
        op, length = _RECORD_HEAD(buf, i)
        if length > _RECORD_LIMIT:
            raise ValueError(f"record of {length} bytes")
        if length > size - (pos + 9):
            raise _Truncated
        pos += 9 + length
        if op in skip:
            continue
        i += 9
        if i + length <= len(buf):
            body = buf[i : i + length]
        else:  # the record from its body's start, and on a little past it, in one read
            f.seek(base + i)
            buf = f.read(length + _LOOKAHEAD)
            if len(buf) < length:
                raise _Truncated
            body = memoryview(buf)[:length]  # not a copy: a chunk is most of the file
            base = pos - length
        if op == Opcode.FOOTER:
            i = pos - base
            magic = buf[i : i + len(MAGIC)]
            if len(magic) < len(MAGIC) and i <= len(buf):
                magic += f.read(len(MAGIC) - len(magic))
            if magic != MAGIC:
                raise _Truncated
            return
        yield op, body


def _parse(cls, body):
    return cls.read(ReadDataStream(io.BytesIO(body)))


def _scan(
    path: Path,
    schemas: dict,
    channels: dict,
    add_channel,
    messages_of,
    rec: Recording,
    *,
    attachments: bool = False,
) -> None:
    """Read an MCAP file of ours from start to footer, in one pass.

    Schemas go into ``schemas``, channels to ``add_channel`` (which keeps them in
    ``channels``), every message to ``messages_of(channel_id)`` (a :class:`_Messages`, or
    None to drop it; what it gives a channel may change only when a channel is added),
    metadata (and with ``attachments`` the attachments) into ``rec``. Indexes and
    statistics are not needed; what is not wanted is not read.
    """
    f, size = _open_mcap(path)
    skip = _INDEX_OPS if attachments else _INDEX_OPS | {Opcode.ATTACHMENT}
    chunks = _ChunkReader(schemas, channels, add_channel, messages_of)
    with f:
        for op, body in _top_records(f, size, path, skip=skip):
            if op == Opcode.CHUNK:
                chunks.read(body)
            elif op == Opcode.MESSAGE:
                cid, _, log_time, _ = _MESSAGE_HEAD(body, 0)
                if cid not in channels:
                    raise ValueError(f"message on undefined channel {cid}")
                msgs = messages_of(cid)
                if msgs is not None:
                    msgs.add(log_time, bytes(body[_MESSAGE_FIELDS:]))
            elif op == Opcode.CHANNEL:
                add_channel(_parse(Channel, body))
            elif op == Opcode.SCHEMA:
                sch = _parse(Schema, body)
                schemas.setdefault(sch.id, sch)
            elif op == Opcode.METADATA:
                m = _parse(Metadata, body)
                rec.metadata[m.name] = dict(m.metadata)
            elif op == Opcode.ATTACHMENT:
                a = _parse(Attachment, body)
                rec.attachments[a.name] = bytes(a.data)


#: Records no reader here needs: indexes, statistics, summary offsets, data end.
_INDEX_OPS = frozenset(
    op
    for op in Opcode
    if op
    not in (
        Opcode.CHUNK,
        Opcode.MESSAGE,
        Opcode.CHANNEL,
        Opcode.SCHEMA,
        Opcode.METADATA,
        Opcode.ATTACHMENT,
        Opcode.FOOTER,
    )
)


@contextlib.contextmanager
def _reading(path: Path):
    """What goes wrong while a recording is read, as one :class:`RecordingError`."""
    try:
        yield
    except ConfigError:  # a RecordingError, or the file could not be opened
        raise
    except _Undecodable as e:
        topic, cause = e.args
        raise RecordingError(path, f"topic {topic}: undecodable messages ({cause})") from e
    except OSError as e:  # e.g. an I/O error of the disk: the file cannot be read
        raise RecordingError(path, f"cannot read: {e.strerror or e}") from None
    except _Truncated as e:
        raise RecordingError(
            path, "truncated MCAP file (no footer): an unfinished or killed run? try recover()"
        ) from e
    except Exception as e:  # zstd, CRC, struct, unicode, protobuf errors: a corrupt file
        raise RecordingError(path, f"corrupt MCAP file ({type(e).__name__}: {e})") from e


def read_recording(path: str | os.PathLike) -> Recording:
    """Read a recording written by :class:`washout_sim.record.McapRecorder`.

    Signal topics are the protobuf channels whose message type has only ``double`` and
    ``repeated double`` fields (numbered 1..n), and, in old recordings, the JSON channels with
    a JSON Schema except ``/events``; other channels (the Foxglove topics) are skipped.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        If the file is not an MCAP file, is truncated (no footer: an unfinished or killed run,
        see :func:`washout_sim.record.recover`), or has corrupt or undecodable content.
    """
    path = Path(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: dict[int, _Messages] = {}
    kinds: dict[int, tuple | None] = {}  # None: JSON; else protobuf (names, repeated flags)
    rec = Recording(path=path)

    def add_channel(c: Channel) -> None:
        if c.id not in channels:
            channels[c.id] = c
            schema = schemas.get(c.schema_id)
            if schema is None:
                return
            if c.message_encoding == "json" and schema.encoding == "jsonschema":
                kinds[c.id] = None  # JSON (events, or signals of an old recording)
            elif c.message_encoding == "protobuf" and schema.encoding == "protobuf":
                proto = signal_layout_from_schema(schema.name, schema.data)
                if proto is None:
                    return  # Foxglove topics and other protobuf messages
                kinds[c.id] = proto
            else:
                return
            messages[c.id] = _Messages()

    with _reading(path):
        _scan(path, schemas, channels, add_channel, messages.get, rec, attachments=True)

    for cid, ch in channels.items():
        if cid not in messages:
            continue
        schema = schemas[ch.schema_id]
        msgs = messages[cid]
        try:
            proto = kinds[cid]
            if proto is not None:
                cols = _proto_columns(msgs.payload(), schema, *proto)
                for v in cols.values():
                    bad = ~np.isfinite(v)
                    if bad.any():
                        v[bad] = np.nan
            elif ch.topic == TOPIC_EVENTS:
                datas = _message_list(msgs.payload())
                rec.events.extend(json.loads(b"[" + b",".join(datas) + b"]"))
                continue
            else:
                layout = _field_layout(schema)
                if layout is None:
                    continue
                cols = _columns(_message_list(msgs.payload()), layout)
            t = msgs.times()
        except Exception as e:  # protobuf's DecodeError, JSON, shapes: undecodable content
            raise RecordingError(path, f"topic {ch.topic}: undecodable messages ({e})") from e
        if t.size > 1 and np.any(np.diff(t) < 0):
            order = np.argsort(t, kind="stable")
            t = t[order]
            cols = {k: v[order] for k, v in cols.items()}
        rec.signals[ch.topic] = cols
        rec.log_time_ns[ch.topic] = t
    return rec


# -- field-selective, chunk-by-chunk reading (bounded memory) ---------------------------------

_FLUSH_MESSAGES = 4096  # messages buffered per channel before they are decoded


class _Undecodable(Exception):
    """A signal topic's messages do not decode (``args``: topic, cause)."""


class _ColumnSink(_Messages):
    """Decodes one signal channel's messages batch by batch, keeping only wanted fields."""

    def __init__(self, topic: str, schema: Schema, kind: tuple | None, keep: tuple[str, ...]):
        super().__init__()
        self.topic = topic
        self.schema = schema
        self.kind = kind
        # "name?": kept if the topic has it (a field some cueing algorithms do not record)
        self.keep = tuple(k.removesuffix("?") for k in keep)
        self.optional = frozenset(k.removesuffix("?") for k in keep if k.endswith("?"))
        self.template: _Template | None = None
        self.cls = _proto_message_class(schema) if kind is not None else None
        self.json_layout = None if kind is not None else _field_layout(schema)
        self.parts: list[dict[str, np.ndarray]] = []
        self.time_parts: list[np.ndarray] = []

    def add(self, log_time: int, data: bytes) -> None:
        super().add(log_time, data)
        if self.count >= _FLUSH_MESSAGES:
            self.flush()

    def add_rows(self, log_times: np.ndarray, rows: np.ndarray) -> None:
        super().add_rows(log_times, rows)
        if self.count >= _FLUSH_MESSAGES:
            self.flush()

    def _decode(self, payload: np.ndarray | list[bytes]) -> dict[str, np.ndarray]:
        if self.kind is None:
            if self.json_layout is None:
                raise ValueError("no field layout in the JSON schema")
            return _columns(_message_list(payload), self.json_layout)
        names, repeated = self.kind
        if self.template is None:
            first = self.cls.FromString(bytes(payload[0]))
            self.template = _template(self.schema, first, names, repeated)
        if self.template is not None:
            out = self.template.decode(payload, self.keep)
            if out is not None:
                return out
        return _proto_columns(payload, self.schema, names, repeated)

    def flush(self) -> None:
        if not self.count:
            return
        try:
            cols = self._decode(self.payload())
        except Exception as e:  # protobuf's DecodeError, JSON, shapes
            raise _Undecodable(self.topic, e) from e
        if self.optional:  # the first batch says which optional fields the topic has
            self.keep = tuple(k for k in self.keep if k in cols or k not in self.optional)
            self.optional = frozenset()
        missing = [k for k in self.keep if k not in cols]
        if missing:
            raise _Undecodable(self.topic, f"no field {', '.join(missing)}")
        part = {}
        for k in self.keep:
            # every decoder gives fresh compact arrays (never views of the batch's bytes)
            v = np.ascontiguousarray(cols[k], dtype=np.float64)
            bad = ~np.isfinite(v)
            if bad.any():
                v[bad] = np.nan
            part[k] = v
        self.parts.append(part)
        self.time_parts.append(self.times())
        self.clear()

    def result(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        self.flush()
        if not self.parts:
            return {k: np.empty(0) for k in self.keep}, np.empty(0, np.int64)
        cols = {}
        for k in self.keep:  # field by field, each batch freed once joined: peak = + 1 field
            cols[k] = np.concatenate([p.pop(k) for p in self.parts])
        self.parts = []
        t = np.concatenate(self.time_parts)
        self.time_parts = []
        return cols, t


def read_signal_fields(
    path: str | os.PathLike, fields: dict[str, tuple[str, ...]], *, attachments: bool = False
) -> Recording:
    """Read only some fields of some signal topics, plus events and metadata, in batches.

    What :func:`read_recording` gives for those fields, in memory proportional to them:
    messages are decoded a few thousand at a time (``_FLUSH_MESSAGES`` per topic) into
    compact float arrays, other topics and fields are skipped. For metrics over long runs,
    and for a replay's input (one topic of eight: the others are not decoded).

    Parameters
    ----------
    path : path-like
    fields : dict of str to tuple of str
        Topic -> field names wanted. A topic absent from the file is absent from the result;
        a name ending in ``?`` is read if the topic has it (else absent from the result).
    attachments : bool, optional
        Whether to keep the attachments (default: not).

    Returns
    -------
    Recording
        ``signals`` and ``log_time_ns`` for the wanted topics present, ``events``,
        ``metadata``; ``attachments`` if asked for.

    Raises
    ------
    RecordingError
        As :func:`read_recording`; also when a wanted field is missing from its topic.
    """
    path = Path(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    sinks: dict[int, _ColumnSink] = {}
    events = _Messages()  # of every /events channel, in file order
    collectors: dict[int, _Messages] = {}
    rec = Recording(path=path)

    def add_channel(c: Channel) -> None:
        if c.id in channels:
            return
        channels[c.id] = c
        schema = schemas.get(c.schema_id)
        if schema is None:
            return
        if c.topic == TOPIC_EVENTS and c.message_encoding == "json":
            collectors[c.id] = events
            return
        if c.topic not in fields:
            return
        if c.message_encoding == "json" and schema.encoding == "jsonschema":
            kind = None
        elif c.message_encoding == "protobuf" and schema.encoding == "protobuf":
            kind = signal_layout_from_schema(schema.name, schema.data)
            if kind is None:
                return
        else:
            return
        sinks[c.id] = collectors[c.id] = _ColumnSink(c.topic, schema, kind, tuple(fields[c.topic]))

    with _reading(path):
        _scan(path, schemas, channels, add_channel, collectors.get, rec, attachments=attachments)
        for cid, sink in sinks.items():
            topic = channels[cid].topic
            cols, t = sink.result()
            if t.size > 1 and np.any(np.diff(t) < 0):
                order = np.argsort(t, kind="stable")
                t = t[order]
                cols = {k: v[order] for k, v in cols.items()}
            rec.signals[topic] = cols
            rec.log_time_ns[topic] = t
        rec.events = json.loads(b"[" + b",".join(_message_list(events.payload())) + b"]")
    return rec


def read_run(
    path: str | os.PathLike,
    topics: tuple[str, ...],
    *,
    need_run: bool = True,
    fields: dict[str, tuple[str, ...]] | None = None,
) -> Recording:
    """Read a recording of a washout-sim run that has ``topics``, checked for use.

    Parameters
    ----------
    path : path-like
    topics : tuple of str
        Signal topics the caller needs.
    need_run : bool, optional
        Whether the ``run`` metadata record (platform geometry and limits) is needed.
    fields : dict of str to tuple of str, optional
        Read only these fields of these topics (:func:`read_signal_fields`, bounded
        memory); default: everything (:func:`read_recording`).

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        Beyond :func:`read_recording`: a needed topic missing, with fewer than two messages
        or with log times that do not increase strictly, or no ``run`` record.
    """
    rec = read_recording(path) if fields is None else read_signal_fields(path, fields)
    missing = [t for t in topics if t not in rec.signals]
    if missing:
        raise RecordingError(path, f"not a washout-sim run: missing {', '.join(missing)}")
    if need_run and "run" not in rec.metadata:
        raise RecordingError(path, "no 'run' metadata record (platform geometry and limits)")
    for topic in topics:
        t = rec.log_time_ns[topic]
        if t.size < 2:
            raise RecordingError(path, f"{t.size} message(s): need at least two", key=topic)
        dt = np.diff(t)
        if not (dt > 0).all():
            k = int(np.flatnonzero(dt <= 0)[0]) + 1
            raise RecordingError(path, f"message {k} repeats the time {t[k] / 1e9:g} s", key=topic)
    return rec
