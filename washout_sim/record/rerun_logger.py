"""Rerun logging of a run: buffered per step, sent as columns (``rr.send_columns``)."""

from __future__ import annotations

import os
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import rerun as rr

from ..infra.closing import ClosesOnExit
from ..infra.run_failed import RunFailed
from ..maths.frames import euler_to_matrix
from . import rerun_layout as lay
from .geometry import Q_WORLD_BASE_XYZW, euler_to_quat_xyzw, leg_use, loop_order, use_to_rgb
from .rerun_server import RerunWebServer, has_display, rerun_executable

__all__ = ["RerunLogger", "RerunGeometry", "Mode"]

#: The most :meth:`RerunLogger.close` waits for Rerun to deliver what was logged, s: a sink
#: that cannot write (a full disk) must end the run with an error, not hang it.
FLUSH_TIMEOUT_S = 30.0

Mode = Literal["save", "serve", "spawn", "off"]
_MODES = ("save", "serve", "spawn", "off")


@dataclass(frozen=True)
class RerunGeometry:
    """Platform geometry and limits the 3D view and limit lines need.

    Attributes
    ----------
    base_joints_B : numpy.ndarray, shape (6, 3)
        Lower joint centres in {B}, m.
    platform_joints_P : numpy.ndarray, shape (6, 3)
        Upper joint centres in {P}, m.
    pilot_head_P : numpy.ndarray, shape (3,)
        Pilot's head in {P}, m.
    min_length, max_length : float
        Actuator length limits, m.
    tilt_rate_limit_rad_s : float
        Tilt-coordination rate limit, rad/s.
    """

    base_joints_B: np.ndarray
    platform_joints_P: np.ndarray
    pilot_head_P: np.ndarray
    min_length: float
    max_length: float
    tilt_rate_limit_rad_s: float

    @classmethod
    def from_mapping(cls, g: Mapping) -> RerunGeometry:
        """Build from a dict with the attribute names as keys (all required, no others)."""
        names = set(cls.__dataclass_fields__)
        missing = names - set(g)
        extra = set(g) - names
        if missing or extra:
            raise ValueError(f"geometry: missing keys {sorted(missing)}, unknown {sorted(extra)}")
        b = np.asarray(g["base_joints_B"], dtype=float)
        p = np.asarray(g["platform_joints_P"], dtype=float)
        h = np.asarray(g["pilot_head_P"], dtype=float)
        if b.shape != (6, 3) or p.shape != (6, 3) or h.shape != (3,):
            raise ValueError(
                f"geometry shapes: joints (6, 3), head (3,); got {b.shape}, {p.shape}, {h.shape}"
            )
        lo, hi = float(g["min_length"]), float(g["max_length"])
        if not hi > lo:
            raise ValueError(f"max_length {hi} must exceed min_length {lo}")
        rate = float(g["tilt_rate_limit_rad_s"])
        for a in (b, p, h):
            a.setflags(write=False)
        return cls(b, p, h, lo, hi, rate)


#: Free space below which ``save`` is refused, bytes. Rerun's ``save()`` can wait forever
#: when its file writer dies on a full disk while the first records go out; the blueprint
#: and the static scene take well under this.
MIN_FREE_BYTES = 1 << 20


def _check_room(rrd_path: Path) -> None:
    """Refuse to start an .rrd on a (nearly) full disk: an error now, not a hang later."""
    try:
        st = os.statvfs(rrd_path.parent)
    except OSError:
        return  # the open reports it
    if st.f_bavail * st.f_frsize < MIN_FREE_BYTES:
        free = st.f_bavail * st.f_frsize
        raise RunFailed(
            f"the Rerun file could not be written: disk full ({free // 1024} KiB free)",
            file=rrd_path,
        )


def _closed(points: np.ndarray) -> np.ndarray:
    order = loop_order(points)
    return np.vstack([points[order], points[order[:1]]])


class RerunLogger(ClosesOnExit):
    """Rerun output of a run, with the layout of :mod:`washout_sim.record.rerun_layout`.

    Parameters
    ----------
    mode : {"save", "serve", "spawn", "off"}
        ``save``: write ``rrd_path`` (as ``.<name>.partial``, renamed by :meth:`close`);
        ``serve``: web viewer + gRPC server on 127.0.0.1, address in :attr:`url`;
        ``spawn``: native viewer (needs a display); ``off``: every method is a no-op.
    rrd_path : path-like, optional
        Required for ``save``.
    application_id : str, optional
    recording_name : str, optional
        Shown in the viewer.
    geometry : mapping or RerunGeometry
        See :class:`RerunGeometry` for the keys.
    flush_every : int, optional
        Steps buffered before a send; default 120 = one simulated second at 120 Hz (pass the
        loop rate).

    Attributes
    ----------
    url : str or None
        Web viewer address in ``serve`` mode.

    Raises
    ------
    RuntimeError
        ``spawn`` without a display, or a viewer/server that fails to start.
    """

    def __init__(
        self,
        mode: Mode,
        *,
        rrd_path: str | os.PathLike | None = None,
        application_id: str = "washout-sim",
        recording_name: str | None = None,
        geometry: Mapping | RerunGeometry,
        flush_every: int = 120,
    ):
        if mode not in _MODES:
            raise ValueError(f"mode must be one of {_MODES}, got {mode!r}")
        if int(flush_every) < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        self.mode = mode
        self.url: str | None = None
        self.rrd_path = None if rrd_path is None else Path(rrd_path)
        self._server: RerunWebServer | None = None
        self._closed = mode == "off"
        self.geometry = (
            geometry
            if isinstance(geometry, RerunGeometry)
            else RerunGeometry.from_mapping(geometry)
        )
        if mode == "off":
            return
        if mode == "save" and self.rrd_path is None:
            raise ValueError("mode 'save' needs rrd_path")
        if mode == "spawn" and not has_display():
            raise RuntimeError(
                "mode 'spawn' needs a display ($DISPLAY or $WAYLAND_DISPLAY is unset): "
                "use mode 'serve' (web viewer) or 'save' (.rrd file)"
            )
        self._rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        # Only simulation time: wall-clock timelines would misplace batch-logged data.
        self._rec.set_log_tick_enabled(False)
        self._rec.set_log_time_enabled(False)
        bp = lay.blueprint()
        if mode == "save":
            self._partial = self.rrd_path.with_name(f".{self.rrd_path.name}.partial")
            _check_room(self.rrd_path)
            self._rec.save(self._partial, default_blueprint=bp)
        elif mode == "serve":
            self._server = RerunWebServer()
            self._rec.connect_grpc(self._server.grpc_url, default_blueprint=bp)
            self.url = self._server.url
        else:
            try:
                rr.spawn(
                    executable_path=rerun_executable(), default_blueprint=bp, recording=self._rec
                )
            except Exception as e:
                raise RuntimeError(f"could not start the native Rerun viewer: {e}") from e
        if recording_name:
            self._rec.send_recording_name(recording_name)
        self._log_static()
        n = self._n = int(flush_every)
        self._i = 0
        self._t = np.zeros(n, dtype=np.int64)
        self._buf = {
            "f_aircraft": np.zeros((n, 3)),
            "w_aircraft": np.zeros((n, 3)),
            "f_cab": np.zeros((n, 3)),
            "w_cab": np.zeros((n, 3)),
            "tilt": np.zeros((n, 2)),
            "tilt_rate": np.zeros((n, 2)),
            "lengths": np.zeros((n, 6)),
            "p_BP_B": np.zeros((n, 3)),
            "attitude": np.zeros((n, 3)),
            "legs_top_B": np.zeros((n, 6, 3)),
        }
        # Bound views for the hot path (attribute and dict lookups cost more than the copies).
        b = self._buf
        self._rows = (
            b["f_aircraft"],
            b["w_aircraft"],
            b["f_cab"],
            b["w_cab"],
            b["tilt"],
            b["tilt_rate"],
            b["lengths"],
            b["p_BP_B"],
            b["attitude"],
            b["legs_top_B"],
        )

    # -- static data, logged once -------------------------------------------------------
    def _log_static(self) -> None:
        g = self.geometry
        log = self._rec.log
        log(lay.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, strict=True)
        log(
            lay.BASE,
            rr.Transform3D(quaternion=Q_WORLD_BASE_XYZW),
            rr.TransformAxes3D(0.3),
            static=True,
            strict=True,
        )
        labels = [f"{i + 1}" for i in range(6)]
        log(f"{lay.BASE}/outline", rr.LineStrips3D([_closed(g.base_joints_B)]), static=True)
        log(
            f"{lay.BASE}/joints",
            rr.Points3D(g.base_joints_B, radii=0.02, labels=labels),
            static=True,
            strict=True,
        )
        log(lay.PLATFORM, rr.TransformAxes3D(0.2), static=True, strict=True)
        log(
            f"{lay.PLATFORM}/outline",
            rr.LineStrips3D([_closed(g.platform_joints_P)]),
            static=True,
            strict=True,
        )
        log(
            f"{lay.PLATFORM}/joints",
            rr.Points3D(g.platform_joints_P, radii=0.02, labels=labels),
            static=True,
            strict=True,
        )
        log(
            lay.HEAD,
            rr.Transform3D(translation=g.pilot_head_P),
            rr.TransformAxes3D(0.15),
            static=True,
            strict=True,
        )
        for path, style in lay.series_style().items():
            log(path, style, static=True, strict=True)

    # -- per step -----------------------------------------------------------------------
    def log_step(
        self,
        t_ns: int,
        *,
        f_aircraft: np.ndarray,
        w_aircraft: np.ndarray,
        f_cab: np.ndarray,
        w_cab: np.ndarray,
        tilt: np.ndarray,
        tilt_rate: np.ndarray,
        lengths: np.ndarray,
        p_BP_B: np.ndarray,
        attitude: np.ndarray,
        legs_top_B: np.ndarray,
    ) -> None:
        """Buffer one step; every ``flush_every`` steps the buffer is sent.

        Parameters
        ----------
        t_ns : int
            Simulation time in ns.
        f_aircraft, w_aircraft : array_like, shape (3,)
            Aircraft specific force (m/s^2) and body rates (rad/s) at the pilot's head.
        f_cab, w_cab : array_like, shape (3,)
            The same felt in the cab.
        tilt, tilt_rate : array_like, shape (2,)
            Tilt-coordination roll/pitch angle (rad) and rate (rad/s).
        lengths : array_like, shape (6,)
            Actuator lengths, m.
        p_BP_B : array_like, shape (3,)
            Platform position in {B}, m.
        attitude : array_like, shape (3,)
            Platform roll, pitch, yaw, rad.
        legs_top_B : array_like, shape (6, 3)
            Upper joint centres in {B}, m.
        """
        if self._closed:
            return
        i = self._i
        r = self._rows
        self._t[i] = t_ns
        r[0][i] = f_aircraft
        r[1][i] = w_aircraft
        r[2][i] = f_cab
        r[3][i] = w_cab
        r[4][i] = tilt
        r[5][i] = tilt_rate
        r[6][i] = lengths
        r[7][i] = p_BP_B
        r[8][i] = attitude
        r[9][i] = legs_top_B
        self._i = i + 1
        if self._i == self._n:
            self.flush()

    def flush(self) -> None:
        """Send the buffered steps now."""
        if self._closed or self._i == 0:
            return
        n, self._i = self._i, 0
        self._send(self._t[:n], **{k: v[:n] for k, v in self._buf.items()})

    def log_batch(
        self,
        t_ns: np.ndarray,
        *,
        f_aircraft: np.ndarray,
        w_aircraft: np.ndarray,
        f_cab: np.ndarray,
        w_cab: np.ndarray,
        tilt: np.ndarray,
        tilt_rate: np.ndarray,
        lengths: np.ndarray,
        p_BP_B: np.ndarray,
        attitude: np.ndarray,
        legs_top_B: np.ndarray | None = None,
    ) -> None:
        """Log many steps at once (arrays as in :meth:`log_step` with a leading ``(n,)``).

        ``legs_top_B`` may be omitted: it is then computed from the pose and the platform
        joints, ``p_BP_B + R_BP @ platform_joints_P``.
        """
        if self._closed:
            return
        self.flush()
        t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        arrays = {
            "f_aircraft": f_aircraft,
            "w_aircraft": w_aircraft,
            "f_cab": f_cab,
            "w_cab": w_cab,
            "tilt": tilt,
            "tilt_rate": tilt_rate,
            "lengths": lengths,
            "p_BP_B": p_BP_B,
            "attitude": attitude,
        }
        arrays = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
        if legs_top_B is None:
            R = euler_to_matrix(arrays["attitude"].reshape(-1, 3))
            legs_top_B = arrays["p_BP_B"][:, None, :] + np.einsum(
                "nij,kj->nki", R, self.geometry.platform_joints_P
            )
        arrays["legs_top_B"] = np.asarray(legs_top_B, dtype=float)
        for k, v in arrays.items():
            want = self._buf[k].shape[1:]
            if v.shape != (t.size, *want):
                raise ValueError(f"{k}: expected shape {(t.size, *want)}, got {v.shape}")
        step = 10 * self._n
        for s in range(0, t.size, step):
            self._send(t[s : s + step], **{k: v[s : s + step] for k, v in arrays.items()})

    def log_event(self, t_ns: int, kind: str, detail: str = "") -> None:
        """Log one event as a text line on ``/events``."""
        if self._closed:
            return
        self._rec.set_time(lay.TIMELINE, duration=np.timedelta64(int(t_ns), "ns"))
        self._rec.log(lay.EVENTS, rr.TextLog(f"{kind}: {detail}" if detail else kind), strict=True)

    def _send(
        self,
        t,
        *,
        f_aircraft,
        w_aircraft,
        f_cab,
        w_cab,
        tilt,
        tilt_rate,
        lengths,
        p_BP_B,
        attitude,
        legs_top_B,
    ) -> None:
        g = self.geometry
        n = t.size
        idx = [rr.TimeColumn(lay.TIMELINE, duration=t.astype("timedelta64[ns]"))]
        send = self._rec.send_columns
        for k, a in enumerate(lay.AXES):
            pair = np.column_stack([f_aircraft[:, k], f_cab[:, k]])
            send(f"{lay.SPECIFIC_FORCE}/{a}", idx, rr.Scalars.columns(scalars=pair), strict=True)
            pair = np.column_stack([w_aircraft[:, k], w_cab[:, k]])
            send(f"{lay.ANGULAR_VELOCITY}/{a}", idx, rr.Scalars.columns(scalars=pair), strict=True)
        send(lay.TILT_ANGLE, idx, rr.Scalars.columns(scalars=np.array(tilt)), strict=True)
        lim = np.full((n, 1), g.tilt_rate_limit_rad_s)
        rate = np.hstack([tilt_rate, lim, -lim])
        send(lay.TILT_RATE, idx, rr.Scalars.columns(scalars=rate), strict=True)
        lengths_lim = np.hstack(
            [lengths, np.full((n, 1), g.min_length), np.full((n, 1), g.max_length)]
        )
        send(lay.LENGTHS, idx, rr.Scalars.columns(scalars=lengths_lim), strict=True)
        quat = euler_to_quat_xyzw(attitude)
        send(
            lay.PLATFORM,
            idx,
            rr.Transform3D.columns(translation=np.array(p_BP_B), quaternion=quat),
            strict=True,
        )
        strips = np.empty((n, 6, 2, 3))
        strips[:, :, 0, :] = g.base_joints_B
        strips[:, :, 1, :] = legs_top_B
        use = leg_use(lengths, g.min_length, g.max_length)
        rgb = np.round(use_to_rgb(use) * 255).astype(np.uint8).reshape(n * 6, 3)
        legs = rr.LineStrips3D.columns(strips=strips.reshape(n * 6, 2, 3), colors=rgb)
        send(lay.LEGS, idx, legs.partition(np.full(n, 6)), strict=True)

    # -- life cycle ---------------------------------------------------------------------
    def wait(self, timeout_s: float | None = None) -> None:
        """In ``serve`` mode, keep the server up until Ctrl-C (or ``timeout_s``)."""
        if self._closed or self._server is None:
            return
        self.flush()
        self._rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        self._server.wait(timeout_s)

    def close(self) -> None:
        """Send the rest and finish: the .rrd is complete and renamed, the server stopped."""
        if self._closed:
            return
        try:
            self.flush()
            self._closed = True
            self._rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            # In serve mode Ctrl-C also stops the viewer (same process group): with the
            # viewer gone there is nothing left to deliver. Elsewhere it is a real error.
            self._closed = True
            if self.mode == "save":
                # Rerun's file writer stops on a write error (a full disk) and says only that.
                self._rec.disconnect()
                self._partial.unlink(missing_ok=True)
                raise RunFailed(
                    f"the Rerun file could not be written (disk full?): {exc}", file=self.rrd_path
                ) from None
            if self.mode != "serve":
                raise
        self._rec.disconnect()
        if self.mode == "save":
            os.replace(self._partial, self.rrd_path)
        if self._server is not None:
            self._server.close()

    def abort(self) -> None:
        """Stop without a result: a ``save`` run's partial .rrd is deleted, so a failed run
        never replaces an existing file."""
        if self._closed:
            return
        self._closed = True
        if self.mode == "save":
            try:
                # Bounded: after a write error (a full disk) Rerun's file writer is gone,
                # and a disconnect that waits for it can wait for ever (seen in a forked
                # motion process); with nothing to keep, the stream is dropped instead.
                self._rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
                self._rec.disconnect()
            except RuntimeError:
                pass
            self._partial.unlink(missing_ok=True)
        else:
            self._rec.disconnect()
        if self._server is not None:
            self._server.close()
