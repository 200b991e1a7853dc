"""Reader of washout-sim MCAP recordings into numpy arrays."""

from __future__ import annotations

import io
import json
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Metadata, Schema

from washout_sim.config_error import ConfigError

from ._mcap_file import MAGIC
from .writer import TOPIC_EVENTS

__all__ = ["Recording", "RecordingError", "read_recording"]

_MIN_MCAP_BYTES = 8 + 8  # leading and trailing magic
_RECORD_LIMIT = 2**32  # larger is corruption, not data (as mcap's reader assumes)
_RECORD_HEAD = struct.Struct("<BQ").unpack_from
_MESSAGE_HEAD = struct.Struct("<HIQQ").unpack_from


class RecordingError(ConfigError):
    """A file that cannot be read as a complete recording.

    A :class:`~washout_sim.config_error.ConfigError` (bad input, located at the file), so
    the CLI reports it like any other bad input: one line, exit code 2.

    Attributes
    ----------
    path : pathlib.Path
    reason : str
    """

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path = Path(path)
        super().__init__(reason, file=str(self.path))


@dataclass
class Recording:
    """Contents of one recording.

    Attributes
    ----------
    signals : dict of str to (dict of str to numpy.ndarray)
        Per JSON signal topic, per field: float64 ``(n,)`` for a number field, ``(n, k)`` for
        an array field; NaN where the file has ``null``.
    log_time_ns : dict of str to numpy.ndarray
        Per signal topic, int64 ``(n,)`` message log times (simulation ns).
    events : list of dict
        ``/events`` messages, each ``{"t_s", "kind", "detail"}``, in file order.
    metadata : dict of str to (dict of str to str)
        MCAP metadata records by name (e.g. ``"run"``).
    attachments : dict of str to bytes
        Attachments by name.
    """

    signals: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    log_time_ns: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[dict] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)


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


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        out = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        out = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        out = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc and zlib.crc32(out) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return out


def _read_chunk(chunk: Chunk, schemas, add_channel, datas, times) -> None:
    """Collect the JSON messages of one chunk; a lean loop (mcap parses ~10x slower)."""
    data = _decompress(chunk)
    end_all = len(data)
    pos = 0
    while pos < end_all:
        op, length = _RECORD_HEAD(data, pos)
        pos += 9
        end = pos + length
        if end > end_all:
            raise ValueError("record overruns its chunk")
        if op == Opcode.MESSAGE:
            cid, _, log_time, _ = _MESSAGE_HEAD(data, pos)
            lst = datas.get(cid)
            if lst is not None:
                lst.append(data[pos + 22 : end])
                times[cid].append(log_time)
        elif op == Opcode.SCHEMA:
            sch = Schema.read(ReadDataStream(io.BytesIO(data[pos:end])))
            schemas.setdefault(sch.id, sch)
        elif op == Opcode.CHANNEL:
            add_channel(Channel.read(ReadDataStream(io.BytesIO(data[pos:end]))))
        pos = end


def read_recording(path: str | os.PathLike) -> Recording:
    """Read a recording written by :class:`washout_sim.record.McapRecorder`.

    Every JSON channel with a JSON Schema except ``/events`` is read as a signal topic;
    other channels (the Foxglove protobuf topics) are skipped.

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
    datas: dict[int, list[bytes]] = {}
    times: dict[int, list[int]] = {}
    rec = Recording()
    size = path.stat().st_size
    if size < _MIN_MCAP_BYTES:
        raise RecordingError(path, f"not an MCAP file ({size} bytes, too short)")

    def add_channel(c: Channel) -> None:
        if c.id not in channels:
            channels[c.id] = c
            schema = schemas.get(c.schema_id)
            if (
                c.message_encoding == "json"
                and schema is not None
                and schema.encoding == "jsonschema"
            ):
                datas[c.id] = []
                times[c.id] = []

    def parse(cls, body: bytes):
        return cls.read(ReadDataStream(io.BytesIO(body)))

    try:
        with open(path, "rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise RecordingError(path, "not an MCAP file (bad magic bytes)")
            while True:
                head = f.read(9)
                if len(head) < 9:
                    raise _Truncated
                op, length = _RECORD_HEAD(head, 0)
                if length > _RECORD_LIMIT:
                    raise ValueError(f"record of {length} bytes")
                if length > size - f.tell():  # never allocate for a length past the end
                    raise _Truncated
                body = f.read(length)
                if len(body) < length:
                    raise _Truncated
                if op == Opcode.CHUNK:
                    _read_chunk(parse(Chunk, body), schemas, add_channel, datas, times)
                elif op == Opcode.MESSAGE:
                    cid, _, log_time, _ = _MESSAGE_HEAD(body, 0)
                    if cid not in channels:
                        raise ValueError(f"message on undefined channel {cid}")
                    if cid in datas:
                        datas[cid].append(body[22:])
                        times[cid].append(log_time)
                elif op == Opcode.CHANNEL:
                    add_channel(parse(Channel, body))
                elif op == Opcode.SCHEMA:
                    sch = parse(Schema, body)
                    schemas.setdefault(sch.id, sch)
                elif op == Opcode.METADATA:
                    m = parse(Metadata, body)
                    rec.metadata[m.name] = dict(m.metadata)
                elif op == Opcode.ATTACHMENT:
                    a = parse(Attachment, body)
                    rec.attachments[a.name] = bytes(a.data)
                elif op == Opcode.FOOTER:
                    if f.read(len(MAGIC)) != MAGIC:
                        raise _Truncated
                    break
                # indexes, statistics, summary offsets, data end: not needed here
    except (OSError, RecordingError):
        raise
    except _Truncated as e:
        raise RecordingError(
            path, "truncated MCAP file (no footer): an unfinished or killed run? try recover()"
        ) from e
    except Exception as e:  # zstd, CRC, struct, unicode errors: all mean a corrupt file
        raise RecordingError(path, f"corrupt MCAP file ({type(e).__name__}: {e})") from e

    for cid, ch in channels.items():
        if cid not in datas:
            continue
        schema = schemas[ch.schema_id]
        try:
            if ch.topic == TOPIC_EVENTS:
                rec.events.extend(json.loads(b"[" + b",".join(datas[cid]) + b"]"))
                continue
            layout = _field_layout(schema)
            if layout is None:
                continue
            t = np.asarray(times[cid], dtype=np.int64)
            cols = _columns(datas[cid], layout)
        except ValueError as e:
            raise RecordingError(path, f"topic {ch.topic}: undecodable messages ({e})") from e
        if t.size > 1 and np.any(np.diff(t) < 0):
            order = np.argsort(t, kind="stable")
            t = t[order]
            cols = {k: v[order] for k, v in cols.items()}
        rec.signals[ch.topic] = cols
        rec.log_time_ns[ch.topic] = t
    return rec
