"""A block of loop steps' values rows gathered from the loop's own arrays: one compiled call.

The messages of a step are framed from one row of values (:mod:`washout_sim.record._chunk`),
and a step's values come from a handful of the loop's arrays: the aircraft cues, the
cueing algorithm's and the platform stage's output buffers, a few derived columns. Taking
them with numpy is some twenty small calls a block (fancy-index copies per topic, slice
stores into the row, the legs' stroke use and colours), each a microsecond or more of
Python and numpy overhead: about 3 us a loop step on the 2-core VM, more than the framing
itself. :class:`StepGather` says once, per column of the row, which source column (or
constant) it takes; :func:`gather_rows` fills the block's rows in one call, and then the
legs' colours from their stroke use, as :meth:`FoxgloveTemplates.colours` defines them.
Values are copied, not computed, so the row holds the sources' bits (NaN payloads too).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from washout_sim.infra.jit import njit

__all__ = ["MAX_SOURCES", "StepGather", "gather_rows", "leg_use_rows"]


class StepGather:
    """Where each column of a step's values row comes from.

    Parameters
    ----------
    width : int
        Columns of the row.

    Attributes
    ----------
    src, col : numpy.ndarray of intp, shape ``(width,)``
        Source index and its column for each column of the row (``src`` -1: the
        constant in :attr:`const`).
    const : numpy.ndarray of float64, shape ``(width,)``
    use, red, green : numpy.ndarray of uint64
        Columns of the legs' stroke use and of the colours made of it (empty: none).
    """

    __slots__ = ("width", "src", "col", "const", "use", "red", "green", "_set")

    def __init__(self, width: int) -> None:
        self.width = int(width)
        self.src = np.full(self.width, -1, dtype=np.intp)
        self.col = np.zeros(self.width, dtype=np.intp)
        self.const = np.zeros(self.width)
        self.use = self.red = self.green = np.zeros(0, dtype=np.uint64)
        self._set = np.zeros(self.width, dtype=bool)

    def _claim(self, at: int, count: int) -> slice:
        where = slice(at, at + count)
        if at < 0 or at + count > self.width or self._set[where].any():
            raise ValueError(f"columns {at}..{at + count - 1}: out of the row or given twice")
        self._set[where] = True
        return where

    def take(self, at: int, source: int, columns: Sequence[int]) -> None:
        """Columns ``at, at + 1, ...`` take ``columns`` of source ``source``."""
        cols = np.asarray(columns, dtype=np.intp).reshape(-1)
        if source < 0 or (cols < 0).any():
            raise ValueError(f"source {source}, columns {cols.tolist()}: must be >= 0")
        where = self._claim(at, cols.size)
        self.src[where], self.col[where] = source, cols

    def fix(self, at: int, values) -> None:
        """Columns ``at, at + 1, ...`` hold ``values`` at every step."""
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        self.const[self._claim(at, v.size)] = v

    def colours(self, use: Sequence[int], red: Sequence[int], green: Sequence[int]) -> None:
        """Columns ``red`` and ``green`` are the legs' colours made of columns ``use``."""
        use, red, green = (np.asarray(c, dtype=np.intp).reshape(-1) for c in (use, red, green))
        if not use.size == red.size == green.size:
            raise ValueError("one red and one green column per use column")
        for c in (red, green):
            for k in c.tolist():
                self._claim(k, 1)
        self.use, self.red, self.green = (c.astype(np.uint64) for c in (use, red, green))

    def check(self, sources: Sequence[np.ndarray]) -> None:
        """Raise ``ValueError`` unless every column is given and ``sources`` has them."""
        if not self._set.all():
            raise ValueError(f"columns {np.flatnonzero(~self._set).tolist()} are not given")
        if len(sources) > MAX_SOURCES or self.src.max() >= len(sources):
            raise ValueError(f"sources {self.src.max() + 1} of {len(sources)} (<= {MAX_SOURCES})")
        for s in range(len(sources)):
            cols = self.col[self.src == s]
            if cols.size and cols.max() >= sources[s].shape[1]:
                raise ValueError(f"source {s}: column {cols.max()} of {sources[s].shape[1]}")

    def segments(self) -> np.ndarray:
        """The row as runs of columns taken in one go: (first column, source (MAX_SOURCES
        for the constants), its first column, count) per run, uint64 (n, 4)."""
        src = np.where(self.src < 0, MAX_SOURCES, self.src)
        col = np.where(self.src < 0, np.arange(self.width), self.col)
        runs, j = [], 0
        while j < self.width:
            k = j + 1
            while k < self.width and src[k] == src[j] and col[k] == col[j] + (k - j):
                k += 1
            runs.append((j, src[j], col[j], k - j))
            j = k
        return np.array(runs, dtype=np.uint64).reshape(-1, 4)


#: Sources :func:`gather_rows` takes (the recorder's: aircraft, algorithm, platform,
#: derived columns).
MAX_SOURCES = 4
_U = np.uint64
_U0, _U1, _U2, _U3 = (_U(v) for v in range(4))


@njit
def gather_rows(values, s0, s1, s2, s3, runs, const, use, red, green):
    """Fill ``values`` (n, width) from the sources ``s0`` .. ``s3`` ((n, w) float64, C
    order) and ``const`` by the ``runs`` of :meth:`StepGather.segments`, then the colours:
    red = the stroke use clipped to [0, 1] (a NaN use is red), green = 1 - red, as
    ``np.clip`` and ``np.subtract`` give them. Indices are uint64: signed ones would cost a
    negative-index check per value."""
    n = _U(values.shape[0])
    for q in range(runs.shape[0]):
        d, s, c, m = runs[q, 0], runs[q, 1], runs[q, 2], runs[q, 3]
        if s > _U3:
            for i in range(n):
                for k in range(m):
                    values[i, d + k] = const[c + k]
            continue
        a = s0 if s == _U0 else s1 if s == _U1 else s2 if s == _U2 else s3
        for i in range(n):
            for k in range(m):
                values[i, d + k] = a[i, c + k]
    for i in range(n):
        for k in range(use.shape[0]):
            u = values[i, use[k]]
            if u != u:
                r = 1.0
            else:  # np.clip: max(u, 0) then min(., 1), +0.0 for a -0.0
                r = u if u > 0.0 else 0.0
                r = r if r < 1.0 else 1.0
            values[i, red[k]] = r
            values[i, green[k]] = 1.0 - r


@njit
def leg_use_rows(out, rows, columns, min_length, max_length):
    """:func:`washout_sim.record.geometry.leg_use` of the lengths ``rows[:, columns]`` into
    ``out`` (n, 6), the same bits: ``1 - min(L - L_min, L_max - L) / (stroke / 2)`` clipped
    to [0, 1], 1 for a non-finite length."""
    minus_half = -0.5 * (max_length - min_length)
    for i in range(out.shape[0]):
        for k in range(columns.shape[0]):
            L = rows[i, columns[k]]
            a = L - min_length
            b = max_length - L
            u = (a if a < b else b) / minus_half + 1.0  # NaN in, NaN here
            u = u if u < 1.0 else 1.0  # np.fmin(u, 1): 1 for a NaN
            out[i, k] = u if u > 0.0 else 0.0
