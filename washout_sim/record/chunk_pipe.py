"""The chunks of a recording, compressed and written by a thread of their own.

A closed chunk (:meth:`OpenChunk.take_records`) is most of a recording's cost per loop step in
bytes that need no Python: compressing it (zstd), its CRC and the write are C calls that
release the GIL, ~3.8 of the ~11 us a step the recorder cost in the loop's thread on the
2-core VM (``benchmarks``: ``mcap_us_per_step``), and its message index (a compiled call that
releases the GIL) needs only the chunk's index rows. :class:`ChunkPipe` hands them to one
writer thread, in order, through a bounded queue, so the loop frames the next block while
the last one is compressed on the other core. The file is the same, byte for byte: the
thread writes each chunk as :meth:`McapFile.write_chunk` always did, in the order closed.

What the loop's side keeps: one chunk at a time is in the thread (a chunk is handed over
once the one before is written: compressing one takes a fraction of the time the loop
takes to frame the next, so the loop does not wait unless the disk is slow, and then it
waits for the disk as it did), so a killed process loses at most the open chunk and the
one being written (``flush_interval_s`` of simulation time each, the second only for the
milliseconds its write takes); the chunk buffers rotate (a chunk's buffer comes back once
written, for a later chunk: no fresh pages every chunk); a write that fails (a full disk)
is raised in the loop's thread at its next chunk or at :meth:`ChunkPipe.finish` as the
``OSError`` it was, and nothing is written after it.
The thread is the only writer of the file while it runs; the summary is written after
:meth:`finish` has joined it. A Ctrl-C cannot cut a chunk in half: signals reach the
main thread only.
"""

from __future__ import annotations

import queue
import threading

import numpy as np

from ._chunk import chunk_index
from ._mcap_file import McapFile

__all__ = ["ChunkPipe"]


class ChunkPipe:
    """One writer thread for the chunks of ``mcap`` (see the module docstring).

    Parameters
    ----------
    mcap : McapFile
        Written by the thread only, from the first :meth:`put` to :meth:`finish`.
    """

    def __init__(self, mcap: McapFile) -> None:
        self._mcap = mcap
        self._todo: queue.Queue = queue.Queue()
        self._free: queue.SimpleQueue = queue.SimpleQueue()
        self._error: Exception | None = None
        self._thread: threading.Thread | None = None

    def buffer(self) -> np.ndarray | None:
        """A chunk buffer the thread is done with, or None (none free yet)."""
        try:
            return self._free.get_nowait()
        except queue.Empty:
            return None

    def put(self, prefix: bytes, body, rows: np.ndarray, buffer) -> None:
        """Index and write a chunk in the thread: ``body`` and ``rows`` from
        :meth:`OpenChunk.take_records` (indexed by :func:`chunk_index`), ``prefix`` from
        :meth:`McapFile.take_prefix`; ``buffer`` holds ``body`` and comes back through
        :meth:`buffer` once written.

        Raises
        ------
        OSError
            A write of an earlier chunk failed (this one is not written).
        """
        self._todo.join()  # the chunk before is on its way to the disk (see the module)
        self.check()
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="mcap-chunks", daemon=True)
            self._thread.start()
        self._todo.put((prefix, body, rows, buffer))

    def check(self) -> None:
        """Raise the exception of a failed write (an ``OSError``: a full disk), if one
        failed."""
        if self._error is not None:
            raise self._error

    def finish(self) -> None:
        """Wait until every chunk put is written; then the file is the caller's again.

        Raises
        ------
        OSError
            If a write failed.
        """
        if self._thread is not None:
            self._todo.put(None)
            self._thread.join()
            self._thread = None
        self.check()

    def _run(self) -> None:
        mcap, todo = self._mcap, self._todo
        while (item := todo.get()) is not None:
            prefix, body, rows, buffer = item
            if self._error is None:  # after a failed write, nothing more
                try:
                    mcap.write_chunk(body, *chunk_index(rows), prefix=prefix)
                    mcap.flush()
                except Exception as exc:  # noqa: BLE001 (raised in the loop's thread)
                    self._error = exc
            del body, item
            self._free.put(buffer)
            todo.task_done()
        todo.task_done()  # the end mark: a later put's join does not wait for it
