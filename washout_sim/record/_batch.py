"""Per-chunk message batch: cheap appends per message, vectorised framing per chunk.

Each recorded call appends its values (as raw float64 bytes) to its *source* and one entry per
message to the batch's call-order lists; nothing is encoded then. When the chunk is closed,
:meth:`Batch.build` turns every source into numpy arrays, fills the fixed-size message
records of each *kind* (one kind = one channel fed from one source through one template) with
a few vectorised assignments, assigns sequence numbers per channel, and places the records
into the chunk body in call order (runs of equally spaced records are written through one
strided view). Messages without a fixed layout (``/events``, static transforms) are *raw*:
their data is kept as bytes and framed one by one.

When a chunk has the same sequence of fixed-size messages as the previous one (the normal
case: the same topics every loop step), its records are filled in place in the previous
chunk's body buffer, whose constant bytes are already there; raw messages on channels of
their own are then spliced in between.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.lib.stride_tricks import as_strided

from ._mcap_file import MESSAGE_HEAD, message_record_dtype
from .protowire import Wire

__all__ = ["Batch", "Source"]

_HEAD = MESSAGE_HEAD.size
_pack_head = MESSAGE_HEAD.pack
_OP_MESSAGE = 0x05


class Source:
    """Values of one kind of call, ``width`` float64 per call, appended as bytes.

    Attributes
    ----------
    width : int
    data : list of bytes
        One ``8 * width``-byte entry per call since the last chunk.
    """

    __slots__ = ("width", "nbytes", "data")

    def __init__(self, width: int):
        self.width = int(width)
        self.nbytes = 8 * self.width
        self.data: list[bytes] = []

    def take(self) -> np.ndarray:
        """The calls' values, shape (n, width), and reset."""
        v = np.frombuffer(b"".join(self.data), dtype=np.float64).reshape(-1, self.width)
        self.data.clear()  # in place: callers hold the list
        return v


class _Kind:
    __slots__ = ("cid", "source", "fill", "dtype", "template", "size")

    def __init__(self, cid, source, fill, wire: Wire | None):
        self.cid = cid
        self.source = source
        self.fill = fill
        if wire is None:  # raw
            self.dtype = None
            self.template = None
            self.size = 0
        else:
            self.dtype, head = message_record_dtype(cid, wire.dtype(prefix=_HEAD))
            self.template = np.frombuffer(head + bytes(wire.data), dtype=np.uint8)
            self.size = self.dtype.itemsize


def _place(body: np.ndarray, offs: np.ndarray, rows: np.ndarray) -> None:
    """Copy ``rows`` (n, R) to ``body[offs[i]:offs[i] + R]``, runs of equal stride at once."""
    n, size = rows.shape
    d = np.diff(offs)
    cuts = np.flatnonzero(d[1:] != d[:-1]) + 1 if n > 2 else np.arange(1, n)
    start = 0
    for stop in (*cuts.tolist(), n):
        o = int(offs[start])
        m = stop - start
        stride = int(d[start]) if m > 1 else size
        view = as_strided(body[o:], shape=(m, size), strides=(stride, 1), writeable=True)
        view[:] = rows[start:stop]
        start = stop


class Batch:
    """Messages of the open chunk, in call order.

    The hot path appends to :attr:`order` (kind ids), :attr:`times` (log times) and a
    source's ``data`` (or :attr:`raw` for raw kinds), and adds the record size to
    :attr:`nbytes`. :meth:`build` empties these lists in place.
    """

    def __init__(self) -> None:
        self._kinds: list[_Kind] = []
        self._seq: dict[int, int] = {}
        self.order: list[int] = []
        self.times: list[int] = []
        self.raw: list[bytes] = []
        self.nbytes = 0
        self._pattern: _Pattern | None = None
        self._is_raw: list[bool] = []  # per kind
        self._raw_only: list[bool] = []  # per kind: raw on a channel without fixed kinds

    def add_kind(
        self,
        cid: int,
        source: Source | None = None,
        wire: Wire | None = None,
        fill: Callable[[np.ndarray, np.ndarray, np.ndarray], None] | None = None,
    ) -> tuple[int, int]:
        """Register a message kind; returns (kind id, record size in bytes, 0 if raw).

        ``fill(rec, values, t_ns)`` writes the slots of records ``rec`` (n,) from the source's
        values (n, width) and log times (n,) uint64. Without ``wire`` the kind is raw.
        """
        kind = _Kind(cid, source, fill, wire)
        self._kinds.append(kind)
        self._is_raw.append(wire is None)
        self._seq.setdefault(cid, 0)
        fixed_cids = {k.cid for k in self._kinds if k.dtype is not None}
        self._raw_only = [k.dtype is None and k.cid not in fixed_cids for k in self._kinds]
        return len(self._kinds) - 1, kind.size

    def __len__(self) -> int:
        return len(self.order)

    def build(self) -> tuple[np.ndarray, int, int, dict[int, tuple[np.ndarray, np.ndarray]]]:
        """Frame the batch and reset it.

        Returns
        -------
        body : numpy.ndarray of uint8
            Message records in call order. Valid until the next call (the buffer of a
            repeated layout is reused).
        t0, t1 : int
            Smallest and largest log time.
        index : dict of int to (numpy.ndarray, numpy.ndarray)
            Per channel id, uint64 log times and body offsets of its messages, in body order.
        """
        times = np.array(self.times, dtype=np.uint64)
        raw = list(self.raw)
        order = self.order
        raw_pos = None
        if raw:
            # Raw messages on channels of their own (``/events``) are spliced in between
            # the fixed records; a channel with both kinds takes the general path.
            is_raw = self._is_raw
            raw_pos = [i for i, k in enumerate(order) if is_raw[k]]
            if all(self._raw_only[order[i]] for i in raw_pos):
                keep = np.ones(len(order), dtype=bool)
                keep[raw_pos] = False
                order = [k for k in order if not is_raw[k]]
            else:
                raw_pos = None
        pat = self._pattern
        if order and (raw_pos is not None or not raw):
            if pat is None or pat.order != order:
                pat = _Pattern.make(self._kinds, order)
                if pat is not None:
                    self._pattern = pat
        else:
            pat = None
        if pat is None:
            out = self._build_general(np.array(self.order, dtype=np.intp), times, raw)
        elif raw_pos is None:
            out = self._build_fast(pat, times)
        else:
            out = self._splice(self._build_fast(pat, times[keep]), pat, raw_pos, times, raw)
        for lst in (self.order, self.times, self.raw):
            lst.clear()  # in place: the recorder's hot path holds these lists
        self.nbytes = 0
        return out

    def _splice(self, fixed, pat: _Pattern, raw_pos: list[int], times: np.ndarray, raw):
        """Insert raw records into a fast-path body, before the fixed record that followed
        each in call order, and shift the index offsets accordingly."""
        body, t0, t1, index = fixed
        kinds = self._kinds
        order = self.order
        cuts, recs, raw_index = [], [], {}
        for j, (p, data) in enumerate(zip(raw_pos, raw, strict=True)):
            cid = kinds[order[p]].cid
            seq = self._seq[cid]
            self._seq[cid] = (seq + 1) & 0xFFFFFFFF
            t = int(times[p])
            cuts.append(int(pat.starts[p - j]))  # fixed records before it: p - j
            recs.append(_pack_head(_OP_MESSAGE, _HEAD - 9 + len(data), cid, seq, t, t) + data)
            raw_index.setdefault(cid, []).append((t, j))
        sizes = np.array([len(r) for r in recs], dtype=np.uint64)
        shift = np.concatenate(([0], np.cumsum(sizes))).astype(np.uint64)
        cut_arr = np.array(cuts, dtype=np.uint64)
        parts = []
        prev = 0
        for c, r in zip(cuts, recs, strict=True):
            parts += (body[prev:c].tobytes(), r)
            prev = c
        parts.append(body[prev:].tobytes())
        for cid, (t, offs) in index.items():
            index[cid] = (t, offs + shift[np.searchsorted(cut_arr, offs, side="right")])
        for cid, entries in raw_index.items():
            t = np.array([e[0] for e in entries], dtype=np.uint64)
            j = np.array([e[1] for e in entries], dtype=np.intp)
            index[cid] = (t, cut_arr[j] + shift[j])
        out = np.frombuffer(b"".join(parts), dtype=np.uint8)
        return out, int(times.min()), int(times.max()), index

    def _sources(self, kinds) -> dict[int, np.ndarray]:
        values = {}
        for kind in kinds:
            src = kind.source
            if src is not None and id(src) not in values:
                values[id(src)] = src.take()
        return values

    def _build_fast(self, pat: _Pattern, times: np.ndarray):
        """A chunk with the same call sequence as the last one: fill the records in place."""
        values = self._sources([k for k, _, _, _ in pat.kinds])
        for cid, n in pat.counts.items():
            pat.seq0[cid] = self._seq[cid]
            self._seq[cid] = (self._seq[cid] + n) & 0xFFFFFFFF
        for kind, pos, rank, rec in pat.kinds:
            t = times[pos]
            rec["_seq"] = (rank + np.uint64(pat.seq0[kind.cid])) & np.uint64(0xFFFFFFFF)
            rec["_log"] = t
            rec["_pub"] = t
            kind.fill(rec, values[id(kind.source)], t)
        index = {cid: (times[pos], offs) for cid, (pos, offs) in pat.index.items()}
        return pat.body, int(times.min()), int(times.max()), index

    def _build_general(self, order: np.ndarray, times: np.ndarray, raw: list[bytes]):
        kinds = self._kinds
        sizes = np.array([k.size for k in kinds], dtype=np.int64)[order]
        raw_kind = np.array([k.dtype is None for k in kinds])[order]
        raw_pos = np.flatnonzero(raw_kind) if raw else np.empty(0, np.intp)
        if raw:
            sizes[raw_pos] = [_HEAD + len(d) for d in raw]
        ends = np.cumsum(sizes)
        offs = (ends - sizes).astype(np.uint64)
        body = np.empty(int(ends[-1]), dtype=np.uint8)
        # sequence numbers and index entries per channel, in call order
        cids = np.array([k.cid for k in kinds], dtype=np.int64)[order]
        seq = np.empty(order.size, dtype=np.uint32)
        index = {}
        for cid in np.unique(cids).tolist():
            pos = np.flatnonzero(cids == cid)
            s0 = self._seq[cid]
            seq[pos] = (np.arange(s0, s0 + pos.size, dtype=np.uint64) & 0xFFFFFFFF).astype(
                np.uint32
            )
            self._seq[cid] = (s0 + pos.size) & 0xFFFFFFFF
            index[cid] = (times[pos], offs[pos])
        present = [kinds[k] for k in np.unique(order).tolist()]
        values = self._sources(present)
        for kind in present:
            if kind.dtype is None:
                continue
            pos = np.flatnonzero(order == kinds.index(kind))
            v = values[id(kind.source)]
            if v.shape[0] != pos.size:
                raise RuntimeError("source and message counts differ")  # a recorder bug
            rec = np.empty(pos.size, dtype=kind.dtype)
            rows = rec.view(np.uint8).reshape(pos.size, kind.size)
            rows[:] = kind.template
            t = times[pos]
            rec["_seq"] = seq[pos]
            rec["_log"] = t
            rec["_pub"] = t
            kind.fill(rec, v, t)
            _place(body, offs[pos], rows)
        for p, data in zip(raw_pos.tolist(), raw, strict=True):
            o = int(offs[p])
            t = int(times[p])
            head = _pack_head(_OP_MESSAGE, _HEAD - 9 + len(data), kinds[order[p]].cid, seq[p], t, t)
            body[o : o + _HEAD] = np.frombuffer(head, np.uint8)
            body[o + _HEAD : o + _HEAD + len(data)] = np.frombuffer(data, np.uint8)
        return body, int(times.min()), int(times.max()), index


class _Pattern:
    """Layout of a chunk of fixed-size messages: a body buffer with the constant bytes in place
    and, per kind, a strided record view into it (kinds whose records are equally spaced)."""

    __slots__ = ("order", "body", "starts", "kinds", "index", "counts", "seq0")

    @classmethod
    def make(cls, kinds: list[_Kind], order_list: list[int]) -> _Pattern | None:
        order = np.array(order_list, dtype=np.intp)
        sizes = np.array([k.size for k in kinds], dtype=np.int64)[order]
        ends = np.cumsum(sizes)
        offs = ends - sizes
        body = np.empty(int(ends[-1]), dtype=np.uint8)
        pat = cls()
        pat.order = list(order_list)
        pat.body = body
        pat.starts = np.concatenate((offs, ends[-1:]))  # record i's offset; the end last
        pat.kinds = []
        pat.index = {}
        pat.counts = {}
        pat.seq0 = {}
        ranks: dict[int, int] = {}
        for kid in np.unique(order).tolist():
            kind = kinds[kid]
            pos = np.flatnonzero(order == kid)
            o = offs[pos]
            d = np.diff(o)
            if d.size and (d != d[0]).any():
                return None  # not equally spaced: no single view
            stride = int(d[0]) if d.size else kind.size
            rec = np.ndarray(
                shape=(pos.size,),
                dtype=kind.dtype,
                buffer=body,
                offset=int(o[0]),
                strides=(stride,),
            )
            rows = as_strided(
                body[int(o[0]) :], shape=(pos.size, kind.size), strides=(stride, 1), writeable=True
            )
            rows[:] = kind.template
            pat.kinds.append((kind, pos, None, rec))
        cids = np.array([k.cid for k in kinds], dtype=np.int64)[order]
        for cid in np.unique(cids).tolist():
            pos = np.flatnonzero(cids == cid)
            pat.index[cid] = (pos, offs[pos].astype(np.uint64))
            pat.counts[cid] = pos.size
            ranks[cid] = pos
        # rank of each message of a kind among its channel's messages (its sequence offset)
        final = []
        for kind, pos, _, rec in pat.kinds:
            rank = np.searchsorted(ranks[kind.cid], pos).astype(np.uint64)
            final.append((kind, pos, rank, rec))
        pat.kinds = final
        return pat
