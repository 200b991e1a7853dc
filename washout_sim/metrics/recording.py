"""Cue metrics of a recording: read back into signals (:mod:`washout_sim.record.run_signals`)."""

from __future__ import annotations

from pathlib import Path

from washout_sim.record.run_signals import CUE_SIGNALS

__all__ = ["METRIC_SIGNALS", "recording_metrics"]

#: The signals the cue metrics read (:data:`~washout_sim.record.run_signals.SIGNALS`):
#: only their fields are decoded (bounded memory).
METRIC_SIGNALS = (*CUE_SIGNALS, "leg_length", "leg_velocity", "leg_acceleration", "fk_residual")


def recording_metrics(path: Path):
    """Cue metrics of a recording: ``(MetricSet, JSON document)``.

    Reads only the fields the metrics need, chunk by chunk
    (:func:`~washout_sim.record.run_signals.read_run_signals`), so memory grows with those
    arrays only, not with the recording's size.
    """
    from washout_sim.metrics import CueSignals, compute_metrics, metrics_to_json
    from washout_sim.metrics.block_signals import is_intervention
    from washout_sim.platform.identity import run_platform
    from washout_sim.record.run_signals import read_run_signals

    sig = read_run_signals(path, METRIC_SIGNALS)  # RecordingError is a ConfigError
    for v in sig.signals.values():
        v.setflags(write=False)  # ours alone: CueSignals keeps them without a copy
    rec = sig.recording
    interventions = sum(1 for e in sig.events if is_intervention(e["kind"]))
    cues = CueSignals(
        t=sig.t,
        f_aircraft=sig["f_aircraft"],
        w_aircraft=sig["w_aircraft"],
        f_cab=sig["f_cab"],
        w_cab=sig["w_cab"],
        tilt=sig.or_nan("tilt"),  # an algorithm without tilt coordination records none
        tilt_rate=sig.or_nan("tilt_rate"),
        tilt_rate_limit=sig.tilt_rate_limit_rad_s,
        leg_length=sig["leg_length"],
        leg_length_min=rec.run_number("platform.min_length_m"),
        leg_length_max=rec.run_number("platform.max_length_m"),
        leg_velocity=sig["leg_velocity"],
        leg_velocity_max=rec.run_number("platform.max_velocity_mps"),
        leg_acceleration=sig["leg_acceleration"],
        leg_acceleration_max=rec.run_number("platform.max_acceleration_mps2"),
        limiter_interventions=interventions,
        fk_residual=sig["fk_residual"],
    )
    ms = compute_metrics(cues)
    doc = metrics_to_json(
        ms,
        scenario=rec.run_string("scenario", path.stem),
        algorithm=rec.run_string("washout.algorithm", "classical"),
        params_hash=rec.run_string("params_hash", ""),
        # the preset's or the file's name; a recording made before the label, its base
        washout=rec.run_string("washout_label", "") or rec.run_string("washout.base", ""),
        platform=run_platform(rec.metadata.get("run", {})),
    )
    return ms, doc
