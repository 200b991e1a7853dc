"""The open chunk of a recording: message records framed a block of loop steps at a time.

One framing path. A :class:`MessageKind` is the fixed byte template of one channel's
messages (see :mod:`washout_sim.record.protowire`) and, for each of its variable parts,
where the value comes from: a column of the step's values (a float64 copied as it is),
or the step's time (a ``google.protobuf.Timestamp``). A :class:`StepLayout` says which
messages one loop step writes and where each kind's columns start in the step's values
row. :meth:`OpenChunk.add_steps` frames ``n`` steps at once with one compiled call
(:func:`_frame_steps`): per step, the template copied, each value's eight bytes stored at
its offset, the records' sequence numbers, log and publish times and the timestamps
written; then the records' calls are kept for the chunk's message indexes
(:func:`chunk_index`, which a writer thread can build).

Why compiled: a step's messages hold some 300 doubles at unaligned offsets (a protobuf
``double`` field is a one-byte tag and eight bytes). numpy copies them as a few dozen
strided assignments per kind, each a Python call of a microsecond or two and a few
nanoseconds per unaligned element: about 15 us a step on the 2-core VM. The kernel does
the same in about half a microsecond a step (a value is one 64-bit load and eight byte
stores, which LLVM merges into one unaligned store: half the time of copying its bytes
one by one). The output is bytes, so the
kernel is the same bits as the interpreted code (``NUMBA_DISABLE_JIT=1``).

A message of its own -- an event, a static transform: no fixed layout -- is the same
record with its payload appended (:meth:`OpenChunk.add_message`). Records are kept in
call order; :meth:`OpenChunk.take` hands the chunk's body and index to
:class:`~washout_sim.record._mcap_file.McapFile` (:meth:`OpenChunk.take_records` its body
and calls, to :class:`~washout_sim.record.chunk_pipe.ChunkPipe`) and starts the next chunk.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from washout_sim.infra.jit import njit

from ._mcap_file import MESSAGE_HEAD, message_record_dtype
from .protowire import Wire

__all__ = ["MessageKind", "StepLayout", "OpenChunk", "chunk_index", "RECORD_HEAD", "STAMP_SIZE"]

#: Bytes of a message record before its payload (opcode, length, channel, sequence, times).
RECORD_HEAD = MESSAGE_HEAD.size
#: Bytes of a stamp slot: a ``google.protobuf.Timestamp`` body, ``seconds`` (field 1) and
#: ``nanos`` (field 2) as 5-byte varints: ``08 s s s s s 10 n n n n n``.
STAMP_SIZE = 12
_pack_head = MESSAGE_HEAD.pack
_OP_MESSAGE = 0x05
# The kernel's constants, all uint64 (see _frame_steps). Offsets in a message record
# (MESSAGE_HEAD: opcode, length, channel, sequence, log, publish):
_U = np.uint64
_SEQ, _LOG, _PUB = _U(11), _U(15), _U(23)
_U1, _U4, _U5, _U7, _U8, _U11, _U28 = (_U(v) for v in (1, 4, 5, 7, 8, 11, 28))
_U32, _BYTE, _LOW7, _HIGH, _NS = _U(0xFFFFFFFF), _U(0xFF), _U(0x7F), _U(0x80), _U(10**9)
_F8 = np.dtype("<f8")

if sys.byteorder != "little":  # the kernel copies native doubles into little-endian bytes
    raise ImportError("the MCAP framing needs a little-endian machine")


def _doubles(dt: np.dtype, off: int, spec) -> Iterator[tuple[int, int]]:
    """(byte offset, column) of every float64 of a slot of dtype ``dt`` at ``off``.

    ``spec`` is an int (a ``double``), an int array of the slot's shape (an array of
    doubles), or a mapping of field name to such (a structured slot, or an array of
    structured elements: then each field's columns have the array's shape).
    """
    if isinstance(spec, Mapping):
        base, shape = dt.subdtype if dt.subdtype is not None else (dt, ())
        if base.names is None or set(spec) != set(base.names):
            raise ValueError(f"columns {sorted(spec)} do not name the fields {base.names}")
        count = int(np.prod(shape, dtype=np.int64))
        cols = {k: np.asarray(v, dtype=np.int64) for k, v in spec.items()}
        for k, c in cols.items():
            if c.shape != shape:
                raise ValueError(f"field {k!r}: {c.shape} columns for a slot of shape {shape}")
        for i in range(count):
            for k in base.names:
                fdt, foff = base.fields[k][:2]
                yield from _doubles(fdt, off + i * base.itemsize + foff, cols[k].reshape(-1)[i])
        return
    base, shape = dt.subdtype if dt.subdtype is not None else (dt, ())
    if base != _F8:
        raise ValueError(f"a column slot must hold float64 values, not {base}")
    cols = np.asarray(spec, dtype=np.int64)
    if cols.shape != shape:
        raise ValueError(f"{cols.shape} columns for a slot of shape {shape}")
    for i, c in enumerate(cols.reshape(-1).tolist()):
        if c < 0:
            raise ValueError(f"negative column {c}")
        yield off + 8 * i, c


class MessageKind:
    """Fixed-size messages on one channel: a record dtype, its template bytes, and where
    each variable part of the payload comes from.

    Parameters
    ----------
    channel_id : int
    wire : Wire
        Payload template; every one of its slots must be named in ``columns`` or
        ``stamps``.
    columns : mapping of str to (int, array of int, or mapping of str to array of int)
        Per float64 slot, the column(s) of the kind's source values it takes, shaped as the
        slot (a structured slot, or a repeated message field: per field of its elements).
    stamps : sequence of str, optional
        Slots that hold the step's log time as a ``google.protobuf.Timestamp`` body
        (:data:`STAMP_SIZE` bytes).

    Attributes
    ----------
    dtype : numpy.dtype
        The whole record: payload slots plus ``_seq``, ``_log`` and ``_pub``.
    template : numpy.ndarray of uint8, shape ``(size,)``
    size : int
        Bytes of one record.
    copies : numpy.ndarray of int64, shape ``(m, 2)``
        Byte offset in the record and source column of each float64.
    stamps : tuple of int
        Byte offsets in the record of the timestamp bodies.
    width : int
        Source columns the kind reads (its largest column + 1).
    """

    __slots__ = ("channel_id", "dtype", "template", "size", "copies", "stamps", "width")

    def __init__(
        self,
        channel_id: int,
        wire: Wire,
        columns: Mapping[str, object],
        stamps: Sequence[str] = (),
    ):
        self.channel_id = int(channel_id)
        self.dtype, head = message_record_dtype(self.channel_id, wire.dtype(prefix=RECORD_HEAD))
        self.template = np.frombuffer(head + bytes(wire.data), dtype=np.uint8)
        self.size = self.dtype.itemsize
        named = set(columns) | set(stamps)
        if named != set(wire.slots) or set(columns) & set(stamps):
            raise ValueError(
                f"slots {sorted(wire.slots)}: columns for {sorted(columns)}, "
                f"stamps {sorted(stamps)} (each slot exactly once)"
            )
        copies = []
        for name, spec in columns.items():
            dt, off = self.dtype.fields[name][:2]
            copies += _doubles(dt, off, spec)
        self.copies = np.array(sorted(copies), dtype=np.int64).reshape(-1, 2)
        self.width = int(self.copies[:, 1].max()) + 1 if len(self.copies) else 0
        offs = []
        for name in stamps:
            dt, off = self.dtype.fields[name][:2]
            body = self.template[off : off + dt.itemsize]
            if dt.itemsize != STAMP_SIZE or body[0] != 0x08 or body[6] != 0x10:
                raise ValueError(f"slot {name!r} is not a Timestamp body of 5-byte varints")
            offs.append(off)
        self.stamps = tuple(offs)


class StepLayout:
    """The messages one loop step writes, in order, and where each kind's columns start.

    Parameters
    ----------
    kinds : sequence of (MessageKind, int)
        Each message of a step, one per channel, and the first column of its source in the
        step's values row (several kinds may share one source).

    Attributes
    ----------
    size : int
        Bytes of one step's records.
    width : int
        Columns of the values row the step reads (at least).
    messages : tuple of (MessageKind, int, int)
        Kind, first column and byte offset in the step of each message.
    """

    __slots__ = (
        "messages", "size", "width", "template", "_cids", "_copies", "_heads", "_stamps",
        "_starts",
    )  # fmt: skip

    def __init__(self, kinds: Sequence[tuple[MessageKind, int]]):
        if not kinds:
            raise ValueError("a step layout needs at least one message")
        if len({k.channel_id for k, _ in kinds}) != len(kinds):
            raise ValueError("a step has one message per channel")
        offsets = np.cumsum([0] + [k.size for k, _ in kinds]).tolist()
        self.messages = tuple(
            (k, int(c), off) for (k, c), off in zip(kinds, offsets[:-1], strict=True)
        )
        self.size = offsets[-1]
        self.width = max(c + k.width for k, c, _ in self.messages)
        self.template = np.concatenate([k.template for k, _ in kinds])
        self._cids = np.array([k.channel_id for k, _ in kinds], dtype=np.uint64)
        # (byte offset in the step, byte offset in the values row) of every float64
        copies = [k.copies + np.array([off, c]) for k, c, off in self.messages]
        cp = np.concatenate(copies) if copies else np.zeros((0, 2), np.int64)
        self._copies = np.ascontiguousarray(cp, dtype=np.uint64)
        self._heads = np.array([off for _, _, off in self.messages], dtype=np.uint64)
        self._stamps = np.array(
            [off + s for k, _, off in self.messages for s in k.stamps], dtype=np.uint64
        )
        self._starts = np.zeros(0, dtype=np.uint64)

    def starts(self, n: int) -> np.ndarray:
        """Where each of ``n`` steps starts in a block of them alone (shared from call to
        call: not to be written; not flagged read-only either, which would make the framing
        kernel a second compiled signature to load)."""
        if self._starts.shape[0] < n:
            starts = np.arange(0, max(n, 2 * self._starts.shape[0]) * self.size, self.size)
            self._starts = starts.astype(np.uint64)
        return self._starts[:n]


@njit
def _frame_steps(buf, starts, template, values, copies, heads, seq0, t_ns, stamps, ix, cids, base):
    """Frame ``n`` steps into ``buf`` (uint8), step ``i`` at ``starts[i]`` (see
    :class:`StepLayout`; the gaps between steps are left alone: other records go there),
    and their index rows into ``ix`` (n * k, 3): (channel id ``cids``, log time, offset in
    the chunk: ``base`` + the record's place in ``buf``), step by step.

    ``values`` (n, width) uint64 are the bits of the steps' float64 values; ``copies``
    (m, 2) the step's byte offset and the values' column of each float64; ``heads``
    (k,) the byte offsets of the step's records, ``seq0`` (k,) their first sequence
    numbers; ``t_ns`` (n,) the log (and publish) times; ``stamps`` the byte offsets of the
    timestamp bodies. Every index and number is uint64: signed indices would cost a
    negative-index check per byte (half the kernel's time).
    """
    n = starts.shape[0]
    kinds = heads.shape[0]
    for i in range(n):
        for k in range(kinds):
            r = i * kinds + k
            ix[r, 0] = cids[k]
            ix[r, 1] = t_ns[i]
            ix[r, 2] = base + starts[i] + heads[k]
    size = _U(template.shape[0])
    m = copies.shape[0]
    for i in range(n):
        row = buf[starts[i] : starts[i] + size]
        v = values[i]
        for j in range(size):
            row[j] = template[j]
        for j in range(m):
            # one load and eight byte stores, which LLVM merges into one unaligned store
            # (half the time of copying byte by byte)
            d = copies[j, 0]
            x = v[copies[j, 1]]
            for b in range(_U8):
                row[d + b] = (x >> (_U8 * b)) & _BYTE
        t = t_ns[i]
        ui = _U(i)
        for k in range(heads.shape[0]):
            h = heads[k]
            q = (seq0[k] + ui) & _U32
            for b in range(_U4):
                row[h + _SEQ + b] = (q >> (_U8 * b)) & _BYTE
            for b in range(_U8):
                x = (t >> (_U8 * b)) & _BYTE
                row[h + _LOG + b] = x
                row[h + _PUB + b] = x
        if stamps.shape[0]:
            sec = t // _NS
            nsec = t - sec * _NS
            for k in range(stamps.shape[0]):
                o = stamps[k]
                for b in range(_U4):
                    row[o + _U1 + b] = ((sec >> (_U7 * b)) & _LOW7) | _HIGH
                    row[o + _U7 + b] = ((nsec >> (_U7 * b)) & _LOW7) | _HIGH
                row[o + _U5] = (sec >> _U28) & _LOW7
                row[o + _U11] = (nsec >> _U28) & _LOW7


@njit
def _group_index(ix):
    """A chunk's index rows (channel id, log time, offset; in body order) grouped by
    channel, each channel's in body order: (smallest and largest log time, the (m, 2)
    (log time, offset) entries, and (channel id, first entry, entries) per channel in the
    order the channels first appear)."""
    m = ix.shape[0]
    top = _U(0)
    t0, t1 = ix[0, 1], ix[0, 1]
    for r in range(m):
        top = max(top, ix[r, 0])
        t0 = min(t0, ix[r, 1])
        t1 = max(t1, ix[r, 1])
    count = np.zeros(top + _U1, dtype=np.uint64)
    rank = np.zeros(top + _U1, dtype=np.uint64)  # 1 + the channel's place in first-seen order
    seen = _U(0)
    for r in range(m):
        c = ix[r, 0]
        if count[c] == _U(0):
            seen += _U1
            rank[c] = seen
        count[c] += _U1
    groups = np.empty((seen, 3), dtype=np.uint64)
    at = _U(0)
    for c in range(top + _U1):
        if count[c]:
            groups[rank[c] - _U1, 0] = c
            groups[rank[c] - _U1, 2] = count[c]
    for g in range(seen):
        groups[g, 1] = at
        at += groups[g, 2]
    fill = np.zeros(top + _U1, dtype=np.uint64)
    entries = np.empty((m, 2), dtype=np.uint64)
    for r in range(m):
        c = ix[r, 0]
        e = groups[rank[c] - _U1, 1] + fill[c]
        fill[c] += _U1
        entries[e, 0] = ix[r, 1]
        entries[e, 1] = ix[r, 2]
    return t0, t1, entries, groups


class OpenChunk:
    """Message records of the chunk being built, in call order, with their index rows.

    The records are framed into one buffer kept from chunk to chunk (grown when a chunk
    needs more, and let go after a chunk more than four times ``capacity``), so a block's
    bytes are written once, where the compressor reads them: no fresh pages to fault in,
    no joining. Each record's index row (channel id, log time, offset) is written beside
    it, by the same kernel for a block. Each call commits its records and rows with one
    assignment (the ends of both used parts move together): an exception or a signal
    handler raising in the middle of a call (Ctrl-C) leaves the chunk as it was before
    the call, never with records and index rows that disagree.

    Attributes
    ----------
    nbytes : int
        Bytes of the records so far (when to close the chunk).
    """

    def __init__(self, capacity: int = 1 << 18) -> None:
        self._seq: dict[int, int] = {}  # next sequence number per channel, over the file
        self._capacity = max(int(capacity), 1)
        self._buf = np.empty(self._capacity, dtype=np.uint8)
        self._ix = np.empty((max(self._capacity // 256, 16), 3), dtype=np.uint64)
        self._used = (0, 0)  # bytes of records, index rows: the commit (see the class)

    def __bool__(self) -> bool:
        return self._used[1] > 0

    @property
    def nbytes(self) -> int:
        """Bytes of the records so far."""
        return self._used[0]

    @property
    def buffer(self) -> np.ndarray:
        """The buffer the records go into (the body :meth:`take` returns is a view of it)."""
        return self._buf

    def new_buffer(self) -> np.ndarray:
        """A new empty buffer of this chunk's capacity (for :meth:`take`)."""
        return np.empty(self._capacity, dtype=np.uint8)

    def _room(self, size: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
        """The next ``size`` bytes of the buffer and ``rows`` index rows (grown, what is
        there so far kept)."""
        nbytes, nix = self._used
        end = nbytes + size
        if end > self._buf.size:
            grown = np.empty(max(end, 2 * self._buf.size), dtype=np.uint8)
            grown[:nbytes] = self._buf[:nbytes]
            self._buf = grown
        if nix + rows > self._ix.shape[0]:
            ix = np.empty((max(nix + rows, 2 * self._ix.shape[0]), 3), dtype=np.uint64)
            ix[:nix] = self._ix[:nix]
            self._ix = ix
        return self._buf[nbytes:end], self._ix[nix : nix + rows]

    def add_steps(
        self,
        layout: StepLayout,
        t_ns: np.ndarray,
        values: np.ndarray,
        inserts: Sequence[tuple[int, int, int, bytes]] = (),
    ) -> None:
        """Frame ``n`` steps of ``layout``, and messages of their own between them.

        Parameters
        ----------
        layout : StepLayout
        t_ns : numpy.ndarray of uint64 (or of non-negative ints), shape ``(n,)``
            Log time of each step (also its publish time), n >= 1.
        values : numpy.ndarray of float64, shape ``(n, >= layout.width)``
            The steps' values, read by the kinds' columns.
        inserts : sequence of (int, int, int, bytes), optional
            Messages with no fixed layout (events) as ``(k, channel_id, t_ns, payload)``,
            each framed before step ``k``'s records (``k = n``: after the last step), in
            the order given for the same ``k``; ``k`` non-decreasing.
        """
        n = t_ns.shape[0]
        if values.shape[0] != n or values.shape[1] < layout.width:
            raise ValueError(f"expected ({n}, >= {layout.width}) values, got {values.shape}")
        S = layout.size
        kinds = len(layout.messages)
        if inserts:
            starts, total, heads = self._place(n, S, inserts)
        else:
            total = n * S
            starts = layout.starts(n)
        nbytes, nix = self._used
        buf, ix = self._room(total, n * kinds + len(inserts))
        cids = layout._cids
        seq = self._seq
        seq0 = np.array([seq.get(c, 0) for c in cids.tolist()], dtype=np.uint64)
        vbits = np.ascontiguousarray(values, dtype=_F8).view(np.uint64)
        t = np.ascontiguousarray(t_ns, dtype=np.uint64)
        _frame_steps(
            buf, starts, layout.template, vbits, layout._copies, layout._heads, seq0, t,
            layout._stamps, ix, cids, _U(nbytes),
        )  # fmt: skip
        if inserts:
            seq_ins = self._frame_inserts(buf, ix[n * kinds :], heads, nbytes)
        self._used = (nbytes + total, nix + n * kinds + len(inserts))  # the commit
        for c, s0 in zip(cids.tolist(), seq0.tolist(), strict=True):
            seq[c] = (s0 + n) & 0xFFFFFFFF
        if inserts:
            seq.update(seq_ins)

    def _place(self, n: int, S: int, inserts) -> tuple[np.ndarray, int, list]:
        """Where the steps of a block with messages between them start, the block's bytes,
        and each insert's (channel, time, sequence number, payload, offset in the block)."""
        heads, at = [], 0
        before = np.zeros(n + 1, dtype=np.int64)
        seq_ins: dict[int, int] = {}
        for k, cid, t_m, payload in inserts:
            if not 0 <= k <= n or k < at:
                raise ValueError(f"insert before step {k}: out of 0..{n} or out of order")
            at = k
            seq = seq_ins.get(cid, self._seq.get(cid, 0))
            seq_ins[cid] = (seq + 1) & 0xFFFFFFFF
            heads.append((k, cid, t_m, seq, payload))
            before[k] += RECORD_HEAD + len(payload)
        extra = np.cumsum(before)  # bytes of inserts before step i (and in all, at n)
        starts = (np.arange(n, dtype=np.int64) * S + extra[:n]).astype(np.uint64)
        fill = np.zeros(n + 1, dtype=np.int64)  # bytes of inserts placed before step k so far
        placed = []
        for k, cid, t_m, seq, payload in heads:
            pos = k * S + int(extra[k] - before[k]) + int(fill[k])
            fill[k] += RECORD_HEAD + len(payload)
            placed.append((cid, t_m, seq, payload, pos))
        return starts, n * S + int(extra[n]), placed

    @staticmethod
    def _frame_inserts(buf, ix, placed, nbytes: int) -> dict[int, int]:
        """Frame the messages placed between a block's steps and their index rows; the
        channels' next sequence numbers."""
        seq_ins = {}
        for r, (cid, t_m, seq, payload, pos) in enumerate(placed):
            head = _pack_head(_OP_MESSAGE, RECORD_HEAD - 9 + len(payload), cid, seq, t_m, t_m)
            buf[pos : pos + RECORD_HEAD] = np.frombuffer(head, dtype=np.uint8)
            buf[pos + RECORD_HEAD : pos + RECORD_HEAD + len(payload)] = np.frombuffer(
                payload, dtype=np.uint8
            )
            ix[r] = (cid, t_m, nbytes + pos)
            seq_ins[cid] = (seq + 1) & 0xFFFFFFFF
        return seq_ins

    def add_message(self, channel_id: int, t_ns: int, payload: bytes) -> None:
        """Frame one message of its own (no fixed layout): an event, a static transform."""
        seq = self._seq.get(channel_id, 0)
        head = _pack_head(_OP_MESSAGE, RECORD_HEAD - 9 + len(payload), channel_id, seq, t_ns, t_ns)
        size = RECORD_HEAD + len(payload)
        nbytes, nix = self._used
        room, ix = self._room(size, 1)
        room[:RECORD_HEAD] = np.frombuffer(head, dtype=np.uint8)
        room[RECORD_HEAD:] = np.frombuffer(payload, dtype=np.uint8)
        ix[0] = (channel_id, t_ns, nbytes)
        self._used = (nbytes + size, nix + 1)  # the commit
        self._seq[channel_id] = (seq + 1) & 0xFFFFFFFF

    def take(
        self, buffer: np.ndarray | None = None
    ) -> tuple[memoryview, int, int, dict[int, np.ndarray]]:
        """The chunk so far, and start the next one: :meth:`take_records` and its
        :func:`chunk_index`.

        Returns
        -------
        body : memoryview
            Message records in call order (see :meth:`take_records`).
        t0, t1 : int
            Smallest and largest log time.
        index : dict of int to numpy.ndarray
            Per channel id, its messages' (log time, body offset) rows (uint64, (m, 2)), in
            body order.
        """
        body, rows = self.take_records(buffer)
        return (body, *chunk_index(rows))

    def take_records(self, buffer: np.ndarray | None = None) -> tuple[memoryview, np.ndarray]:
        """The chunk's records so far and their index rows (for :func:`chunk_index`); start
        the next chunk.

        Parameters
        ----------
        buffer : numpy.ndarray of uint8, optional
            Where the next chunk's records go (one that an earlier chunk was written out
            of): then ``body`` stays valid while the next chunk is framed, e.g. for a
            writer thread. By default the next chunk reuses this one's buffer.

        Returns
        -------
        body : memoryview
            Message records in call order: a view of the buffer, valid until the next
            call that adds records (write it out first) unless a ``buffer`` was given.
        rows : numpy.ndarray of uint64, shape ``(m, 3)``
            (channel id, log time, body offset) of each record, in body order; the
            chunk's own (the next chunk's go elsewhere).
        """
        (size, nix), self._used = self._used, (0, 0)
        if not nix:
            return memoryview(b""), self._ix[:0].copy()
        body = memoryview(self._buf[:size])  # keeps this buffer alive while it is used
        rows, self._ix = self._ix[:nix], np.empty_like(self._ix)
        if buffer is not None:
            self._buf = buffer
        if self._buf.size > 4 * self._capacity:  # one huge block: do not hold it for good
            self._buf = np.empty(self._capacity, dtype=np.uint8)
            self._ix = np.empty((max(self._capacity // 256, 16), 3), dtype=np.uint64)
        return body, rows


def chunk_index(rows: np.ndarray) -> tuple[int, int, dict[int, np.ndarray]]:
    """Smallest and largest log time of a chunk's records and their index per channel id
    ((log time, body offset) rows, uint64 (m, 2), in body order: a message index record's
    entries as they are on disk), from the rows :meth:`OpenChunk.take_records` gave: a
    compiled call that releases the GIL, work a writer thread can do."""
    if not rows.shape[0]:
        return 0, 0, {}
    t0, t1, entries, groups = _group_index(rows)
    index = {int(c): entries[a : a + m] for c, a, m in groups.tolist()}
    return int(t0), int(t1), index
