"""A recording's decoded content as digests: what a regression check compares.

Two recordings have equal digests when every signal topic has the same messages (log
times and every field's values, bit for bit, NaN included) and ``/events`` the same
events in the same order -- whatever the file's framing, chunking or compression. A
refactoring that must not change the product compares the digests of recordings made
before and after it (``tests/test_recording_digests.py``).
"""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np

from washout_sim.record.reader import read_recording

__all__ = ["recording_digest"]


def _sha(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:20]


def recording_digest(path: str | os.PathLike) -> dict:
    """Digests of a recording's decoded signals and events.

    Parameters
    ----------
    path : path-like
        An MCAP recording of a washout-sim run.

    Returns
    -------
    dict
        ``{"signals": {topic: {"messages": n, "log_time": sha, field: sha, ...}},
        "events": sha, "n_events": n}``; sha is a hex SHA-256 prefix of the decoded values.
    """
    rec = read_recording(path)
    signals = {}
    for topic in sorted(rec.signals):
        t = rec.log_time_ns[topic]
        entry: dict = {"messages": int(t.size), "log_time": _sha(t)}
        for name in sorted(rec.signals[topic]):
            entry[name] = _sha(np.asarray(rec.signals[topic][name], dtype=np.float64))
        signals[topic] = entry
    events = json.dumps(rec.events, sort_keys=True, allow_nan=True)
    return {
        "signals": signals,
        "events": hashlib.sha256(events.encode()).hexdigest()[:20],
        "n_events": len(rec.events),
    }
