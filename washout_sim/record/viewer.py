"""Open a recording (.mcap or .rrd) in Rerun with the project's layout."""

from __future__ import annotations

import atexit
import os
import subprocess
from collections.abc import Mapping
from pathlib import Path

from ..infra.closing import ClosesOnExit
from .reader import Recording, RecordingError
from .rerun_logger import RerunGeometry, RerunLogger
from .rerun_server import RerunWebServer, has_display, rerun_executable
from .run_signals import CUE_SIGNALS, RunSignals, read_run_signals, tilt_rate_limit_rad_s

__all__ = [
    "Viewer",
    "view",
    "open_viewer",
    "log_recording",
    "geometry_from_run_metadata",
    "VIEW_SIGNALS",
]

#: The signals the view shows (:data:`~washout_sim.record.run_signals.SIGNALS`); tilt is
#: absent (NaN) for an algorithm without tilt coordination.
VIEW_SIGNALS = (*CUE_SIGNALS, "leg_length", "pose_position", "pose_attitude")


def geometry_from_run_metadata(run: Mapping[str, str]) -> RerunGeometry:
    """Geometry for the view from the ``run`` metadata record (JSON-encoded values).

    Keys: ``platform.base_joints_m`` (6, 3), ``platform.platform_joints_m`` (6, 3),
    ``platform.pilot_head_m`` (3,), ``platform.min_length_m``, ``platform.max_length_m``
    and the tilt-rate limit (:func:`~washout_sim.record.run_signals.tilt_rate_limit_rad_s`).

    Raises
    ------
    RecordingError
        (a ``ValueError``) A value missing, not JSON, of the wrong shape, or limits that
        make no stroke.
    """
    return _recording_geometry(Recording(metadata={"run": dict(run)}))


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
        "tilt_rate_limit_rad_s": tilt_rate_limit_rad_s(rec),
    }
    if not g["max_length"] > g["min_length"]:
        raise RecordingError(
            rec.path or "",
            f"must exceed run.platform.min_length_m = {g['min_length']:g}",
            key="run.platform.max_length_m",
        )
    return RerunGeometry.from_mapping(g)


def _read_for_view(path: Path) -> tuple[RunSignals, RerunGeometry]:
    """A recording's signals and the geometry the view needs (else RecordingError)."""
    sig = read_run_signals(path, VIEW_SIGNALS)
    return sig, _recording_geometry(sig.recording)


def log_recording(logger: RerunLogger, sig: RunSignals) -> int:
    """Log a run's signals (:data:`VIEW_SIGNALS`) and events through ``logger`` (batch
    path); returns the number of steps."""
    logger.log_batch(
        sig.t_ns,
        f_aircraft=sig["f_aircraft"],
        w_aircraft=sig["w_aircraft"],
        f_cab=sig["f_cab"],
        w_cab=sig["w_cab"],
        tilt=sig.or_nan("tilt"),
        tilt_rate=sig.or_nan("tilt_rate"),
        lengths=sig["leg_length"],
        p_BP_B=sig["pose_position"],
        attitude=sig["pose_attitude"],
    )
    for ev in sig.events:
        logger.log_event(int(round(float(ev["t_s"]) * 1e9)), str(ev["kind"]), str(ev["detail"]))
    return sig.n


class Viewer(ClosesOnExit):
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
