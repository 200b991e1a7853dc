"""The MCAP file layer through ``mcap.writer.Writer`` (measured against :mod:`._mcap_file`).

Same interface as :class:`~washout_sim.record._mcap_file.McapFile`: the recorder frames a
chunk's records as always (the protobuf payloads come from the same templates), and
:meth:`LibraryFile.write_chunk` hands every message's payload to ``Writer.add_message``,
in body order, then closes the library's chunk (``Writer.flush``). Chunking, compression,
message indexes, summary and footer are the library's.
"""

from __future__ import annotations

from typing import BinaryIO

import numpy as np
from mcap.writer import CompressionType, Writer

__all__ = ["LibraryFile"]

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}
# record head: opcode u8, length u64 (from byte 1), channel u16, sequence u32 (from byte 11)
_HEAD = 31


class LibraryFile:
    """Writer of one chunked MCAP stream through the ``mcap`` package."""

    def __init__(self, stream: BinaryIO, *, chunk_size: int, compression: str = "zstd"):
        self._out = stream
        self._w = Writer(stream, chunk_size=chunk_size, compression=_COMPRESSION[compression])

    def start(self, profile: str, library: str) -> None:
        self._w.start(profile=profile, library=library)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, data)

    def add_attachment(self, create_time, log_time, name, media_type, data) -> None:
        self._w.add_attachment(create_time, log_time, name, media_type, data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        return self._w.register_schema(name, encoding, data)

    def register_channel(self, topic, message_encoding, schema_id, metadata=None) -> int:
        return self._w.register_channel(topic, message_encoding, schema_id, dict(metadata or {}))

    def write_chunk(self, body, t0, t1, index) -> None:
        if not index:
            return
        cids = np.concatenate([np.full(len(t), c, np.int64) for c, (t, _) in index.items()])
        times = np.concatenate([t for t, _ in index.values()])
        offs = np.concatenate([o for _, o in index.values()]).astype(np.int64)
        order = np.argsort(offs, kind="stable")
        raw = np.frombuffer(body, np.uint8)
        o = offs[order]
        lengths = raw[o[:, None] + np.arange(1, 9)].copy().view("<u8").reshape(-1)
        seqs = raw[o[:, None] + np.arange(11, 15)].copy().view("<u4").reshape(-1).tolist()
        add = self._w.add_message
        for off, length, cid, t, seq in zip(
            o.tolist(),
            lengths.tolist(),
            cids[order].tolist(),
            times[order].tolist(),
            seqs,
            strict=True,
        ):
            add(cid, t, body[off + _HEAD : off + 9 + length], t, seq)
        self._w.flush()

    def flush(self) -> None:
        self._out.flush()

    def finish(self) -> None:
        self._w.finish()
        self._out.flush()
