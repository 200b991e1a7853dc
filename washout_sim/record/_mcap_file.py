"""Lean chunked MCAP writer that takes a whole chunk of message records at once.

``mcap.writer.Writer`` takes one message per call and spends 10-25 us of Python on each (a
dataclass, a record builder, a dozen ``struct.pack`` calls), eight messages a loop step:
writing through it made ``fly`` take 1.5-1.7 times as long and a recorded ``replay``
1.7-1.9 times (issue 15; ``python -m benchmarks`` reports ``mcap_library_vs_framing`` and
the share of ``fly`` it would add). Here the caller frames a chunk's message records itself
(:mod:`washout_sim.record._chunk`, records as in :func:`message_record_dtype`) and hands
them over with their index entries; chunk and message index records are packed with
``struct`` and numpy, and ``mcap.records`` writes every other record, so the file layout is
the library's (chunks with message indexes, summary with schemas, channels, statistics,
chunk, metadata and attachment indexes, summary offsets, footer with CRC). Chunks are
compressed with zstd at level -3, one call per chunk (the library's Writer uses the default
level 3).
"""

from __future__ import annotations

import struct
from typing import BinaryIO

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from zlib_ng.zlib_ng import crc32  # zlib's CRC-32 with SIMD: a 60 s run's in 5 ms, not 25

__all__ = ["McapFile", "MAGIC", "MESSAGE_HEAD", "message_record_dtype"]

MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))
# Message record: opcode, record length, channel id, sequence, log time, publish time.
MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_OP_MESSAGE = int(Opcode.MESSAGE)
_OP_CHUNK = int(Opcode.CHUNK)
_OP_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)
# Chunk: opcode, length, start, end, uncompressed size, CRC, compression string length.
_CHUNK_HEAD = struct.Struct("<BQQQQII").pack
_U64 = struct.Struct("<Q").pack
# Message index: opcode, length, channel id, byte length of the (time, offset) array.
_INDEX_HEAD = struct.Struct("<BQHI").pack
_T_MAX = 2**64 - 1


def message_record_dtype(channel_id: int, payload: np.dtype) -> tuple[np.dtype, bytes]:
    """Record dtype and header template of fixed-size message records on one channel.

    Parameters
    ----------
    channel_id : int
    payload : numpy.dtype
        Structured dtype of the message data, built with a prefix of
        ``MESSAGE_HEAD.size`` bytes (see :meth:`washout_sim.record.protowire.Wire.dtype`).

    Returns
    -------
    dtype : numpy.dtype
        ``payload`` plus the fields ``_seq`` (uint32), ``_log`` and ``_pub`` (uint64).
    header : bytes
        The record header with opcode, length and channel id set (sequence and times 0).
    """
    size = payload.itemsize
    fields = {name: payload.fields[name][:2] for name in payload.names}
    for name, (fmt, off) in (("_seq", ("<u4", 11)), ("_log", ("<u8", 15)), ("_pub", ("<u8", 23))):
        fields[name] = (np.dtype(fmt), off)
    names = list(fields)
    dtype = np.dtype(
        {
            "names": names,
            "formats": [fields[n][0] for n in names],
            "offsets": [fields[n][1] for n in names],
            "itemsize": size,
        }
    )
    header = MESSAGE_HEAD.pack(_OP_MESSAGE, size - 9, channel_id, 0, 0, 0)
    return dtype, header


def _compressor(name: str):
    if name == "zstd":
        import zstandard

        # level -3 (a fast level): on recorded runs 4 % larger than level 1 and 7 % larger
        # than the default 3, in 55 % of level 1's time (2.6 against 4.6 us a loop step on
        # the 2-core VM; level 3: 9-16 us), where it was the largest part of the recording
        return zstandard.ZstdCompressor(level=-3).compress
    if name == "lz4":
        import lz4.frame

        return lz4.frame.compress
    if name == "":
        return None
    raise ValueError(f"unknown compression {name!r}")


class McapFile:
    """Writer of one chunked MCAP stream.

    Parameters
    ----------
    stream : binary file object
        Written sequentially; ``tell()`` must give the absolute offset.
    compression : {"zstd", "lz4", ""}
    """

    def __init__(self, stream: BinaryIO, *, compression: str = "zstd"):
        self._out = stream
        self._compression = compression
        self._compress = _compressor(compression)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._n_messages = 0
        self._t_start = _T_MAX
        self._t_end = 0
        self._prefix = bytearray()
        self._finished = False

    # -- top-level records --------------------------------------------------------------
    def _write_record(self, record) -> tuple[int, int]:
        rb = RecordBuilder()
        record.write(rb)
        data = rb.end()
        offset = self._out.tell()
        self._out.write(data)
        return offset, len(data)

    def start(self, profile: str, library: str) -> None:
        """Write the magic and the header."""
        self._out.write(MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a metadata record (outside chunks)."""
        offset, length = self._write_record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        """Write an attachment record (outside chunks)."""
        rec = Attachment(
            create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data
        )
        offset, length = self._write_record(rec)
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=length,
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )

    # -- chunk content ------------------------------------------------------------------
    def _chunk_record(self, record) -> None:
        rb = RecordBuilder()
        record.write(rb)
        self._prefix += rb.end()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema (into the next chunk) and return its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._chunk_record(schema)
        return schema.id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict | None = None
    ) -> int:
        """Add a channel (into the next chunk) and return its id (1, 2, ...)."""
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata or {}),
        )
        self._channels.append(channel)
        self._counts[channel.id] = 0
        self._chunk_record(channel)
        return channel.id

    def write_chunk(
        self,
        body,
        t0: int,
        t1: int,
        index: dict[int, np.ndarray],
        *,
        prefix: bytes | None = None,
    ) -> None:
        """Write one chunk of message records, its message indexes and remember its index.

        Parameters
        ----------
        body : bytes-like
            Message records in log-time order (see :func:`message_record_dtype`); the
            schemas and channels registered since the last chunk go in front of them.
        t0, t1 : int
            Smallest and largest log time of the messages.
        index : dict of int to numpy.ndarray
            Per channel id: the (log time, offset into ``body``) of its messages (uint64,
            shape (n, 2)), in body order.
        prefix : bytes, optional
            What :meth:`take_prefix` gave when the chunk was closed (a writer in another
            thread than the registrations); by default the registrations so far.
        """
        if not index:
            return  # schemas/channels alone wait for the first message, as in mcap.Writer
        if prefix is None:
            prefix = self.take_prefix()
        raw = bytes(prefix) + bytes(body) if prefix else body  # no copy but the first chunk's
        data = self._compress(raw) if self._compress is not None else raw
        comp = self._compression.encode()
        length = 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(data)
        head = _CHUNK_HEAD(_OP_CHUNK, length, t0, t1, len(raw), crc32(raw), len(comp))
        out = self._out
        chunk_offset = out.tell()
        chunk_length = 9 + length
        index_start = chunk_offset + chunk_length
        # each channel's (time, offset) entries behind its record header, as they are
        parts = []
        offsets = {}
        pos, shift = index_start, np.uint64(len(prefix)) if prefix else None
        for cid, entries in index.items():
            count = entries.shape[0]
            size = 16 * count
            rec = _INDEX_HEAD(_OP_MESSAGE_INDEX, 2 + 4 + size, cid, size)
            offsets[cid] = pos
            pos += len(rec) + size
            if shift is not None:  # the schemas and channels went in front of the messages
                entries = entries + np.array([0, shift], dtype=np.uint64)
            parts += (rec, np.ascontiguousarray(entries, dtype="<u8"))
            self._counts[cid] += count
            self._n_messages += count
        index_data = b"".join(parts)
        # one write of the chunk and its indexes: one system call, not three
        out.write(b"".join((head, comp, _U64(len(data)), data, index_data)))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=t0,
                message_end_time=t1,
                chunk_start_offset=chunk_offset,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=len(index_data),
                compression=self._compression,
                compressed_size=len(data),
                uncompressed_size=len(raw),
            )
        )
        self._t_start = min(self._t_start, t0)
        self._t_end = max(self._t_end, t1)

    def take_prefix(self) -> bytes:
        """The schema and channel records registered since the last chunk (they go in
        front of the next chunk's messages), and start anew."""
        prefix, self._prefix = bytes(self._prefix), bytearray()
        return prefix

    def flush(self) -> None:
        """Flush the stream to the OS."""
        self._out.flush()

    # -- summary ------------------------------------------------------------------------
    def finish(self) -> None:
        """Write the last chunk, data end, summary, summary offsets, footer and magic."""
        if self._finished:
            return
        self._finished = True
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._out.tell()
        rb = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: int, records) -> None:
            start = rb.count
            for r in records:
                r.write(rb)
            if rb.count > start:
                groups.append(SummaryOffset(opcode, summary_start + start, rb.count - start))

        stats = Statistics(
            attachment_count=len(self._attachment_indexes),
            channel_count=len(self._channels),
            channel_message_counts=dict(self._counts),
            chunk_count=len(self._chunk_indexes),
            message_count=self._n_messages,
            message_end_time=self._t_end if self._n_messages else 0,
            message_start_time=self._t_start if self._n_messages else 0,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + rb.count
        for g in groups:
            g.write(rb)
        summary = rb.end()
        crc = crc32(summary)
        # The footer CRC covers the summary and the footer's own fields before the CRC.
        crc = crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start),
            crc,
        )
        self._out.write(summary)
        self._write_record(
            Footer(
                summary_start=summary_start,
                summary_offset_start=summary_offset_start,
                summary_crc=crc,
            )
        )
        self._out.write(MAGIC)
        self._out.flush()
