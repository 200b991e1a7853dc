"""The reader's inner loop: one compiled pass over a decompressed chunk's message records.

A chunk of a recording is some 500 message records (eight topics, sixty loop steps), and a
60 s run has 120 chunks. Walked in Python, record by record or in numpy operations per
repeating group, they cost about 20 ms of a 35 ms read (issue 30): a few microseconds of
interpreter or numpy call per record or group. :func:`scan_messages` does the same walk
compiled -- each record's opcode, length and channel, each wanted message's log time and
payload bytes copied out -- in about a microsecond per chunk plus the copy. It reads
bytes and writes bytes, so it gives the same bits as the interpreted code
(``NUMBA_DISABLE_JIT=1``, where :data:`COMPILED` is False and the reader walks in Python
instead, which is faster than this kernel interpreted).
"""

from __future__ import annotations

import numba
import numpy as np

from washout_sim.infra.jit import njit

__all__ = ["COMPILED", "CHANNELS", "scan_messages"]

#: Whether :func:`scan_messages` is compiled (not with ``NUMBA_DISABLE_JIT=1``).
COMPILED = not numba.config.DISABLE_JIT
#: Channel ids there can be (uint16): the length of ``scan_messages``' slot map.
CHANNELS = 1 << 16

# Every index and number is uint64, as in the writer's kernel (washout_sim.record._chunk):
# signed indices cost a negative-index check per byte. Offsets in a message record:
# opcode (1), record length (8), channel id (2), sequence (4), log time (8), publish time (8).
_U = np.uint64
_U0, _U1, _U8, _U9 = _U(0), _U(1), _U(8), _U(9)
_LENGTH_AT, _CHANNEL_AT, _LOG_AT = _U(1), _U(9), _U(15)
_FIELDS = _U(22)  # the fixed fields after the record length: the payload follows
_HEAD = _U(31)  # opcode, length and the fixed fields
_OP_MESSAGE = 0x05


@njit
def _u64(data, at):
    """The little-endian uint64 at ``data[at:at + 8]``."""
    v = _U0
    for k in range(8):
        v |= _U(data[at + _U(k)]) << (_U8 * _U(k))
    return v


@njit
def scan_messages(data, start, slot_of, counts, sizes, stamps, payload, ends):
    """Walk the message records of ``data`` from ``start`` to its end, copying out those of
    the wanted channels, slot after slot.

    Parameters
    ----------
    data : numpy.ndarray of uint8, shape ``(n,)``
        A decompressed chunk.
    start : int
        Offset of its first message record (after the schema and channel records that
        may open it).
    slot_of : numpy.ndarray of int64, shape ``(CHANNELS,)``
        Slot of each channel id's messages, ``-1`` to drop them; slots are
        ``0 .. len(counts) - 1``.
    counts, sizes : numpy.ndarray of int64, shape ``(slots,)``
        Filled: the messages kept per slot, and their payload size if they all have one
        (else -1).
    stamps : numpy.ndarray of uint64
        Filled: log times of the messages kept, slot 0's in file order, then slot 1's...
        At least ``(n - start) // 31`` long (a record has at least 31 bytes).
    payload : numpy.ndarray of uint8
        Filled: their payloads, end to end, in that order; at least ``n - start`` long.
    ends : numpy.ndarray of int64
        Filled: where each payload ends in ``payload``; as long as ``stamps``.

    Returns
    -------
    bool
        False (the outputs then mean nothing) unless the records from ``start`` on are all
        message records of at least the fixed fields that lie end to end to ``data``'s
        end: a walk in Python then reads the chunk and says what is wrong with it.

    Only scalars come back: returning arrays costs a Python object's unpickling per array
    and call (numba's boxing), more than the walk itself.
    """
    n = _U(data.shape[0])
    n_slots = counts.shape[0]
    nbytes = np.zeros(n_slots, np.int64)
    counts[:] = 0
    sizes[:] = -2  # -2: no message yet
    # pass 1: check the walk, count what each slot gets
    pos = _U(start)
    while pos < n:
        if n - pos < _HEAD or data[pos] != _OP_MESSAGE:
            return False
        length = _u64(data, pos + _LENGTH_AT)
        if length < _FIELDS or length > n - pos - _U9:
            return False
        cid = _U(data[pos + _CHANNEL_AT]) | (_U(data[pos + _CHANNEL_AT + _U1]) << _U8)
        s = slot_of[cid]
        if s >= 0:
            size = np.int64(length - _FIELDS)
            counts[s] += 1
            nbytes[s] += size
            if sizes[s] == -2:
                sizes[s] = size
            elif sizes[s] != size:
                sizes[s] = -1
        pos += _U9 + length
    # pass 2: copy them out, slot after slot
    first = np.zeros(n_slots, np.int64)  # each slot's next message
    at = np.zeros(n_slots, np.int64)  # each slot's next payload byte
    for s in range(1, n_slots):
        first[s] = first[s - 1] + counts[s - 1]
        at[s] = at[s - 1] + nbytes[s - 1]
    if n_slots and (
        first[n_slots - 1] + counts[n_slots - 1] > stamps.shape[0]
        or first[n_slots - 1] + counts[n_slots - 1] > ends.shape[0]
        or at[n_slots - 1] + nbytes[n_slots - 1] > payload.shape[0]
    ):
        return False
    pos = _U(start)
    while pos < n:
        length = _u64(data, pos + _LENGTH_AT)
        cid = _U(data[pos + _CHANNEL_AT]) | (_U(data[pos + _CHANNEL_AT + _U1]) << _U8)
        s = slot_of[cid]
        if s >= 0:
            i = first[s]
            stamps[i] = _u64(data, pos + _LOG_AT)
            a = _U(at[s])
            src = pos + _HEAD
            size = length - _FIELDS
            for k in range(size):
                payload[a + _U(k)] = data[src + _U(k)]
            at[s] += np.int64(size)
            ends[i] = at[s]
            first[s] = i + 1
        pos += _U9 + length
    for s in range(n_slots):
        if sizes[s] == -2:
            sizes[s] = 0
    return True
