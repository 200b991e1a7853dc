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
    verdict_lines,
)
from washout_sim.metrics.cue import MetricOptions, compute_metrics
from washout_sim.metrics.metric import (
    BETTER,
    METRIC_SPECS,
    Metric,
    MetricSet,
    is_key_metric,
    metric_names,
)
from washout_sim.metrics.report import (
    SCHEMA_VERSION,
    format_metrics_table,
    headline,
    load_metrics_json,
    metrics_to_json,
)
from washout_sim.metrics.score import SCORE_PARTS, library_score
from washout_sim.metrics.signals import CueSignals
from washout_sim.metrics.table import format_runs_table, runs_table

__all__ = [
    "BETTER",
    "METRIC_SPECS",
    "SCHEMA_VERSION",
    "SCORE_PARTS",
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
    "is_key_metric",
    "library_score",
    "load_metrics_json",
    "load_tolerances",
    "metric_names",
    "metrics_to_json",
    "runs_table",
    "format_runs_table",
    "verdict_lines",
]
