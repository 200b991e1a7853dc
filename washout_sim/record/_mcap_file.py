"""Lean chunked MCAP writer with a cheap per-message path.

``mcap.writer.Writer`` spends about 10 us of Python per message (a dataclass, a BytesIO and a
dozen ``struct.pack`` calls); at ~9 messages per loop step that is most of the recorder's cost.
This writer packs a message record with one ``struct.pack`` into a ``bytearray`` and keeps its
index entry, and reuses ``mcap.records`` for every other record so the file layout is the
library's (chunks with message indexes, summary with schemas, channels, statistics, chunk,
metadata and attachment indexes, summary offsets, footer with CRC).
"""

from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = ["McapFile", "MAGIC"]

MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))
# Message record: opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ").pack
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_OP_MESSAGE = int(Opcode.MESSAGE)
_T_MAX = 2**64 - 1


def _compressor(name: str):
    if name == "zstd":
        import zstandard

        return zstandard.ZstdCompressor().compress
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
    chunk_size : int
        Uncompressed bytes after which the current chunk is closed.
    compression : {"zstd", "lz4", ""}
    """

    def __init__(self, stream: BinaryIO, *, chunk_size: int, compression: str = "zstd"):
        self._out = stream
        self._chunk_size = int(chunk_size)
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
        self._buf = bytearray()
        self._index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_t0 = _T_MAX
        self._chunk_t1 = 0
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
        self._buf += rb.end()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema (into the current chunk) and return its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._chunk_record(schema)
        return schema.id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict | None = None
    ) -> int:
        """Add a channel (into the current chunk) and return its id (1, 2, ...)."""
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

    def add_message(self, channel_id: int, log_time: int, data: bytes, sequence: int) -> None:
        """Append one message (publish time = log time) to the current chunk."""
        buf = self._buf
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append((log_time, len(buf)))
        buf += _MESSAGE_HEAD(
            _OP_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, log_time
        )
        buf += data
        if log_time < self._chunk_t0:
            self._chunk_t0 = log_time
        if log_time > self._chunk_t1:
            self._chunk_t1 = log_time
        if len(buf) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        if not self._index:
            return  # schemas/channels alone wait for the first message, as in mcap.Writer
        raw = bytes(self._buf)
        data = self._compress(raw) if self._compress is not None else raw
        chunk = Chunk(
            compression=self._compression,
            data=data,
            message_start_time=self._chunk_t0,
            message_end_time=self._chunk_t1,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        chunk_offset, chunk_length = self._write_record(chunk)
        rb = RecordBuilder()
        index_start = self._out.tell()
        offsets = {}
        for cid, entries in self._index.items():
            offsets[cid] = index_start + rb.count
            MessageIndex(channel_id=cid, records=entries).write(rb)
            self._counts[cid] += len(entries)
            self._n_messages += len(entries)
        index_data = rb.end()
        self._out.write(index_data)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_t0,
                message_end_time=self._chunk_t1,
                chunk_start_offset=chunk_offset,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=len(index_data),
                compression=self._compression,
                compressed_size=len(data),
                uncompressed_size=len(raw),
            )
        )
        self._t_start = min(self._t_start, self._chunk_t0)
        self._t_end = max(self._t_end, self._chunk_t1)
        self._buf = bytearray()
        self._index = {}
        self._chunk_t0 = _T_MAX
        self._chunk_t1 = 0

    def flush(self) -> None:
        """Close the current chunk (if it has messages) and flush the stream to the OS."""
        self._finish_chunk()
        self._out.flush()

    # -- summary ------------------------------------------------------------------------
    def finish(self) -> None:
        """Write the last chunk, data end, summary, summary offsets, footer and magic."""
        if self._finished:
            return
        self._finished = True
        self._finish_chunk()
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
        crc = zlib.crc32(summary)
        # The footer CRC covers the summary and the footer's own fields before the CRC.
        crc = zlib.crc32(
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
