"""One run's recording: every topic of the recording contract, plus Rerun.

:class:`RunRecorder` takes the loop's blocks (:class:`~washout_sim.run.loop.MotionBlock`:
the cueing algorithm's rows, the platform stage's rows, the events) and writes them as
the topics :mod:`washout_sim.record.contract` defines, by field name, a block at a time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from washout_sim.record import contract as c
from washout_sim.record._gather import leg_use_rows

__all__ = ["RunRecorder"]

# the derived columns of a step (source 3 of the recorder's step sources): the input fault
# (1.0 = faulty), then the legs' stroke use (record.geometry.leg_use)
_FAULT, _USE = 0, 1
_AUX = 7


class RunRecorder:
    """Writes one run: every topic of the recording contract, plus Rerun.

    Parameters
    ----------
    mcap_path : pathlib.Path
    metadata : dict
        The ``run`` record (see :func:`washout_sim.run.loop.run_metadata`).
    attachments : list of (name, media_type, bytes)
    geometry : PlatformGeometry
    cueing : CueingAlgorithm
        The loop's algorithm: its ``layout``, ``record_fields`` (``/washout/command``) and
        optional ``units``.
    platform_layout : washout_sim.infra.layout.Layout
        The platform stage's output buffer (``washout_sim.platform.stage.OUTPUT``).
    tilt_rate_limit_rad_s : float
    rerun_mode : {"save", "serve", "spawn", "off"}
    rrd_path : pathlib.Path or None
    aircraft_fields : sequence of (str, int)
        Fields of ``/aircraft/cues`` (all of a flight's, or what a replay input has); the
        first six are the specific force and the body rates.
    recording_name : str
    """

    def __init__(
        self,
        mcap_path: Path,
        *,
        metadata: dict[str, str],
        attachments: list[tuple[str, str, bytes]],
        geometry,
        cueing,
        platform_layout,
        tilt_rate_limit_rad_s: float,
        rerun_mode: str,
        rrd_path: Path | None,
        aircraft_fields,
        recording_name: str = "",
    ) -> None:
        from washout_sim.record import McapRecorder

        self.geometry = geometry
        head = np.asarray(geometry.pilot_head_m, dtype=float)
        lay = cueing.layout
        self._command = c.TopicRows(lay, cueing.record_fields)
        self._actuators = c.TopicRows(platform_layout, c.ACTUATORS)
        self._pose = c.TopicRows(platform_layout, c.POSE)
        self._cab = c.TopicRows(platform_layout, c.CAB)
        self._platform_layout = platform_layout
        self._tilt = tuple(s if s in lay.names else None for s in ("tilt", "tilt_rate"))
        self._cueing_layout = lay
        command_units = {**c.UNITS[c.TOPIC_COMMAND], **cueing.units}
        command_fields = (*self._command.fields, ("input_fault", 1))
        self.mcap = McapRecorder(
            mcap_path,
            metadata={"run": metadata},
            attachments=attachments,
            static_transforms=[("platform", "head", head, (0.0, 0.0, 0.0, 1.0))],
        )
        m = self.mcap

        def units(topic: str, fields) -> dict[str, str]:
            known = command_units if topic == c.TOPIC_COMMAND else c.UNITS[topic]
            names = {name for name, _ in fields}
            return {k: v for k, v in known.items() if k in names}

        topics = (
            (c.TOPIC_AIRCRAFT, tuple(aircraft_fields)),
            (c.TOPIC_COMMAND, command_fields),
            (c.TOPIC_ACTUATORS, self._actuators.fields),
            (c.TOPIC_POSE, self._pose.fields),
            (c.TOPIC_CAB, self._cab.fields),
        )
        self._channels = [m.add_signal(t, f, units=units(t, f)) for t, f in topics]
        self.rerun = None
        try:
            if rerun_mode != "off":  # importing rerun costs half a second: only when used
                from washout_sim.record import RerunLogger

                self.rerun = RerunLogger(
                    rerun_mode,
                    rrd_path=rrd_path,
                    recording_name=recording_name,
                    geometry={
                        "base_joints_B": np.asarray(geometry.base_joints_m, dtype=float),
                        "platform_joints_P": np.asarray(geometry.platform_joints_m, dtype=float),
                        "pilot_head_P": head,
                        "min_length": geometry.min_length_m,
                        "max_length": geometry.max_length_m,
                        "tilt_rate_limit_rad_s": tilt_rate_limit_rad_s,
                    },
                )
        except BaseException:
            self.mcap.abort()
            raise
        self._legs_base_B = np.asarray(geometry.base_joints_m, dtype=float)
        self._lmin, self._lmax = geometry.min_length_m, geometry.max_length_m
        at = platform_layout.at("length")
        self._length_cols = np.arange(at, at + platform_layout.width("length"))
        self._sources = self._step_sources(platform_layout, sum(w for _, w in aircraft_fields))
        self._aux = np.empty((0, _AUX))

    def _step_sources(self, P, aircraft_width: int):
        """Each value of a step as (source, column) of :meth:`write_block`'s arrays: the
        aircraft rows (0), the algorithm's (1) and the platform stage's (2) output
        buffers, and the derived columns (3: the input fault, the legs' stroke use)."""

        def cols(source: int, index) -> list[tuple[int, int]]:
            return [(source, int(c)) for c in index]

        def part(name: str) -> tuple[int, np.ndarray]:
            return (2, np.arange(P.at(name), P.at(name) + P.width(name)))

        signals = list(zip(self._channels, (
            cols(0, range(aircraft_width)),
            [*cols(1, self._command.index), (3, _FAULT)],
            cols(2, self._actuators.index),
            cols(2, self._pose.index),
            cols(2, self._cab.index),
        ), strict=True))  # fmt: skip
        pose = {
            "p_BP_B": part("position"),
            "quat_xyzw": part("quat_xyzw"),
            "legs_base_B": self._legs_base_B,
            "legs_top_B": part("legs_top_B"),
            "leg_use": (3, np.arange(_USE, _USE + 6)),
        }
        return self.mcap.step_sources(signals, pose)

    @property
    def url(self) -> str | None:
        """Rerun web viewer URL in ``serve`` mode."""
        return None if self.rerun is None else self.rerun.url

    def write_block(
        self,
        t_ns: np.ndarray,
        aircraft_rows: np.ndarray,
        blk,
        run_events: list[tuple[int, int, str, str]] = (),
    ) -> None:
        """Record ``n`` loop steps of :meth:`MotionLoop.run_block` at once.

        Parameters
        ----------
        t_ns : numpy.ndarray of int64, shape ``(n,)``
            Simulation time of each step, ns.
        aircraft_rows : numpy.ndarray, shape ``(n, width)``
            ``/aircraft/cues`` values per step.
        blk : MotionBlock
        run_events : list of (int, int, str, str)
            Run-level events (flight, replay input) as (step index, t_ns, kind, detail);
            each is written before that step's messages, as :meth:`event` does.
        """
        n = t_ns.shape[0]
        P = np.ascontiguousarray(blk.platform, dtype=np.float64)
        if self._aux.shape[0] < n:
            self._aux = np.empty((max(n, 2 * self._aux.shape[0]), _AUX))
        aux = self._aux[:n]
        aux[:, _FAULT] = blk.input_fault
        leg_use_rows(aux[:, _USE:], P, self._length_cols, self._lmin, self._lmax)
        by_step: dict[int, list] = {}
        for k, ev in blk.events:
            by_step.setdefault(k, []).append(ev)
        pre: dict[int, list] = {}
        for k, t_ev, kind, detail in run_events:
            pre.setdefault(k, []).append((t_ev, kind, detail))
        # One call for the block: run events before their step's messages, the platform's
        # after (i.e. before the next step's), in that order where both fall together.
        events = []
        for k in sorted(set(by_step) | set(pre)):
            events += [(k, t_ev, kind, detail) for t_ev, kind, detail in pre.get(k, ())]
            t_k = int(t_ns[k])
            events += [(k + 1, t_k, kind, detail) for kind, detail in by_step.get(k, ())]
        sources = (
            np.ascontiguousarray(aircraft_rows, dtype=np.float64),
            np.ascontiguousarray(blk.cueing, dtype=np.float64),
            P,
            aux,
        )
        self.mcap.write_gathered(t_ns, sources, self._sources, events)
        if self.rerun is not None:
            for _, t_ev, kind, detail in run_events:
                self.rerun.log_event(t_ev, kind, detail)
            named = self._platform_layout.rows(P)
            self._log_rerun(t_ns, aircraft_rows, blk, named, by_step)

    def _log_rerun(self, t_ns, aircraft_rows, blk, named, by_step) -> None:
        rr, n = self.rerun, t_ns.shape[0]
        cmd = self._cueing_layout.rows(blk.cueing)
        tilt, tilt_rate = (
            cmd[name] if name else np.full((n, 2), np.nan) for name in self._tilt
        )  # an algorithm without tilt coordination: gaps in the plot, not zeros
        f_cab, w_cab = named["cab_specific_force"], named["cab_angular_velocity"]
        lengths, position, attitude = named["length"], named["position"], named["attitude"]
        tops = named["legs_top_B"]
        for k in range(n):
            t, row = int(t_ns[k]), aircraft_rows[k]
            rr.log_step(
                t,
                f_aircraft=row[c.F_A],
                w_aircraft=row[c.W_A],
                f_cab=f_cab[k],
                w_cab=w_cab[k],
                tilt=tilt[k],
                tilt_rate=tilt_rate[k],
                lengths=lengths[k],
                p_BP_B=position[k],
                attitude=attitude[k],
                legs_top_B=tops[k],
            )
            for kind, detail in by_step.get(k, ()):
                rr.log_event(t, kind, detail)

    def event(self, t_ns: int, kind: str, detail: str) -> None:
        """Record a run-level event (watchdog, segment change, ...)."""
        self.mcap.event(t_ns, kind, detail)
        if self.rerun is not None:
            self.rerun.log_event(t_ns, kind, detail)

    def close(self, *, keep_serving: bool = False, while_syncing=None) -> Path:
        """Finish both recordings; returns the MCAP path.

        With ``keep_serving`` (``--rerun serve``), the MCAP file is finished first, then the
        web viewer stays up until Ctrl-C so the run can still be looked at.
        ``while_syncing`` is done while the MCAP file goes to the disk
        (:meth:`McapRecorder.close`); what it raises is raised once both files are
        finished.
        """
        failed: list[BaseException] = []

        def work() -> None:
            try:
                while_syncing()
            except BaseException as exc:  # noqa: BLE001 (raised below, both files finished)
                failed.append(exc)

        path = self.mcap.close(None if while_syncing is None else work)
        if self.rerun is not None:
            if keep_serving and self.rerun.url:
                try:
                    self.rerun.wait()
                except KeyboardInterrupt:
                    pass
            self.rerun.close()
        if failed:
            raise failed[0]
        return path

    def abort(self) -> None:
        """Drop the partial recordings (failed run: leave nothing under the final names)."""
        if self.rerun is not None:
            self.rerun.abort()
        self.mcap.abort()
