"""The metrics' input from a run kept in memory: what a recording of it would give."""

from __future__ import annotations

import numpy as np

__all__ = ["CueSignalsGatherer", "block_cue_signals", "is_intervention"]


def is_intervention(kind: str) -> bool:
    """Whether an event of ``kind`` counts as a limiter intervention in the metrics: the
    limiter's and the guard's start events; their ends, faults and parks do not."""
    return kind.startswith(("limiter", "guard")) and not kind.endswith("end")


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

    What :func:`.recording.recording_metrics` reads back from a recording of the run,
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
    steps : int, optional
        How many steps the run will have, if known: the arrays are allocated once, at that
        size, and never copied again (a 2 h replay keeps about 250 MB here); beyond it they
        grow by doubling.
    """

    def __init__(self, loop, steps: int | None = None) -> None:
        self.loop = loop
        self._hint = max(1, int(steps)) if steps else 0
        self._cols: dict[str, np.ndarray] = {}
        self._n = 0
        self.interventions = 0

    @property
    def steps(self) -> int:
        """Steps gathered so far."""
        return self._n

    def add(self, t_ns: np.ndarray, f_A: np.ndarray, w_A: np.ndarray, blk, *, copy=True) -> None:
        """Keep one block: its steps' times (ns), aircraft cues and :class:`MotionBlock`.

        With ``copy=False`` the arrays of a first block are kept as given, not copied (a
        caller with one block that it does not reuse); later blocks are copied.
        """
        n = blk.platform.shape[0]
        P, cmd = blk.stage, blk.command
        parts = {"t_ns": t_ns[:n], "f_A": f_A[:n], "w_A": w_A[:n]}
        parts.update((name, P[name]) for name in _STAGE_FIELDS)
        parts.update((name, cmd[name]) for name in _COMMAND_FIELDS if name in blk.layout.names)
        if not self._cols and not copy:
            self._cols = {k: np.asarray(v, dtype=np.int64 if k == "t_ns" else float)
                          for k, v in parts.items()}  # fmt: skip
        else:
            k0, k1 = self._n, self._n + n
            for name, v in parts.items():
                col = self._cols.get(name)
                if col is None or col.shape[0] < k1:
                    col = self._cols[name] = self._grown(col, k1, v)
                col[k0:k1] = v
        self._n += n
        self.interventions += sum(1 for _, ev in blk.events if is_intervention(ev.kind))

    def _grown(self, col: np.ndarray | None, size: int, like: np.ndarray) -> np.ndarray:
        """A column of at least ``size`` rows, what ``col`` holds copied into it."""
        have = 0 if col is None else col.shape[0]
        rows = max(size, self._hint, 2 * have)
        out = np.empty(
            (rows, *np.shape(like)[1:]), dtype=np.int64 if like.dtype.kind in "iu" else float
        )
        if col is not None:
            out[: self._n] = col[: self._n]
        return out

    def signals(self):
        """The gathered run as :class:`~washout_sim.metrics.CueSignals` (views of the
        gathered arrays: gather no more afterwards)."""
        from washout_sim.metrics import CueSignals

        n, cols = self._n, self._cols
        t = cols["t_ns"][:n] / 1e9
        stage = {name: cols[name][:n] for name in _STAGE_FIELDS}
        command = {
            name: cols[name][:n] if name in cols else np.full((n, 2), np.nan)
            for name in _COMMAND_FIELDS
        }
        loop, g = self.loop, self.loop.geometry
        return CueSignals(
            t=t,
            f_aircraft=cols["f_A"][:n],
            w_aircraft=cols["w_A"][:n],
            f_cab=stage["cab_specific_force"],
            w_cab=stage["cab_angular_velocity"],
            tilt=command["tilt"],
            tilt_rate=command["tilt_rate"],
            tilt_rate_limit=loop.cueing_params.tilt_rate_limit_rad_s,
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

    The same fields :func:`.recording.recording_metrics` reads back from the topics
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
