"""The open chunk of a recording: message records framed a block of loop steps at a time.

One framing path. A :class:`StepLayout` says which messages one loop step writes (a
:class:`MessageKind` each: a channel and a fixed byte template, see
:mod:`washout_sim.record.protowire`); :meth:`OpenChunk.add_steps` frames ``n`` steps at
once into an ``(n, step bytes)`` array copied from the step's template, fills every
record's variable parts (sequence, log and publish time, values) with a few vectorised
assignments per kind, and notes the records' times and offsets for the chunk's message
indexes. A message of its own -- an event, a static transform: no fixed layout -- is the
same record with its payload appended (:meth:`OpenChunk.add_message`). Records are kept in
call order; :meth:`OpenChunk.take` hands the chunk's body and index to
:class:`~washout_sim.record._mcap_file.McapFile` and starts the next chunk.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ._mcap_file import MESSAGE_HEAD, message_record_dtype
from .protowire import Wire

__all__ = ["MessageKind", "StepLayout", "OpenChunk", "RECORD_HEAD"]

#: Bytes of a message record before its payload (opcode, length, channel, sequence, times).
RECORD_HEAD = MESSAGE_HEAD.size
_pack_head = MESSAGE_HEAD.pack
_OP_MESSAGE = 0x05
_U32 = np.uint64(0xFFFFFFFF)

#: ``fill(records (n,), values (n, width), t_ns (n,) uint64)`` writes a kind's slots.
Fill = Callable[[np.ndarray, np.ndarray, np.ndarray], None]


class MessageKind:
    """Fixed-size messages on one channel: a record dtype and its template bytes.

    Parameters
    ----------
    channel_id : int
    wire : Wire
        Payload template; its slots become fields of :attr:`dtype`.
    fill : callable
        ``fill(records, values, t_ns)`` writes the payload slots of ``records`` (n,) from
        the step values ``(n, width)`` of the kind's source.

    Attributes
    ----------
    dtype : numpy.dtype
        The whole record: payload slots plus ``_seq``, ``_log`` and ``_pub``.
    template : numpy.ndarray of uint8, shape ``(size,)``
    size : int
        Bytes of one record.
    """

    __slots__ = ("channel_id", "fill", "dtype", "template", "size")

    def __init__(self, channel_id: int, wire: Wire, fill: Fill):
        self.channel_id = int(channel_id)
        self.fill = fill
        self.dtype, head = message_record_dtype(self.channel_id, wire.dtype(prefix=RECORD_HEAD))
        self.template = np.frombuffer(head + bytes(wire.data), dtype=np.uint8)
        self.size = self.dtype.itemsize


class StepLayout:
    """The messages one loop step writes, in order, and where each takes its values.

    Parameters
    ----------
    kinds : sequence of (MessageKind, int)
        Each message of a step, one per channel, and the index of its source among the
        arrays :meth:`OpenChunk.add_steps` is given (several kinds may share one source).

    Attributes
    ----------
    size : int
        Bytes of one step's records.
    """

    __slots__ = ("messages", "size", "template")

    def __init__(self, kinds: Sequence[tuple[MessageKind, int]]):
        if not kinds:
            raise ValueError("a step layout needs at least one message")
        if len({k.channel_id for k, _ in kinds}) != len(kinds):
            raise ValueError("a step has one message per channel")
        offsets = np.cumsum([0] + [k.size for k, _ in kinds]).tolist()
        #: (kind, source index, byte offset in a step) per message
        self.messages = tuple(
            (k, int(s), off) for (k, s), off in zip(kinds, offsets[:-1], strict=True)
        )
        self.size = offsets[-1]
        self.template = np.concatenate([k.template for k, _ in kinds])


class OpenChunk:
    """Message records of the chunk being built, in call order, with their index entries.

    Each call adds its records with one ``list.append``: an exception or a signal handler
    raising in the middle of a call (Ctrl-C) leaves the chunk as it was before the call,
    never with records and index entries that disagree.

    Attributes
    ----------
    nbytes : int
        Bytes of the records so far (when to close the chunk).
    """

    def __init__(self) -> None:
        self._seq: dict[int, int] = {}  # next sequence number per channel, over the file
        # per call: records, and per channel (log times, offsets in the call's records)
        self._calls: list[tuple[bytes | np.ndarray, dict[int, tuple[np.ndarray, np.ndarray]]]]
        self._calls = []
        self.nbytes = 0

    def __bool__(self) -> bool:
        return bool(self._calls)

    def add_steps(self, layout: StepLayout, t_ns: np.ndarray, sources: Sequence[np.ndarray]):
        """Frame ``n`` steps of ``layout``.

        Parameters
        ----------
        layout : StepLayout
        t_ns : numpy.ndarray of uint64, shape ``(n,)``
            Log time of each step (also its publish time), n >= 1. Kept (not copied) for
            the index.
        sources : sequence of numpy.ndarray, each ``(n, width)`` float64
            The values the kinds' ``fill`` read, by source index.
        """
        n = t_ns.shape[0]
        S = layout.size
        rows = np.empty((n, S), dtype=np.uint8)
        rows[:] = layout.template
        buf = rows.reshape(-1)
        step = np.arange(n, dtype=np.uint64)
        step_offs = np.uint64(S) * step
        index = {}
        seq = {}
        for kind, src, off in layout.messages:
            cid = kind.channel_id
            s0 = self._seq.get(cid, 0)
            seq[cid] = (s0 + n) & 0xFFFFFFFF
            rec = np.ndarray((n,), dtype=kind.dtype, buffer=buf, offset=off, strides=(S,))
            rec["_seq"] = (np.uint64(s0) + step) & _U32
            rec["_log"] = t_ns
            rec["_pub"] = t_ns
            kind.fill(rec, sources[src], t_ns)
            index[cid] = (t_ns, step_offs + np.uint64(off))
        self._calls.append((buf, index))  # the commit
        self._seq.update(seq)
        self.nbytes += n * S

    def add_message(self, channel_id: int, t_ns: int, payload: bytes) -> None:
        """Frame one message of its own (no fixed layout): an event, a static transform."""
        seq = self._seq.get(channel_id, 0)
        head = _pack_head(_OP_MESSAGE, RECORD_HEAD - 9 + len(payload), channel_id, seq, t_ns, t_ns)
        where = (np.array([t_ns], dtype=np.uint64), np.zeros(1, dtype=np.uint64))
        self._calls.append((head + payload, {channel_id: where}))  # the commit
        self._seq[channel_id] = (seq + 1) & 0xFFFFFFFF
        self.nbytes += RECORD_HEAD + len(payload)

    def take(self) -> tuple[bytes, int, int, dict[int, tuple[np.ndarray, np.ndarray]]]:
        """The chunk so far, and start the next one.

        Returns
        -------
        body : bytes
            Message records in call order.
        t0, t1 : int
            Smallest and largest log time.
        index : dict of int to (numpy.ndarray, numpy.ndarray)
            Per channel id, uint64 log times and body offsets of its messages, in body order.
        """
        calls, self._calls, self.nbytes = self._calls, [], 0
        if not calls:
            return b"", 0, 0, {}
        parts = []
        entries: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        base = 0
        for records, index in calls:
            parts.append(records)
            for cid, (t, offs) in index.items():
                entries.setdefault(cid, []).append((t, offs + np.uint64(base)))
            base += len(records)
        out = {
            cid: (np.concatenate([t for t, _ in e]), np.concatenate([o for _, o in e]))
            for cid, e in entries.items()
        }
        t0 = min(int(t.min()) for t, _ in out.values())
        t1 = max(int(t.max()) for t, _ in out.values())
        return b"".join(parts), t0, t1, out
