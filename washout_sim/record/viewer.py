"""Open a recording (.mcap or .rrd) in Rerun with the project's layout."""

from __future__ import annotations

import atexit
import json
import os
import subprocess
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .reader import Recording, RecordingError, read_run
from .rerun_logger import RerunGeometry, RerunLogger
from .rerun_server import RerunWebServer, has_display, rerun_executable

__all__ = [
    "Viewer",
    "view",
    "open_viewer",
    "log_recording",
    "geometry_from_run_metadata",
    "VIEW_TOPICS",
]

#: Topic -> fields the view needs from an .mcap recording (ARCHITECTURE sec. 5 names).
VIEW_TOPICS = {
    "/aircraft/cues": ("specific_force", "angular_velocity"),
    "/platform/cues": ("specific_force", "angular_velocity"),
    "/washout/command": ("tilt", "tilt_rate"),
    "/platform/actuators": ("length",),
    "/platform/pose": ("position", "attitude"),
}


def geometry_from_run_metadata(run: Mapping[str, str]) -> RerunGeometry:
    """Geometry for the view from the ``run`` metadata record (JSON-encoded values).

    Keys: ``platform.base_joints_m`` (6, 3), ``platform.platform_joints_m`` (6, 3),
    ``platform.pilot_head_m`` (3,), ``platform.min_length_m``, ``platform.max_length_m``,
    ``washout.tilt.rate_limit_deg_s`` (converted to rad/s).
    """
    keys = {
        "base_joints_B": "platform.base_joints_m",
        "platform_joints_P": "platform.platform_joints_m",
        "pilot_head_P": "platform.pilot_head_m",
        "min_length": "platform.min_length_m",
        "max_length": "platform.max_length_m",
        "tilt_rate_limit_rad_s": "washout.tilt.rate_limit_deg_s",
    }
    missing = [k for k in keys.values() if k not in run]
    if missing:
        raise ValueError(f"run metadata lacks {missing}")
    g = {name: json.loads(run[key]) for name, key in keys.items()}
    g["tilt_rate_limit_rad_s"] = float(np.deg2rad(float(g["tilt_rate_limit_rad_s"])))
    return RerunGeometry.from_mapping(g)


def _recording_geometry(rec: Recording) -> RerunGeometry:
    """The view's geometry from a recording's ``run`` metadata, each value checked.

    Raises
    ------
    RecordingError
        A value missing, not JSON, of the wrong shape, or limits that make no stroke.
    """
    g = {
        "base_joints_B": rec.run_array("platform.base_joints_m", (6, 3)),
        "platform_joints_P": rec.run_array("platform.platform_joints_m", (6, 3)),
        "pilot_head_P": rec.run_array("platform.pilot_head_m", (3,)),
        "min_length": rec.run_number("platform.min_length_m"),
        "max_length": rec.run_number("platform.max_length_m"),
        "tilt_rate_limit_rad_s": float(np.deg2rad(rec.run_number("washout.tilt.rate_limit_deg_s"))),
    }
    if not g["max_length"] > g["min_length"]:
        raise RecordingError(
            rec.path or "",
            f"must exceed run.platform.min_length_m = {g['min_length']:g}",
            key="run.platform.max_length_m",
        )
    return RerunGeometry.from_mapping(g)


def _read_for_view(path: Path) -> tuple[Recording, RerunGeometry]:
    """A recording with every topic and the geometry the view needs (else RecordingError)."""
    rec = read_run(path, tuple(VIEW_TOPICS))
    missing = [
        f"{topic}.{f}" for topic, fields in VIEW_TOPICS.items() for f in fields
        if f not in rec.signals[topic]
    ]  # fmt: skip
    if missing:
        raise RecordingError(path, f"not a washout-sim run: missing {', '.join(missing)}")
    return rec, _recording_geometry(rec)


def _aligned(rec: Recording) -> dict[str, np.ndarray]:
    """The view's arrays, on the log times common to every needed topic."""
    missing = [
        f"{topic}.{f}"
        for topic, fields in VIEW_TOPICS.items()
        for f in fields
        if f not in rec.signals.get(topic, {})
    ]
    if missing:
        raise ValueError(f"recording lacks {missing}")
    t = None
    for topic in VIEW_TOPICS:
        tt = rec.log_time_ns[topic]
        t = tt if t is None else np.intersect1d(t, tt)

    def col(topic: str, field: str) -> np.ndarray:
        tt = rec.log_time_ns[topic]
        _, i, _ = np.intersect1d(tt, t, return_indices=True)
        return rec.signals[topic][field][i]

    return {
        "t_ns": t,
        "f_aircraft": col("/aircraft/cues", "specific_force"),
        "w_aircraft": col("/aircraft/cues", "angular_velocity"),
        "f_cab": col("/platform/cues", "specific_force"),
        "w_cab": col("/platform/cues", "angular_velocity"),
        "tilt": col("/washout/command", "tilt"),
        "tilt_rate": col("/washout/command", "tilt_rate"),
        "lengths": col("/platform/actuators", "length"),
        "p_BP_B": col("/platform/pose", "position"),
        "attitude": col("/platform/pose", "attitude"),
    }


def log_recording(logger: RerunLogger, rec: Recording) -> int:
    """Log a whole recording through ``logger`` (batch path); returns the number of steps."""
    arrays = _aligned(rec)
    t = arrays.pop("t_ns")
    logger.log_batch(t, **arrays)
    for ev in rec.events:
        logger.log_event(int(round(float(ev["t_s"]) * 1e9)), str(ev["kind"]), str(ev["detail"]))
    return int(t.size)


class Viewer:
    """An open view: a web server (``url``) or a detached native viewer (``url`` None)."""

    def __init__(self, server: RerunWebServer | None = None, logger: RerunLogger | None = None):
        self._server = server
        self._logger = logger
        self.url = server.url if server is not None else (logger.url if logger else None)

    def wait(self, timeout_s: float | None = None) -> None:
        """Block until Ctrl-C (or ``timeout_s``) while the web viewer is served."""
        if self._logger is not None:
            self._logger.wait(timeout_s)
        elif self._server is not None:
            self._server.wait(timeout_s)

    def close(self) -> None:
        if self._logger is not None:
            self._logger.close()
        if self._server is not None:
            self._server.close()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_viewer(path: str | os.PathLike, *, native: bool | None = None) -> Viewer:
    """Show a recording in Rerun and return a handle (``url``, ``wait()``, ``close()``).

    Parameters
    ----------
    path : path-like
        ``.mcap`` (read, then logged with the project's layout) or ``.rrd``.
    native : bool, optional
        Native viewer (True) or web viewer on 127.0.0.1 (False); default: native if a display
        exists.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(path)
    native = has_display() if native is None else native
    if path.suffix == ".rrd":
        if native:
            subprocess.Popen(
                [rerun_executable(), str(path)],
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
            return Viewer()
        return Viewer(server=RerunWebServer([path]))
    rec, geometry = _read_for_view(path)
    logger = RerunLogger(
        "spawn" if native else "serve", geometry=geometry, recording_name=path.stem
    )
    try:
        log_recording(logger, rec)
    except BaseException:
        logger.close()
        raise
    if native:
        logger.close()  # the native viewer keeps what it received
        return Viewer()
    return Viewer(logger=logger)


def view(
    path: str | os.PathLike,
    *,
    save: str | os.PathLike | None = None,
    block: bool = True,
    native: bool | None = None,
) -> str | None:
    """Look at a recording in Rerun with the project's layout.

    Parameters
    ----------
    path : path-like
        ``.mcap`` recording or ``.rrd``.
    save : path-like, optional
        Convert an ``.mcap`` to this ``.rrd`` (headless, layout included) and return.
    block : bool, optional
        With the web viewer, print its URL and block until Ctrl-C, then stop it. If false,
        return at once; the server then lives until the interpreter exits.
    native : bool, optional
        Force the native (True) or web (False) viewer; default: native if a display exists.

    Returns
    -------
    str or None
        The web viewer's URL, or None (native viewer, or ``save``).
    """
    path = Path(path)
    if save is not None:
        if path.suffix == ".rrd":
            raise RecordingError(path, "already an .rrd: --save converts an .mcap recording")
        rec, geometry = _read_for_view(path)
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        with RerunLogger(
            "save", rrd_path=save, geometry=geometry, recording_name=path.stem
        ) as logger:
            log_recording(logger, rec)
        return None
    v = open_viewer(path, native=native)
    if v.url is None:
        return None
    print(f"Rerun web viewer: {v.url}", flush=True)
    if not block:
        atexit.register(v.close)
        return v.url
    try:
        v.wait()
    finally:
        v.close()
    return v.url
