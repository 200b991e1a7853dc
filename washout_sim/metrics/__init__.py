"""Cue metrics (raw and perceived), their JSON form, and baseline comparison for CI."""

from washout_sim.metrics.compare import (
    Comparison,
    ComparisonRow,
    Tolerance,
    Tolerances,
    compare,
    default_tolerances,
    format_comparison,
    load_tolerances,
)
from washout_sim.metrics.cue import MetricOptions, compute_metrics
from washout_sim.metrics.metric import BETTER, METRIC_SPECS, Metric, MetricSet, metric_names
from washout_sim.metrics.report import (
    SCHEMA_VERSION,
    format_metrics_table,
    headline,
    load_metrics_json,
    metrics_to_json,
)
from washout_sim.metrics.signals import CueSignals

__all__ = [
    "BETTER",
    "METRIC_SPECS",
    "SCHEMA_VERSION",
    "Comparison",
    "ComparisonRow",
    "CueSignals",
    "Metric",
    "MetricOptions",
    "MetricSet",
    "Tolerance",
    "Tolerances",
    "compare",
    "compute_metrics",
    "default_tolerances",
    "format_comparison",
    "format_metrics_table",
    "headline",
    "load_metrics_json",
    "load_tolerances",
    "metric_names",
    "metrics_to_json",
]
