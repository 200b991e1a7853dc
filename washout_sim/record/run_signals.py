"""One way to read a run's recording into signals: by name, on the steps every topic has.

The metrics (:func:`washout_sim.metrics.recording.recording_metrics`), the viewer
(:mod:`washout_sim.record.viewer`) and the figures (:mod:`washout_sim.metrics.figures`)
all read a ``fly``, ``replay`` or ``live`` recording through :func:`read_run_signals`:
each names the signals it needs from :data:`SIGNALS` (each written once here, by the
contract's topic names, :mod:`washout_sim.record.contract`), only those fields are decoded
(bounded memory), and every signal is cut to the steps all the topics read have. A
signal an algorithm or an input may lack (:data:`OPTIONAL`: no tilt coordination, no
altitude) is simply absent; :meth:`RunSignals.or_nan` gives it as NaN, what the metrics
and the views show as missing.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .contract import TOPIC_ACTUATORS, TOPIC_AIRCRAFT, TOPIC_CAB, TOPIC_COMMAND, TOPIC_POSE

if TYPE_CHECKING:  # the reader imports mcap: only when a recording is read
    from .reader import Recording

__all__ = [
    "CUE_SIGNALS",
    "OPTIONAL",
    "SIGNALS",
    "RunSignals",
    "fields_of",
    "read_run_signals",
    "tilt_rate_limit_rad_s",
]

#: Signal name -> ``(topic, topic field, width)``; a width of 0 is a scalar per step.
SIGNALS: dict[str, tuple[str, str, int]] = {
    "f_aircraft": (TOPIC_AIRCRAFT, "specific_force", 3),
    "w_aircraft": (TOPIC_AIRCRAFT, "angular_velocity", 3),
    "altitude_m": (TOPIC_AIRCRAFT, "altitude_m", 0),
    "f_cab": (TOPIC_CAB, "specific_force", 3),
    "w_cab": (TOPIC_CAB, "angular_velocity", 3),
    "command_position": (TOPIC_COMMAND, "position", 3),
    "command_acceleration": (TOPIC_COMMAND, "acceleration", 3),
    "command_attitude": (TOPIC_COMMAND, "attitude", 3),
    "command_attitude_rate": (TOPIC_COMMAND, "attitude_rate", 3),
    "tilt": (TOPIC_COMMAND, "tilt", 2),
    "tilt_rate": (TOPIC_COMMAND, "tilt_rate", 2),
    "leg_length": (TOPIC_ACTUATORS, "length", 6),
    "leg_velocity": (TOPIC_ACTUATORS, "velocity", 6),
    "leg_acceleration": (TOPIC_ACTUATORS, "acceleration", 6),
    "pose_position": (TOPIC_POSE, "position", 3),
    "pose_attitude": (TOPIC_POSE, "attitude", 3),
    "fk_residual": (TOPIC_POSE, "fk_residual_m", 0),
}

#: The cue signals every reader of a run wants: aircraft and cab cues, the command's tilt.
CUE_SIGNALS = ("f_aircraft", "w_aircraft", "f_cab", "w_cab", "tilt", "tilt_rate")

#: Signals a run may lack: what the cueing interface does not require of an algorithm
#: (only ``position`` and ``attitude``), and what not every input has (altitude).
OPTIONAL = frozenset(
    {"altitude_m", "command_acceleration", "command_attitude_rate", "tilt", "tilt_rate"}
)


def tilt_rate_limit_rad_s(rec: Recording) -> float:
    """A run's tilt-rate limit, rad/s (0: none), from its ``run`` metadata.

    Any algorithm's ``tilt_rate_limit_rad_s``; in a recording made before that key, the
    classical washout's ``washout.tilt.rate_limit_deg_s``; else 0.

    Raises
    ------
    RecordingError
        The value is not a finite number.
    """
    if "tilt_rate_limit_rad_s" in rec.metadata.get("run", {}):
        return rec.run_number("tilt_rate_limit_rad_s")
    return math.radians(rec.run_number("washout.tilt.rate_limit_deg_s", 0.0))


def fields_of(names: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """The topic fields that hold the signals ``names``, by topic (an optional field ends
    in ``?``: :func:`~washout_sim.record.reader.read_signal_fields` reads it if present)."""
    fields: dict[str, tuple[str, ...]] = {}
    for name in names:
        topic, field, _ = SIGNALS[name]
        fields[topic] = (*fields.get(topic, ()), field + "?" if name in OPTIONAL else field)
    return fields


@dataclass(frozen=True, eq=False)
class RunSignals:
    """A run's signals by name (:data:`SIGNALS`), on the steps every topic read has.

    Attributes
    ----------
    path : pathlib.Path
    recording : Recording
        The recording read (metadata, events, the topics' full columns).
    t_ns : numpy.ndarray of int, shape ``(n,)``
        Log times of the steps kept, ns.
    signals : Mapping of str to numpy.ndarray
        Each signal read, ``(n, width)`` (``(n,)`` for a scalar); an optional one the run
        lacks is absent.
    """

    path: Path
    recording: Recording
    t_ns: np.ndarray
    signals: Mapping[str, np.ndarray]

    @property
    def n(self) -> int:
        """Steps."""
        return int(self.t_ns.size)

    @property
    def t(self) -> np.ndarray:
        """Log times, s."""
        return self.t_ns / 1e9

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def __contains__(self, name: str) -> bool:
        return name in self.signals

    def get(self, name: str) -> np.ndarray | None:
        """The signal, or None when the run lacks it."""
        return self.signals.get(name)

    def or_nan(self, name: str) -> np.ndarray:
        """The signal, or NaN of its shape when the run lacks it."""
        if name in self.signals:
            return self.signals[name]
        width = SIGNALS[name][2]
        return np.full((self.n, width) if width else self.n, np.nan)

    @property
    def events(self) -> list:
        """The run's events (``t_s``, ``kind``, ``detail``)."""
        return self.recording.events

    @property
    def scenario(self) -> str:
        """The scenario's name from the ``run`` metadata (the file's stem if absent)."""
        return self.recording.run_string("scenario", "") or self.path.stem

    @property
    def tilt_rate_limit_rad_s(self) -> float:
        """The run's tilt-rate limit, rad/s (:func:`tilt_rate_limit_rad_s`)."""
        return tilt_rate_limit_rad_s(self.recording)


def read_run_signals(
    path: str | os.PathLike, names: Sequence[str], *, need_run: bool = True
) -> RunSignals:
    """Read the signals ``names`` of a run's recording (only their fields are decoded).

    Parameters
    ----------
    path : path-like
    names : sequence of str
        Keys of :data:`SIGNALS`.
    need_run : bool, optional
        Whether the ``run`` metadata record is required.

    Returns
    -------
    RunSignals
        Cut to the steps every topic read has: the first ``n`` when the topics share their
        log times (a recording of ours, killed or not), else the times common to all.

    Raises
    ------
    RecordingError
        Unreadable, not a run of ours, a topic or a required field missing (it is a
        :class:`~washout_sim.infra.config_error.ConfigError`).
    """
    from .reader import read_run

    fields = fields_of(names)
    rec = read_run(path, tuple(fields), need_run=need_run, fields=fields)
    times = [rec.log_time_ns[topic] for topic in fields]
    n = min(t.size for t in times)
    if all(np.array_equal(t[:n], times[0][:n]) for t in times):
        t_ns, rows = times[0][:n], {topic: slice(0, n) for topic in fields}
    else:
        t_ns = times[0]
        for t in times[1:]:
            t_ns = np.intersect1d(t_ns, t)
        rows = {
            topic: np.intersect1d(rec.log_time_ns[topic], t_ns, return_indices=True)[1]
            for topic in fields
        }
    signals = {}
    for name in names:
        topic, field, _ = SIGNALS[name]
        col = rec.signals[topic].get(field)
        if col is not None:
            signals[name] = col[rows[topic]]
    return RunSignals(path=Path(path), recording=rec, t_ns=t_ns, signals=signals)
