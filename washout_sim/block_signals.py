"""The metrics' input from a run kept in memory: what a recording of it would give."""

from __future__ import annotations

import numpy as np

__all__ = ["CueSignalsGatherer", "block_cue_signals"]

#: The platform stage's fields the metrics read (``/platform/cues``, ``/platform/actuators``,
#: ``/platform/pose``' FK residual in a recording).
_STAGE_FIELDS = (
    "cab_specific_force",
    "cab_angular_velocity",
    "length",
    "velocity",
    "acceleration",
    "fk_residual",
)
#: The algorithm's fields the metrics read (``/washout/command``); NaN if it has none.
_COMMAND_FIELDS = ("tilt", "tilt_rate")


class CueSignalsGatherer:
    """Gathers a run's :class:`~washout_sim.metrics.CueSignals` block by block.

    What :func:`washout_sim.runs.recording_metrics` reads back from a recording of the run,
    kept from the blocks the loop ran instead: the aircraft cues, the platform stage's cab
    cues, leg states and FK residual, the algorithm's tilt (NaN for one without tilt
    coordination, as a recording without those fields reads), limiter and guard
    interventions (their start events), the steps' times. ``fly`` and ``replay`` compute a
    run's summary from it, ``tune`` a trial's metrics; ``tests/test_e2e.py`` checks that
    the numbers equal those of the recording.

    Parameters
    ----------
    loop : MotionLoop
        The loop that runs (its parameters and geometry give the limits).
    """

    def __init__(self, loop) -> None:
        self.loop = loop
        self._t_ns: list[np.ndarray] = []
        self._cues: list[tuple[np.ndarray, np.ndarray]] = []
        self._stage: list[dict[str, np.ndarray]] = []
        self._command: list[dict[str, np.ndarray]] = []
        self.interventions = 0

    def add(self, t_ns: np.ndarray, f_A: np.ndarray, w_A: np.ndarray, blk, *, copy=True) -> None:
        """Keep one block: its steps' times (ns), aircraft cues and :class:`MotionBlock`.

        With ``copy=False`` the arrays are kept as given (a caller that does not reuse them).
        """
        take = np.array if copy else np.asarray
        n = blk.platform.shape[0]
        self._t_ns.append(take(t_ns[:n]))
        self._cues.append((take(f_A[:n], dtype=float), take(w_A[:n], dtype=float)))
        P, cmd = blk.stage, blk.command
        self._stage.append({name: take(P[name]) for name in _STAGE_FIELDS})
        self._command.append(
            {name: take(cmd[name]) for name in _COMMAND_FIELDS if name in blk.layout.names}
        )
        kinds = (ev.kind for _, ev in blk.events)
        self.interventions += sum(
            1 for k in kinds if k.startswith(("limiter", "guard")) and k[-3:] != "end"
        )

    @property
    def steps(self) -> int:
        """Steps gathered so far."""
        return sum(t.size for t in self._t_ns)

    def signals(self):
        """The gathered run as :class:`~washout_sim.metrics.CueSignals`."""
        from washout_sim.metrics import CueSignals

        def joined(parts: list[np.ndarray]) -> np.ndarray:
            return parts[0] if len(parts) == 1 else np.concatenate(parts)

        t = joined(self._t_ns) / 1e9
        n = t.size
        stage = {name: joined([p[name] for p in self._stage]) for name in _STAGE_FIELDS}
        command = {
            name: joined([c[name] for c in self._command])
            if self._command and name in self._command[0]
            else np.full((n, 2), np.nan)
            for name in _COMMAND_FIELDS
        }
        loop, g = self.loop, self.loop.geometry
        return CueSignals(
            t=t,
            f_aircraft=joined([f for f, _ in self._cues]),
            w_aircraft=joined([w for _, w in self._cues]),
            f_cab=stage["cab_specific_force"],
            w_cab=stage["cab_angular_velocity"],
            tilt=command["tilt"],
            tilt_rate=command["tilt_rate"],
            tilt_rate_limit=loop.washout_params.tilt_rate_limit_rad_s,
            leg_length=stage["length"],
            leg_length_min=g.min_length_m,
            leg_length_max=g.max_length_m,
            leg_velocity=stage["velocity"],
            leg_velocity_max=g.max_velocity_mps,
            leg_acceleration=stage["acceleration"],
            leg_acceleration_max=g.max_acceleration_mps2,
            limiter_interventions=self.interventions,
            fk_residual=stage["fk_residual"],
        )


def block_cue_signals(loop, f_A: np.ndarray, w_A: np.ndarray, blk):
    """:class:`~washout_sim.metrics.CueSignals` of a run from its :class:`MotionBlock`.

    The same fields :func:`washout_sim.runs.recording_metrics` reads back from the topics
    of a recording (``/aircraft/cues``, ``/platform/cues``, ``/washout/command`` tilt,
    ``/platform/actuators``, ``/platform/pose`` FK residual, limiter and guard start
    events), taken by name from the buffers :meth:`MotionLoop.run_block` returned, on the
    time grid of a replay (step ``k`` at ``round(k * dt * 1e9)`` ns). An algorithm without
    tilt coordination gives NaN tilt (what a recording without those fields reads as).

    Parameters
    ----------
    loop : MotionLoop
        The loop that ran (its parameters and geometry give the limits).
    f_A, w_A : numpy.ndarray, shape ``(n, 3)``
        The aircraft cues that were run.
    blk : MotionBlock
        What :meth:`MotionLoop.run_block` returned for them, from the loop's start.

    Returns
    -------
    washout_sim.metrics.CueSignals
    """
    n = blk.platform.shape[0]
    # round(k * dt * 1e9) as a replay stamps step k: the same products, half to even
    t_ns = np.rint(np.arange(n) * loop.dt * 1e9).astype(np.int64)
    gather = CueSignalsGatherer(loop)
    gather.add(t_ns, f_A, w_A, blk, copy=False)
    return gather.signals()
