"""Cue metrics (raw and perceived), their JSON form, and baseline comparison for CI."""

from washout_sim._lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim._lazy)
_EXPORTS = {
    "Comparison": ".compare",
    "ComparisonRow": ".compare",
    "Tolerance": ".compare",
    "Tolerances": ".compare",
    "compare": ".compare",
    "default_tolerances": ".compare",
    "format_comparison": ".compare",
    "load_tolerances": ".compare",
    "MetricOptions": ".cue",
    "compute_metrics": ".cue",
    "BETTER": ".metric",
    "METRIC_SPECS": ".metric",
    "Metric": ".metric",
    "MetricSet": ".metric",
    "metric_names": ".metric",
    "SCHEMA_VERSION": ".report",
    "format_metrics_table": ".report",
    "headline": ".report",
    "load_metrics_json": ".report",
    "metrics_to_json": ".report",
    "CueSignals": ".signals",
}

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

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
