"""The metrics' input from a run kept in memory: what a recording of it would give."""

from __future__ import annotations

import numpy as np

__all__ = ["block_cue_signals"]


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
    from washout_sim.metrics import CueSignals

    n = blk.platform.shape[0]
    # round(k * dt * 1e9) as a replay stamps step k: the same products, half to even
    t = np.rint(np.arange(n) * loop.dt * 1e9).astype(np.int64) / 1e9
    P, cmd, g = blk.stage, blk.command, loop.geometry
    tilt = {
        name: cmd[name] if name in blk.layout.names else np.full((n, 2), np.nan)
        for name in ("tilt", "tilt_rate")
    }
    kinds = (ev.kind for _, ev in blk.events)
    interventions = sum(1 for k in kinds if k.startswith(("limiter", "guard")) and k[-3:] != "end")
    return CueSignals(
        t=t,
        f_aircraft=np.asarray(f_A, dtype=float),
        w_aircraft=np.asarray(w_A, dtype=float),
        f_cab=P["cab_specific_force"],
        w_cab=P["cab_angular_velocity"],
        tilt=tilt["tilt"],
        tilt_rate=tilt["tilt_rate"],
        tilt_rate_limit=loop.washout_params.tilt_rate_limit_rad_s,
        leg_length=P["length"],
        leg_length_min=g.min_length_m,
        leg_length_max=g.max_length_m,
        leg_velocity=P["velocity"],
        leg_velocity_max=g.max_velocity_mps,
        leg_acceleration=P["acceleration"],
        leg_acceleration_max=g.max_acceleration_mps2,
        limiter_interventions=interventions,
        fk_residual=P["fk_residual"],
    )
