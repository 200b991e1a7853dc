"""Metric sets as JSON (baselines, CI artefacts) and as text (tables, headline lines)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from washout_sim.infra.config_error import ConfigError
from washout_sim.metrics.metric import BETTER, MetricSet

__all__ = [
    "SCHEMA_VERSION",
    "metrics_to_json",
    "load_metrics_json",
    "validate_metrics_json",
    "format_metrics_table",
    "format_value",
    "headline",
]

#: Version of the metrics JSON layout; bump it when the layout changes incompatibly.
SCHEMA_VERSION = 2  # 2: score, perceived false-cue episodes, raw_false_cue_* diagnostics


def _json_value(v: float) -> float | None:
    # JSON has no NaN: an undefined metric is null.
    return v if math.isfinite(v) else None


def metrics_to_json(
    ms: MetricSet, *, scenario: str, algorithm: str, params_hash: str, washout: str = "",
    platform: dict | None = None,
) -> dict[str, Any]:  # fmt: skip
    """The JSON-ready form of a metric set.

    Parameters
    ----------
    ms : MetricSet
    scenario, algorithm : str
        Scenario name and washout algorithm name.
    params_hash : str
        Hash of all parameters of the run (identifies the tuning).
    washout : str
        The washout parameter set's base (a preset name such as ``simona``), for labels.
    platform : dict, optional
        ``{"name", "hash"}`` of the run's platform
        (:func:`~washout_sim.platform.identity.run_platform`); the key ``platform`` then.

    Returns
    -------
    dict
        ``{"schema_version": 2, "scenario", "algorithm", "params_hash", "washout",
        "notes": [...],
        "metrics": {name: {"value": float | None, "unit": str, "better": str}}}``;
        undefined values are ``None`` (JSON ``null``).
    """
    doc = {
        "schema_version": SCHEMA_VERSION,
        "scenario": str(scenario),
        "algorithm": str(algorithm),
        "params_hash": str(params_hash),
        "washout": str(washout),
        "notes": list(ms.notes),
        "metrics": {
            name: {"value": _json_value(m.value), "unit": m.unit, "better": m.better}
            for name, m in ms.items()
        },
    }
    if platform is not None:
        doc["platform"] = {"name": str(platform["name"]), "hash": str(platform["hash"])}
    return doc


def validate_metrics_json(doc: Any, *, file: str | Path | None = None) -> dict[str, Any]:
    """Check the layout of a metrics document; return it, or raise :class:`ConfigError`."""

    def bad(reason: str, key: str | None = None) -> ConfigError:
        return ConfigError(reason, file=file, key=key)

    if not isinstance(doc, dict):
        raise bad(f"expected a JSON object, got {type(doc).__name__}")
    for key in ("schema_version", "scenario", "algorithm", "params_hash", "metrics"):
        if key not in doc:
            raise bad("missing required key", key)
    version = doc["schema_version"]
    if version != SCHEMA_VERSION or isinstance(version, bool):
        raise bad(
            f"unsupported schema version {version!r} (expected {SCHEMA_VERSION})", "schema_version"
        )
    for key in ("scenario", "algorithm", "params_hash"):
        if not isinstance(doc[key], str):
            raise bad(f"expected a string, got {type(doc[key]).__name__}", key)
    notes = doc.get("notes", [])
    if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
        raise bad("expected a list of strings", "notes")
    metrics = doc["metrics"]
    if not isinstance(metrics, dict):
        raise bad(f"expected an object, got {type(metrics).__name__}", "metrics")
    for name, entry in metrics.items():
        key = f"metrics.{name}"
        if not isinstance(entry, dict):
            raise bad("expected an object with value, unit, better", key)
        for field in ("value", "unit", "better"):
            if field not in entry:
                raise bad(f"missing {field!r}", key)
        v = entry["value"]
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise bad(f"value must be a number or null, got {v!r}", key)
        if v is not None and not math.isfinite(v):
            raise bad(f"value must be finite or null, got {v!r}", key)
        if not isinstance(entry["unit"], str):
            raise bad("unit must be a string", key)
        if entry["better"] not in BETTER:
            raise bad(f"better must be one of {', '.join(BETTER)}, got {entry['better']!r}", key)
    return doc


def load_metrics_json(path: str | Path) -> dict[str, Any]:
    """Read and validate a metrics JSON file (as written from :func:`metrics_to_json`).

    Raises
    ------
    ConfigError
        Unreadable file, bad JSON (with its line), missing keys, wrong schema version or a
        malformed metric entry.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file=path) from None
    except UnicodeDecodeError:  # e.g. an .mcap given where the JSON belongs
        raise ConfigError(
            "not a metrics JSON file (binary, not UTF-8 text; see 'washout-sim metrics --json')",
            file=path,
        ) from None
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc}", file=path) from None
    try:
        # NaN/Infinity are not JSON; refuse them rather than accept Python's extension.
        doc = json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        raise ConfigError(
            f"invalid JSON: {exc.msg} (column {exc.colno})", file=path, line=exc.lineno
        ) from None
    except ValueError as exc:
        raise ConfigError(f"invalid JSON: {exc}", file=path) from None
    return validate_metrics_json(doc, file=path)


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not valid JSON (use null for an undefined value)")


def format_value(v: float | None, unit: str = "") -> str:
    """A metric value for tables: 4 significant digits, ``n/a`` when undefined."""
    if v is None or not math.isfinite(v):
        return "n/a"
    if unit == "1" and float(v).is_integer() and abs(v) < 1e9:
        return f"{int(v)}"
    return f"{v:.4g}"


def format_metrics_table(ms: MetricSet) -> str:
    """A text table of a metric set, grouped by axis (the part of the name before the dot).

    Within a cue axis, raw and perceived values sit side by side.
    """
    groups: dict[str, list[str]] = {}
    for name in ms:
        group, _, rest = name.partition(".")
        groups.setdefault(group, []).append(rest)
    lines = [f"{'metric':<30} {'raw':>11} {'perceived':>11}  {'unit':<6} better"]
    lines.append("-" * len(lines[0]))
    for group, rests in groups.items():
        lines.append(f"[{group}]")
        for rest in rests:
            if rest.startswith("perceived."):
                base = rest.removeprefix("perceived.")
                if f"{group}.{base}" in ms.metrics:
                    continue  # shown beside its raw twin
                m = ms[f"{group}.{rest}"]  # perceived only (false-cue episodes)
                v = format_value(m.value, m.unit)
                lines.append(f"  {base:<28} {'':>11} {v:>11}  {m.unit:<6} {m.better}")
                continue
            m = ms[f"{group}.{rest}" if rest else group]
            p = ms.metrics.get(f"{group}.perceived.{rest}")
            pv = format_value(p.value, p.unit) if p is not None else ""
            label = rest or "value"
            v = format_value(m.value, m.unit)
            lines.append(f"  {label:<28} {v:>11} {pv:>11}  {m.unit:<6} {m.better}")
    for note in ms.notes:
        lines.append(f"note: {note}")
    return "\n".join(lines)


def headline(ms: MetricSet) -> list[str]:
    """Five to seven short lines that sum a run up (for the end of ``fly`` and ``metrics``).

    The cue-fidelity score comes first.
    """
    v = ms.value
    lines = [
        "score {} (lower is better) = error {} + false {} + missing {}; measured thr. {}".format(
            format_value(v("score")),
            format_value(v("score.error_thr")),
            format_value(v("score.false_cue_fraction")),
            format_value(v("score.missing_cue_fraction")),
            format_value(v("score.measured")),
        ),
        "cue correlation: raw {}, perceived {}".format(
            format_value(v("overall.correlation")), format_value(v("overall.perceived.correlation"))
        ),
    ]
    worst, worst_ratio = None, -1.0
    for axis, thr in ms.thresholds.items():
        rms = v(f"{axis}.rms_error")
        if math.isfinite(rms) and rms / thr > worst_ratio:
            worst, worst_ratio = axis, rms / thr
    if worst is not None:
        unit = ms[f"{worst}.rms_error"].unit
        lines.append(
            f"worst raw RMS error: {worst} {format_value(v(f'{worst}.rms_error'))} {unit} "
            f"({worst_ratio:.3g} x threshold)"
        )
    lines.append(
        "false cues (perceived): {} s in {} episodes; missing cues {} s in {}".format(
            format_value(v("overall.perceived.false_cue_time_s")),
            format_value(v("overall.perceived.false_cue_count"), "1"),
            format_value(v("overall.perceived.missing_cue_time_s")),
            format_value(v("overall.perceived.missing_cue_count"), "1"),
        )
    )
    lines.append(
        "peak use: stroke {} %, velocity {} %, acceleration {} %".format(
            format_value(v("stroke.peak_use_pct")),
            format_value(v("velocity.peak_use_pct")),
            format_value(v("acceleration.peak_use_pct")),
        )
    )
    limiter = f"limiter interventions: {format_value(v('limiter.interventions'), '1')}"
    ratio = v("tilt_rate.peak_over_limit")
    if math.isfinite(ratio):
        limiter += f"; peak tilt rate {100.0 * ratio:.3g} % of limit"
    lines.append(limiter)
    if v("data.nonfinite_samples") > 0:
        lines.append(
            f"warning: {format_value(v('data.nonfinite_samples'), '1')} non-finite samples excluded"
        )
    return lines
