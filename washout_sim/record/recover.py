"""Recovery of a recording whose writer was killed (no summary, no footer, torn last chunk)."""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from washout_sim.infra.config_error import open_input

from .reader import RecordingError
from .writer import partial_path_for

__all__ = ["RecoverReport", "recover", "find_broken"]


@dataclass(frozen=True)
class RecoverReport:
    """What :func:`recover` kept.

    Attributes
    ----------
    messages_kept : int
        Messages copied to the output.
    channels : int
        Channels copied.
    last_time_ns : int or None
        Largest log time kept (None if no message survived).
    bytes_read : int
        Bytes of the source up to the end of its last intact record.
    complete : bool
        True if the source already had its footer (nothing was lost).
    stop_reason : str
        Why reading stopped (``"footer"`` for a complete file).
    """

    messages_kept: int
    channels: int
    last_time_ns: int | None
    bytes_read: int
    complete: bool
    stop_reason: str


def find_broken(path: str | os.PathLike) -> Path:
    """The file to recover for ``path``: itself, or the ``.partial`` a killed run left
    beside it (``recover NAME.mcap`` after the run writing ``NAME.mcap`` was killed).

    Returns ``path`` unchanged when neither exists (reading it then says so).
    """
    p = Path(path)
    if not p.exists() and partial_path_for(p).is_file():
        return partial_path_for(p)
    return p


def recover(
    broken: str | os.PathLike, out: str | os.PathLike, *, force: bool = False
) -> RecoverReport:
    """Rewrite what a killed run left into a valid, complete MCAP file.

    Reads ``broken`` record by record, keeps every intact chunk (each is CRC-checked) with its
    schemas, channels and messages, and the metadata and attachments, and stops at the first
    torn or corrupt record (normally the chunk being written when the process died). The
    output is written to a temporary name and renamed, like a normal recording.

    Parameters
    ----------
    broken : path-like
        The ``.partial`` file (a complete file works too: it is copied).
    out : path-like
        Where the valid recording goes.
    force : bool, optional
        Replace ``out`` if it exists; by default refuse.

    Returns
    -------
    RecoverReport

    Raises
    ------
    FileExistsError
        If ``out`` exists and ``force`` is false.
    ValueError
        If ``broken`` and ``out`` are the same file.
    RecordingError
        (a :class:`~washout_sim.infra.config_error.ConfigError`, also a ``ValueError``) If
        ``broken`` cannot be read or is not an MCAP file at all.
    """
    src = Path(broken)
    dst = Path(out)
    if src.resolve() == dst.resolve():
        raise ValueError("recover() needs a different output path than its input")
    if dst.exists() and not force:
        raise FileExistsError(f"{dst} exists; pass force=True to replace it")
    # Not partial_path_for(dst): that is usually the very file being recovered.
    tmp = dst.with_name(f".{dst.name}.recovering")
    kept = 0
    last_time: int | None = None
    complete = False
    reason = "end of file"
    with open_input(src) as f:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=2**32)
        records = reader.records
        try:
            first = next(records)
        except Exception as e:  # mcap's InvalidMagic, EndOfFile, struct errors
            raise RecordingError(src, f"not an MCAP file ({type(e).__name__})") from None
        if not isinstance(first, Header):
            raise RecordingError(src, "not an MCAP file (no header record)")
        header = first
        good_end = f.tell()
        dst.parent.mkdir(parents=True, exist_ok=True)  # checked writable by the caller
        g = open(tmp, "wb")  # noqa: SIM115 (closed below, also on error)
        try:
            w = Writer(g, compression=CompressionType.ZSTD)
            w.start(profile=header.profile, library=header.library)
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}

            def add_schema(s: Schema) -> None:
                if s.id not in schema_ids:
                    schema_ids[s.id] = w.register_schema(s.name, s.encoding, s.data)

            def add_channel(c: Channel) -> None:
                if c.id not in channel_ids and (c.schema_id == 0 or c.schema_id in schema_ids):
                    sid = schema_ids.get(c.schema_id, 0)
                    channel_ids[c.id] = w.register_channel(
                        c.topic, c.message_encoding, sid, dict(c.metadata)
                    )

            def add_message(m: Message) -> None:
                nonlocal kept, last_time
                cid = channel_ids.get(m.channel_id)
                if cid is None:
                    return  # its channel record was lost with a torn chunk
                w.add_message(cid, m.log_time, m.data, m.publish_time, m.sequence)
                kept += 1
                last_time = m.log_time if last_time is None else max(last_time, m.log_time)

            # The records that stand inside a chunk or outside one, and how each is copied.
            copy = {Schema: add_schema, Channel: add_channel, Message: add_message}
            try:
                for r in records:
                    if isinstance(r, Chunk):
                        # CRC-checked: a torn chunk raises here and nothing of it is kept.
                        inner = breakup_chunk(r, validate_crc=True)
                        for x in inner:
                            if type(x) in copy:
                                copy[type(x)](x)
                    elif type(r) in copy:
                        copy[type(r)](r)
                    elif isinstance(r, Metadata):
                        w.add_metadata(r.name, dict(r.metadata))
                    elif isinstance(r, Attachment):
                        w.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)
                    elif isinstance(r, Footer):
                        complete = True
                        reason = "footer"
                    good_end = f.tell()
            except Exception as e:  # torn record at the end of a killed run's file
                reason = f"{type(e).__name__} after byte {good_end}" + (f": {e}" if str(e) else "")
            w.finish()
            g.flush()
            os.fsync(g.fileno())
            g.close()
            os.replace(tmp, dst)
        except BaseException as exc:
            with contextlib.suppress(OSError):  # its buffer cannot reach a full disk either
                g.close()
            tmp.unlink(missing_ok=True)
            if isinstance(exc, OSError):  # a full disk: one line, exit 1, dst untouched
                from washout_sim.infra.run_failed import RunFailed, write_failure

                raise RunFailed(write_failure(exc), file=dst) from exc
            raise
    return RecoverReport(
        messages_kept=kept,
        channels=len(channel_ids),
        last_time_ns=last_time,
        bytes_read=good_end,
        complete=complete,
        stop_reason=reason,
    )
