"""Metric values, their catalogue of stable names, units and preferred directions."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

from washout_sim.perception.thresholds import AXES

__all__ = [
    "BETTER",
    "Metric",
    "MetricSet",
    "MetricSpec",
    "METRIC_SPECS",
    "is_key_metric",
    "metric_names",
]

#: Allowed ``Metric.better`` values. ``closer_to_0`` means a smaller absolute value is better.
BETTER: tuple[str, ...] = ("lower", "higher", "closer_to_1", "closer_to_0")


@dataclass(frozen=True)
class Metric:
    """One metric value.

    Parameters
    ----------
    value : float
        The value in ``unit``; NaN when undefined (see the description).
    unit : str
        ``"1"`` for dimensionless and counts, otherwise an SI unit or ``"%"``.
    better : str
        One of :data:`BETTER`.
    description : str
    """

    value: float
    unit: str
    better: str
    description: str = ""

    def __post_init__(self) -> None:
        if self.better not in BETTER:
            raise ValueError(f"better must be one of {BETTER}, got {self.better!r}")
        object.__setattr__(self, "value", float(self.value))


@dataclass(frozen=True)
class MetricSpec:
    """Catalogue entry: the unit, direction and meaning of a named metric.

    ``key`` marks the metrics that judge a run (the score, perceived errors, false-cue
    time, limit use, interventions, data quality); the others are diagnostics, reported but
    never a regression by themselves.
    """

    unit: str
    better: str
    description: str
    key: bool = False


def _catalogue() -> dict[str, MetricSpec]:
    specs: dict[str, MetricSpec] = {
        "score": MetricSpec(
            "1",
            "lower",
            "cue-fidelity score = error_thr + false_cue_fraction + missing_cue_fraction "
            "(design thresholds)",
            True,
        ),
        "score.error_thr": MetricSpec(
            "1", "lower", "mean perceived RMS error of the moving axes, in design thresholds"
        ),
        "score.false_cue_fraction": MetricSpec(
            "1", "lower", "fraction of the run with a perceived false cue in any axis"
        ),
        "score.missing_cue_fraction": MetricSpec(
            "1", "lower", "fraction of the run with a perceived missing cue in any axis"
        ),
        "score.measured": MetricSpec(
            "1", "lower", "the cue-fidelity score under the measured (Benson) thresholds", True
        ),
        "score.measured.error_thr": MetricSpec(
            "1", "lower", "mean perceived RMS error of the moving axes, in measured thresholds"
        ),
        "score.measured.false_cue_fraction": MetricSpec(
            "1", "lower", "fraction of the run with a perceived false cue, measured thresholds"
        ),
        "score.measured.missing_cue_fraction": MetricSpec(
            "1", "lower", "fraction of the run with a perceived missing cue, measured thresholds"
        ),
    }
    for domain, prefix, what in (("", "", "raw"), ("perceived.", "perceived ", "perceived")):
        for axis in AXES:
            unit = "m/s^2" if axis.startswith("f_") else "rad/s"
            a = f"{axis}.{domain}"
            specs[a + "rms_error"] = MetricSpec(
                unit, "lower", f"RMS of cab - aircraft, {what}", bool(domain)
            )
            specs[a + "correlation"] = MetricSpec(
                "1", "higher", f"Pearson correlation of cab with aircraft, {what}"
            )
            specs[a + "gain"] = MetricSpec(
                "1", "closer_to_1", f"least-squares scale of cab onto aircraft, {what}"
            )
            specs[a + "delay_s"] = MetricSpec(
                "s", "closer_to_0", f"cross-correlation peak lag, + = cab lags, {what}"
            )
            if domain:
                specs[a + "false_cue_count"] = MetricSpec(
                    "1", "lower", "perceived false-cue episodes (wrong sign or spurious)"
                )
                specs[a + "false_cue_time_s"] = MetricSpec(
                    "s", "lower", "total time of perceived false-cue episodes", True
                )
                specs[a + "missing_cue_count"] = MetricSpec(
                    "1", "lower", "perceived missing-cue episodes (aircraft cue not given)"
                )
                specs[a + "missing_cue_time_s"] = MetricSpec(
                    "s", "lower", "total time of perceived missing-cue episodes"
                )
            else:
                specs[a + "raw_false_cue_count"] = MetricSpec(
                    "1", "lower", "diagnostic: runs of raw samples above threshold, wrong"
                )
                specs[a + "raw_false_cue_time_s"] = MetricSpec(
                    "s", "lower", "diagnostic: time of raw samples above threshold, wrong"
                )
        o = f"overall.{domain}"
        specs[o + "correlation"] = MetricSpec(
            "1", "higher", f"per-axis correlation weighted by aircraft RMS/threshold, {what}"
        )
        specs[o + "worst_rms_error_thr"] = MetricSpec(
            "1", "lower", f"largest per-axis RMS error in perception thresholds, {what}"
        )
        fc = "false_cue_" if domain else "raw_false_cue_"
        specs[o + fc + "count"] = MetricSpec(
            "1", "lower", f"episodes with a {prefix}false cue in any axis"
        )
        specs[o + fc + "time_s"] = MetricSpec(
            "s", "lower", f"time with a {prefix}false cue in any axis, counted once", bool(domain)
        )
        if domain:
            specs[o + "missing_cue_count"] = MetricSpec(
                "1", "lower", "episodes with a perceived missing cue in any axis"
            )
            specs[o + "missing_cue_time_s"] = MetricSpec(
                "s", "lower", "time with a perceived missing cue in any axis, counted once", True
            )
    specs["tilt.peak_rad"] = MetricSpec("rad", "lower", "peak tilt-coordination angle")
    specs["tilt_rate.peak_rad_s"] = MetricSpec("rad/s", "lower", "peak tilt rate (either axis)")
    specs["tilt_rate.peak_over_limit"] = MetricSpec(
        "1", "lower", "peak tilt rate / tilt rate limit (NaN without a limit)"
    )
    specs["stroke.peak_use_pct"] = MetricSpec(
        "%", "lower", "peak actuator excursion from mid-stroke, % of half the stroke", True
    )
    specs["velocity.peak_use_pct"] = MetricSpec(
        "%", "lower", "peak actuator speed, % of the velocity limit", True
    )
    specs["acceleration.peak_use_pct"] = MetricSpec(
        "%", "lower", "peak actuator acceleration, % of the acceleration limit", True
    )
    specs["limiter.interventions"] = MetricSpec("1", "lower", "safety limiter interventions", True)
    specs["fk.residual_max_m"] = MetricSpec("m", "lower", "largest forward-kinematics residual")
    specs["data.nonfinite_samples"] = MetricSpec(
        "1", "lower", "samples with a non-finite cue, excluded from the cue metrics", True
    )
    return specs


#: Every metric :func:`~washout_sim.metrics.compute_metrics` produces, in output order.
METRIC_SPECS: Mapping[str, MetricSpec] = _catalogue()


def is_key_metric(name: str) -> bool:
    """Whether metric ``name`` judges a run (see :class:`MetricSpec`); unknown: no."""
    spec = METRIC_SPECS.get(name)
    return spec is not None and spec.key


def metric_names() -> tuple[str, ...]:
    """All metric names, in the order :func:`compute_metrics` reports them."""
    return tuple(METRIC_SPECS)


@dataclass(frozen=True, eq=False)
class MetricSet(Mapping[str, Metric]):
    """An ordered, read-only mapping of metric name -> :class:`Metric`.

    Attributes
    ----------
    metrics : dict of str to Metric
    notes : tuple of str
        Remarks on how the metrics were computed (e.g. non-finite samples excluded).
    thresholds : dict of str to float
        The perception thresholds used, per axis (SI units).
    """

    metrics: dict[str, Metric]
    notes: tuple[str, ...] = ()
    thresholds: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> Metric:
        return self.metrics[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.metrics)

    def __len__(self) -> int:
        return len(self.metrics)

    def value(self, name: str) -> float:
        """The value of metric ``name`` (NaN if undefined)."""
        return self.metrics[name].value

    def is_defined(self, name: str) -> bool:
        """Whether metric ``name`` has a finite value."""
        return math.isfinite(self.metrics[name].value)
