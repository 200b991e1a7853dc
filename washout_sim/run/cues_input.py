"""Aircraft cues from outside a flight: our own recordings, or CSV logged by other simulators.

CSV format (documented in the README; example: ``aircraft_scenarios/example-cues.csv``)::

    # comment lines start with '#'
    t,f_x,f_y,f_z,p,q,r,roll,pitch,yaw
    0.000,0.0,0.0,-9.80665,0.0,0.0,0.0,0.0,0.0,0.0
    ...

``t`` in s (finite, strictly increasing), ``f_*`` specific force in m/s^2 (body FRD,
f = a - g), ``p, q, r`` body rates in rad/s, optional ``roll, pitch, yaw`` in rad (all three
or none). Column order is free; other columns are ignored with a warning. Irregular or
other-rate sampling is resampled linearly to the loop rate, on the grid ``t[0] + k / rate``
up to the last sample. Empty cells, ``nan`` and ``inf`` are kept as non-finite: a replay
treats them as a fault of the host and parks the platform.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washout_sim.infra.config_error import ConfigError, read_input_text
from washout_sim.infra.layout import Layout
from washout_sim.record.contract import TOPIC_AIRCRAFT

__all__ = [
    "STREAM_COLUMNS",
    "split_columns",
    "CueStream",
    "read_cues_csv",
    "read_cues_recording",
    "resample",
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "MAX_DURATION_S",
    "MAX_RATE_HZ",
    "ON_SAMPLE_S",
    "check_grid",
]

log = logging.getLogger(__name__)

REQUIRED_COLUMNS = ("t", "f_x", "f_y", "f_z", "p", "q", "r")
OPTIONAL_COLUMNS = ("roll", "pitch", "yaw")
#: A grid point this close to a sample (s) is on it: a recording's times are whole ns.
ON_SAMPLE_S = 1e-9
#: Longest input accepted, s: more is almost surely ``t`` in ms, and would not fit in memory.
MAX_DURATION_S = 24 * 3600.0
#: Highest loop rate accepted, Hz (with :data:`MAX_DURATION_S`, it bounds every array a
#: replay allocates from its input).
MAX_RATE_HZ = 1000.0


#: A cue stream's columns as resampled together: ``f_A``, ``w_A``, then (optionally) the
#: aircraft's attitude.
STREAM_COLUMNS = Layout("cue stream", [("f_A", 3), ("w_A", 3), ("attitude", 3)])


def split_columns(x: np.ndarray) -> dict[str, np.ndarray | None]:
    """``f_A``, ``w_A`` and ``attitude`` (None if ``x`` has no attitude columns) of rows
    ``x`` in :data:`STREAM_COLUMNS` order."""
    has_att = x.shape[1] >= STREAM_COLUMNS.size
    return {
        "f_A": x[:, STREAM_COLUMNS.slice("f_A")],
        "w_A": x[:, STREAM_COLUMNS.slice("w_A")],
        "attitude": x[:, STREAM_COLUMNS.slice("attitude")] if has_att else None,
    }


@dataclass(frozen=True)
class CueStream:
    """Aircraft cues on a uniform time grid.

    Attributes
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Time from the start, s, ``t[k] = k dt``.
    f_A : numpy.ndarray, shape ``(n, 3)``
        Specific force, body FRD, m/s^2.
    w_A : numpy.ndarray, shape ``(n, 3)``
        Body rates, rad/s.
    attitude : numpy.ndarray or None, shape ``(n, 3)``
        Roll, pitch, yaw in rad, when the input has them.
    rate_hz : float
    source : str
        Where the cues came from (file name).
    """

    t: np.ndarray
    f_A: np.ndarray
    w_A: np.ndarray
    attitude: np.ndarray | None
    rate_hz: float
    source: str


def resample(t: np.ndarray, x: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear resampling of ``x`` (``(n, k)``) from times ``t`` to a uniform grid from t[0].

    Parameters
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Sample times, s, finite and strictly increasing, ``n >= 1``.
    x : numpy.ndarray, shape ``(n, k)``
    rate_hz : float
        Rate of the output grid, > 0.

    Returns
    -------
    tg : numpy.ndarray, shape ``(m,)``
        ``k / rate_hz`` for ``k = 0 .. floor((t[-1] - t[0]) rate_hz)``, from 0.
    xg : numpy.ndarray, shape ``(m, k)``
        ``x`` interpolated linearly at ``t[0] + tg``. A grid point on a sample (within
        :data:`ON_SAMPLE_S`) takes that sample exactly. A non-finite sample makes NaN every
        grid point whose interpolation uses it (it is a fault, and interpolation must not
        hide it).
    """
    n_out = int(math.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    tg = np.arange(n_out) / rate_hz
    src = t - t[0]
    last = len(src) - 1
    left = np.clip(np.searchsorted(src, tg + ON_SAMPLE_S, side="right") - 1, 0, last)
    on_sample = np.abs(src[left] - tg) <= ON_SAMPLE_S
    right = np.minimum(left + 1, last)
    out = np.empty((n_out, x.shape[1]))
    for j in range(x.shape[1]):
        col = x[:, j]
        bad = ~np.isfinite(col)
        good = np.where(bad, 0.0, col)
        out[:, j] = np.interp(tg, src, good)
        out[on_sample, j] = col[left[on_sample]]
        if bad.any():
            out[bad[left] | (~on_sample & bad[right]), j] = np.nan
    return tg, out


def read_cues_csv(path: Path, rate_hz: float = 120.0) -> CueStream:
    """Read aircraft cues from a CSV file (format in the module docstring).

    Raises
    ------
    ConfigError
        With file and line: missing columns, non-numeric cells, non-monotonic time, empty
        file, too few samples.
    """
    file = str(path)
    if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= MAX_RATE_HZ):
        raise ConfigError(f"must be in (0, {MAX_RATE_HZ:g}] Hz, got {rate_hz:g}", key="rate_hz")
    text = read_input_text(path, "utf-8-sig")  # spreadsheet exports often start with a BOM
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())]
    body = [(n, ln) for n, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise ConfigError("empty file: expected a header row and samples", file=file)
    header_line, header = body[0]
    names = [c.strip() for c in _cells(header, file, header_line)]
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise ConfigError(
            f"missing column(s) {', '.join(missing)} (need {', '.join(REQUIRED_COLUMNS)})",
            file=file,
            line=header_line,
            key="header",
        )
    if len(set(names)) != len(names):
        raise ConfigError("duplicate column names", file=file, line=header_line, key="header")
    extra = [c for c in names if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    if extra:
        log.warning("%s: ignoring column(s) %s", file, ", ".join(extra))
    has_att = all(c in names for c in OPTIONAL_COLUMNS)
    some_att = [c for c in OPTIONAL_COLUMNS if c in names]
    if some_att and not has_att:
        lack = ", ".join(c for c in OPTIONAL_COLUMNS if c not in names)
        raise ConfigError(
            f"attitude needs all of roll, pitch, yaw (missing {lack})",
            file=file,
            line=header_line,
            key="header",
        )
    want = REQUIRED_COLUMNS + (OPTIONAL_COLUMNS if has_att else ())
    idx = [names.index(c) for c in want]
    rows = np.empty((len(body) - 1, len(want)))
    for r, (n, ln) in enumerate(body[1:]):
        cells = _cells(ln, file, n)
        if len(cells) != len(names):
            raise ConfigError(f"expected {len(names)} cells, got {len(cells)}", file=file, line=n)
        for j, c in enumerate(idx):
            cell = cells[c].strip()
            try:
                rows[r, j] = float(cell) if cell else math.nan
            except ValueError:
                raise ConfigError(
                    f"not a number: {cell!r}", file=file, line=n, key=want[j]
                ) from None
    if rows.shape[0] < 2:
        got = "no samples" if rows.shape[0] == 0 else "one sample"
        raise ConfigError(f"{got} after the header: need at least two", file=file, line=header_line)
    t = rows[:, 0]
    if not np.isfinite(t).all():
        n = body[1 + int(np.flatnonzero(~np.isfinite(t))[0])][0]
        raise ConfigError("time must be finite", file=file, line=n, key="t")
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if back.size:
        n = body[2 + int(back[0])][0]
        raise ConfigError(
            f"time must increase strictly from row to row ({t[back[0] + 1]:g} s after "
            f"{t[back[0]]:g} s)",
            file=file,
            line=n,
            key="t",
        )
    check_grid(t[-1] - t[0], rate_hz, file)
    tg, x = resample(t, rows[:, 1:], rate_hz)
    return CueStream(
        t=tg,
        **split_columns(x),
        rate_hz=rate_hz,
        source=Path(path).name,
    )


#: What a replay reads of a recording's aircraft cues (the other topics are not decoded),
#: each where the topic has it (what it lacks is said below).
_CUE_FIELDS = ("specific_force?", "angular_velocity?", "attitude?")


def read_cues_recording(path: Path) -> tuple[CueStream, dict[str, str], dict[str, bytes]]:
    """Aircraft cues of one of our recordings (``/aircraft/cues``), its run metadata and
    attachments.

    Raises
    ------
    ConfigError
        If the file is not a readable recording or has no ``/aircraft/cues``.
    """
    from washout_sim.record.reader import read_signal_fields

    file = str(path)
    if Path(path).is_dir():
        raise ConfigError("is a directory, not a recording", file=file)
    try:
        # an unreadable file raises RecordingError, a ConfigError
        rec = read_signal_fields(path, {TOPIC_AIRCRAFT: _CUE_FIELDS}, attachments=True)
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc.strerror or exc}", file=file) from None
    sig = rec.signals.get(TOPIC_AIRCRAFT)
    if sig is None or "specific_force" not in sig or "angular_velocity" not in sig:
        raise ConfigError(
            f"no {TOPIC_AIRCRAFT} topic with specific_force and angular_velocity (a CSV file "
            "must end in .csv)",
            file=file,
        )
    for name in ("specific_force", "angular_velocity", "attitude"):
        v = sig.get(name)
        if v is not None and (v.ndim != 2 or v.shape[1] != 3):
            raise ConfigError(f"{TOPIC_AIRCRAFT}.{name} must have 3 values per message", file=file)
    t_ns = rec.log_time_ns[TOPIC_AIRCRAFT]
    if t_ns.size < 2:
        raise ConfigError(f"{TOPIC_AIRCRAFT} has fewer than two messages", file=file)
    dt = np.diff(t_ns)
    if not (dt > 0).all():
        k = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise ConfigError(
            f"{TOPIC_AIRCRAFT}: message {k} repeats the time {t_ns[k] / 1e9:g} s", file=file
        )
    run = rec.metadata.get("run", {})
    rate = float(json_or(run.get("rate_hz"), 1e9 / float(np.median(dt))))
    if not (math.isfinite(rate) and rate > 0.0):
        raise ConfigError(f"run.rate_hz: not a positive rate ({rate:g})", file=file)
    t = t_ns / 1e9
    _check_duration(t[-1] - t[0], rate, file)  # the rate is checked where it is used
    stream = CueStream(
        t=t,
        f_A=sig["specific_force"],
        w_A=sig["angular_velocity"],
        attitude=sig.get("attitude"),
        rate_hz=rate,
        source=Path(path).name,
    )
    return stream, run, rec.attachments


def _cells(line: str, file: str, n: int) -> list[str]:
    """The cells of one CSV line (``csv`` refuses cells over its field size limit)."""
    try:
        return next(csv.reader([line]))
    except csv.Error as exc:
        raise ConfigError(f"not a CSV row: {exc}", file=file, line=n) from None


def _check_duration(duration_s: float, rate_hz: float, file: str) -> None:
    if duration_s > MAX_DURATION_S:
        raise ConfigError(
            f"the samples span {duration_s:g} s, more than {MAX_DURATION_S:g} s (is t in seconds?)",
            file=file,
            key="t",
        )


def check_grid(duration_s: float, rate_hz: float, file: str, *, key: str = "t") -> int:
    """Check the loop-rate grid over an input's span before anything is allocated for it.

    Parameters
    ----------
    duration_s : float
        Span of the input's samples, s.
    rate_hz : float
        Rate of the grid, Hz.
    file : str
        The input, for the error.
    key : str, optional
        What to blame for a bad rate (``t`` for a CSV, ``run.rate_hz`` for a recording).

    Returns
    -------
    int
        Number of grid points, as :func:`resample` makes them: between 2 and
        ``MAX_DURATION_S * MAX_RATE_HZ + 1``.

    Raises
    ------
    ConfigError
        A rate outside (0, :data:`MAX_RATE_HZ`], a span over :data:`MAX_DURATION_S`, or a
        span shorter than one step (a single sample to run).
    """
    if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= MAX_RATE_HZ):
        raise ConfigError(
            f"rate {rate_hz:g} Hz is outside (0, {MAX_RATE_HZ:g}] Hz: give --rate-hz",
            file=file,
            key=key,
        )
    _check_duration(duration_s, rate_hz, file)
    n = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    if n < 2:
        raise ConfigError(
            f"the samples span {duration_s:g} s, less than one step at {rate_hz:g} Hz "
            f"({1.0 / rate_hz:g} s): nothing to run",
            file=file,
            key="t",
        )
    return n


def json_or(value: str | None, default: float) -> float:
    """A JSON-encoded number from metadata, or ``default``."""
    import json

    if value is None:
        return default
    try:
        return float(json.loads(value))
    except (ValueError, TypeError):
        return default
