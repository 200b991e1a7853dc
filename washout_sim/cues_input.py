"""Aircraft cues from outside a flight: our own recordings, or CSV logged by other simulators.

CSV format (documented in the README; example: ``aircraft_scenarios/example-cues.csv``)::

    # comment lines start with '#'
    t,f_x,f_y,f_z,p,q,r,roll,pitch,yaw
    0.000,0.0,0.0,-9.80665,0.0,0.0,0.0,0.0,0.0,0.0
    ...

``t`` in s (strictly increasing), ``f_*`` specific force in m/s^2 (body FRD, f = a - g),
``p, q, r`` body rates in rad/s, optional ``roll, pitch, yaw`` in rad. Column order is
free; other columns are ignored with a warning. Irregular or other-rate sampling is
resampled linearly to the loop rate. Empty cells and ``nan`` are kept as NaN: a replay
treats them as a fault of the host and parks the platform.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washout_sim.config_error import ConfigError

__all__ = ["CueStream", "read_cues_csv", "read_cues_recording", "resample", "REQUIRED_COLUMNS"]

log = logging.getLogger(__name__)

REQUIRED_COLUMNS = ("t", "f_x", "f_y", "f_z", "p", "q", "r")
OPTIONAL_COLUMNS = ("roll", "pitch", "yaw")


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

    A NaN sample stays NaN in every grid interval that touches it (it is a fault, and
    interpolation must not hide it).
    """
    n_out = int(math.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    tg = np.arange(n_out) / rate_hz
    src = t - t[0]
    out = np.empty((n_out, x.shape[1]))
    for j in range(x.shape[1]):
        col = x[:, j]
        bad = ~np.isfinite(col)
        good = np.where(bad, 0.0, col)
        out[:, j] = np.interp(tg, src, good)
        if bad.any():
            # NaN wherever the bracketing source samples include a bad one.
            idx = np.clip(np.searchsorted(src, tg, side="right"), 1, len(src) - 1)
            taint = bad[idx - 1] | (bad[idx] & (tg > src[idx - 1] + 1e-12))
            out[taint, j] = np.nan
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
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file=file) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", file=file) from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())]
    body = [(n, ln) for n, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not body:
        raise ConfigError("empty file: expected a header row and samples", file=file)
    header_line, header = body[0]
    names = [c.strip() for c in next(csv.reader([header]))]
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
    want = REQUIRED_COLUMNS + (OPTIONAL_COLUMNS if has_att else ())
    idx = [names.index(c) for c in want]
    rows = np.empty((len(body) - 1, len(want)))
    for r, (n, ln) in enumerate(body[1:]):
        cells = next(csv.reader([ln]))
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
        raise ConfigError("need at least two samples", file=file)
    t = rows[:, 0]
    if not np.isfinite(t).all():
        n = body[1 + int(np.flatnonzero(~np.isfinite(t))[0])][0]
        raise ConfigError("time must be finite", file=file, line=n, key="t")
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if back.size:
        n = body[2 + int(back[0])][0]
        raise ConfigError("time must increase strictly from row to row", file=file, line=n, key="t")
    tg, x = resample(t, rows[:, 1:], rate_hz)
    return CueStream(
        t=tg,
        f_A=x[:, 0:3],
        w_A=x[:, 3:6],
        attitude=x[:, 6:9] if has_att else None,
        rate_hz=rate_hz,
        source=Path(path).name,
    )


def read_cues_recording(path: Path) -> tuple[CueStream, dict[str, str], dict[str, bytes]]:
    """Aircraft cues of one of our recordings (``/aircraft/cues``), its run metadata and
    attachments.

    Raises
    ------
    ConfigError
        If the file is not a readable recording or has no ``/aircraft/cues``.
    """
    from washout_sim.record import RecordingError, read_recording

    try:
        rec = read_recording(path)
    except RecordingError as exc:
        raise ConfigError(exc.reason, file=str(path)) from None
    sig = rec.signals.get("/aircraft/cues")
    if sig is None or "specific_force" not in sig or "angular_velocity" not in sig:
        raise ConfigError(
            "no /aircraft/cues topic with specific_force and angular_velocity", file=str(path)
        )
    t_ns = rec.log_time_ns["/aircraft/cues"]
    if t_ns.size < 2:
        raise ConfigError("/aircraft/cues has fewer than two messages", file=str(path))
    dt = np.diff(t_ns)
    rate = 1e9 / float(np.median(dt))
    run = rec.metadata.get("run", {})
    stream = CueStream(
        t=t_ns / 1e9,
        f_A=sig["specific_force"],
        w_A=sig["angular_velocity"],
        attitude=sig.get("attitude"),
        rate_hz=float(json_or(run.get("rate_hz"), rate)),
        source=Path(path).name,
    )
    return stream, run, rec.attachments


def json_or(value: str | None, default: float) -> float:
    """A JSON-encoded number from metadata, or ``default``."""
    import json

    if value is None:
        return default
    try:
        return float(json.loads(value))
    except (ValueError, TypeError):
        return default
