"""Compare a candidate's metrics with a baseline's, with per-metric tolerances (CI gates)."""

from __future__ import annotations

import fnmatch
import math
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from washout_sim.infra.config_error import ConfigError
from washout_sim.metrics.metric import is_key_metric, metric_names
from washout_sim.metrics.report import format_value, validate_metrics_json

__all__ = [
    "Tolerance",
    "Tolerances",
    "default_tolerances",
    "load_tolerances",
    "ComparisonRow",
    "Comparison",
    "compare",
    "format_comparison",
    "check_same_scenario",
    "verdict_lines",
]

_GLOB = set("*?[")


@dataclass(frozen=True)
class Tolerance:
    """Allowed worsening of one metric: ``abs + rel * |baseline|``, in the metric's unit."""

    abs: float = 0.0
    rel: float = 0.0

    def __post_init__(self) -> None:
        for name in ("abs", "rel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0.0:
                raise ValueError(f"tolerance {name} must be a number >= 0, got {v!r}")
            if not math.isfinite(v):
                raise ValueError(f"tolerance {name} must be finite, got {v!r}")

    def allowed(self, baseline: float) -> float:
        """The allowed worsening from ``baseline``."""
        return self.abs + self.rel * abs(baseline)


def _is_pattern(key: str) -> bool:
    return bool(_GLOB & set(key))


@dataclass(frozen=True)
class Tolerances:
    """An ordered set of tolerance rules, with an optional fallback set.

    Parameters
    ----------
    rules : tuple of (str, Tolerance)
        Metric names or fnmatch patterns. For a metric, an exact name wins, then the longest
        matching pattern (the first of equal length).
    fallback : Tolerances, optional
        Searched when no rule here matches; with none, the tolerance is zero.
    """

    rules: tuple[tuple[str, Tolerance], ...] = ()
    fallback: Tolerances | None = None

    def for_metric(self, name: str) -> Tolerance:
        """The tolerance that applies to metric ``name``."""
        best: tuple[str, Tolerance] | None = None
        for key, tol in self.rules:
            if key == name:
                return tol
            if _is_pattern(key) and fnmatch.fnmatchcase(name, key):
                if best is None or len(key) > len(best[0]):
                    best = (key, tol)
        if best is not None:
            return best[1]
        if self.fallback is not None:
            return self.fallback.for_metric(name)
        return Tolerance()


def _read_toml(path: str | Path) -> tuple[dict[str, Any], str]:
    """Parse a TOML file; every failure becomes a :class:`ConfigError`."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", file=path) from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"at line (\d+)", str(exc))
        line = int(m.group(1)) if m else None
        raise ConfigError(f"TOML syntax error: {exc}", file=path, line=line) from None


def _key_line(text: str, key: str) -> int | None:
    """Best-effort 1-based line where tolerance ``key`` is written (quoted or dotted)."""
    leaf = key.rsplit(".", 1)[-1]
    candidates = (f'"{key}"', f"'{key}'", key, leaf)
    for cand in candidates:
        pat = re.compile(r"^\s*" + re.escape(cand) + r"\s*=")
        for i, ln in enumerate(text.splitlines()):
            if pat.match(ln):
                return i + 1
    return None


def _parse_rules(
    data: dict[str, Any], *, file: str | Path | None, text: str | None
) -> tuple[tuple[str, Tolerance], ...]:
    known = metric_names()
    rules: list[tuple[str, Tolerance]] = []

    def fail(key: str, reason: str) -> ConfigError:
        line = None if text is None else _key_line(text, key)
        return ConfigError(reason, file=file, line=line, key=key)

    def walk(table: dict[str, Any], prefix: str) -> None:
        for k, v in table.items():
            key = f"{prefix}.{k}" if prefix else k
            if not isinstance(v, dict):
                raise fail(key, f"expected a table like {{abs = 0.02, rel = 0.05}}, got {v!r}")
            fields = set(v)
            if fields and fields <= {"abs", "rel"}:
                if _is_pattern(key):
                    if not any(fnmatch.fnmatchcase(n, key) for n in known):
                        raise fail(key, "pattern matches no metric")
                elif key not in known:
                    raise fail(key, "unknown metric")
                try:
                    rules.append((key, Tolerance(**v)))
                except ValueError as exc:
                    raise fail(key, str(exc)) from None
            elif fields & {"abs", "rel"}:
                extra = ", ".join(sorted(fields - {"abs", "rel"}))
                raise fail(key, f"unknown key(s) {extra} (allowed: abs, rel)")
            elif not fields:
                raise fail(key, "empty tolerance (give abs and/or rel)")
            else:
                walk(v, key)  # a dotted bare key such as f_x.rms_error = {...}

    walk(data, "")
    return tuple(rules)


def default_tolerances() -> Tolerances:
    """The packaged defaults (``washout_sim/metrics/tolerances.toml``)."""
    src = resources.files("washout_sim.metrics") / "tolerances.toml"
    with resources.as_file(src) as path:
        data, text = _read_toml(path)
        return Tolerances(_parse_rules(data, file=path, text=text))


def load_tolerances(path: str | Path, *, fallback: Tolerances | None = None) -> Tolerances:
    """Read a tolerance TOML file; its rules are searched before ``fallback``.

    Parameters
    ----------
    path : str or Path
        Keys are metric names or fnmatch patterns, values ``{abs = ..., rel = ...}``, e.g.
        ``"*.correlation" = {abs = 0.02}``.
    fallback : Tolerances, optional
        Defaults to :func:`default_tolerances`.

    Raises
    ------
    ConfigError
        Unreadable file, TOML syntax, a key naming no metric, a pattern matching none,
        keys other than ``abs``/``rel``, negative or non-numeric values.
    """
    data, text = _read_toml(path)
    rules = _parse_rules(data, file=path, text=text)
    return Tolerances(rules, default_tolerances() if fallback is None else fallback)


@dataclass(frozen=True)
class ComparisonRow:
    """One metric compared.

    ``status`` is ``better``, ``worse`` or ``same``; ``not comparable`` (defined in one
    run, undefined in the other: e.g. a delay that only one run has), ``missing`` (not in
    the candidate), ``new`` (not in the baseline) or ``incompatible`` (unit or direction
    changed). ``allowed`` is the tolerated worsening; ``delta`` is candidate - baseline.
    ``key``: whether the metric judges a run; only key metrics regress on a worsening.
    """

    metric: str
    baseline: float | None
    candidate: float | None
    delta: float | None
    status: str
    regressed: bool
    unit: str
    better: str
    allowed: float | None = None
    key: bool = False


@dataclass(frozen=True)
class Comparison:
    """Result of :func:`compare`: every row, the regressed metric names, and notes."""

    rows: tuple[ComparisonRow, ...]
    regressions: tuple[str, ...]
    notes: tuple[str, ...] = ()
    baseline_label: str = ""
    candidate_label: str = ""

    @property
    def passed(self) -> bool:
        """Whether no metric regressed."""
        return not self.regressions

    def row(self, name: str) -> ComparisonRow | None:
        """The row of metric ``name``, or None."""
        return next((r for r in self.rows if r.metric == name), None)


def _badness(x: float, better: str) -> float:
    if better == "lower":
        return x
    if better == "higher":
        return -x
    if better == "closer_to_1":
        return abs(x - 1.0)
    return abs(x)  # closer_to_0


def _row(name: str, b: dict[str, Any], c: dict[str, Any], tol: Tolerance) -> ComparisonRow:
    bv, cv = b["value"], c["value"]
    unit, better = b["unit"], b["better"]
    key = is_key_metric(name)
    delta = None if bv is None or cv is None else cv - bv
    if c["unit"] != unit or c["better"] != better:
        return ComparisonRow(name, bv, cv, delta, "incompatible", True, unit, better, key=key)
    if bv is None or cv is None:
        # Undefined is not a value: a change between null and a number is neither better
        # nor worse (a delay found in one run only says nothing about cueing).
        status = "same" if bv is None and cv is None else "not comparable"
        return ComparisonRow(name, bv, cv, None, status, False, unit, better, key=key)
    allowed = tol.allowed(bv)
    worsening = _badness(cv, better) - _badness(bv, better)
    eps = 1e-12 * max(1.0, abs(bv), abs(cv))
    status = "worse" if worsening > eps else "better" if worsening < -eps else "same"
    regressed = key and status == "worse" and worsening > allowed
    return ComparisonRow(name, bv, cv, delta, status, regressed, unit, better, allowed, key)


def _label(doc: dict[str, Any]) -> str:
    return f"{doc['scenario']} / {doc['algorithm']} / {doc['params_hash']}"


def compare(
    baseline: dict[str, Any], candidate: dict[str, Any], tolerances: Tolerances | None = None
) -> Comparison:
    """Compare two metrics documents (the dicts of :func:`metrics_to_json`).

    Parameters
    ----------
    baseline, candidate : dict
        Validated like :func:`load_metrics_json` does.
    tolerances : Tolerances, optional
        Defaults to :func:`default_tolerances`.

    Returns
    -------
    Comparison
        Rows in baseline order, then metrics new in the candidate. A metric missing from
        the candidate or changed in unit or direction is a regression; a new metric, or
        one defined in only one of the two runs, is reported only ("not comparable").
        Otherwise a key metric (:func:`~washout_sim.metrics.is_key_metric`) regresses
        when it is worse by more than its tolerance; diagnostics never regress.
    """
    validate_metrics_json(baseline)
    validate_metrics_json(candidate)
    tol = default_tolerances() if tolerances is None else tolerances
    bm, cm = baseline["metrics"], candidate["metrics"]
    rows = []
    for name, b in bm.items():
        if name not in cm:
            rows.append(
                ComparisonRow(
                    name,
                    b["value"],
                    None,
                    None,
                    "missing",
                    True,
                    b["unit"],
                    b["better"],
                    key=is_key_metric(name),
                )
            )
        else:
            rows.append(_row(name, b, cm[name], tol.for_metric(name)))
    for name, c in cm.items():
        if name not in bm:
            rows.append(
                ComparisonRow(
                    name,
                    None,
                    c["value"],
                    None,
                    "new",
                    False,
                    c["unit"],
                    c["better"],
                    key=is_key_metric(name),
                )
            )
    notes = []
    if baseline["scenario"] != candidate["scenario"]:
        notes.append(
            f"different scenarios: baseline {baseline['scenario']!r}, "
            f"candidate {candidate['scenario']!r}"
        )
    return Comparison(
        tuple(rows),
        tuple(r.metric for r in rows if r.regressed),
        tuple(notes),
        _label(baseline),
        _label(candidate),
    )


def verdict_lines(c: Comparison) -> list[str]:
    """The verdict of a comparison: PASS/FAIL, the score and its change, the regressions.

    Parameters
    ----------
    c : Comparison

    Returns
    -------
    list of str
    """
    lines = []
    if c.passed:
        lines.append("PASS: no key metric regressed")
    else:
        lines.append(f"FAIL: {len(c.regressions)} regression(s)")
    s = c.row("score")
    if s is not None:
        if s.baseline is not None and s.candidate is not None:
            word = {"better": "better", "worse": "worse", "same": "unchanged"}.get(s.status, "")
            lines.append(
                f"score (lower is better): {format_value(s.baseline)} -> "
                f"{format_value(s.candidate)} ({s.delta:+.4g}, {word})"
            )
        else:
            lines.append(
                f"score: {format_value(s.baseline)} -> {format_value(s.candidate)} ({s.status})"
            )
    for name in c.regressions:
        r = c.row(name)
        if r is None:
            continue
        if r.status in ("missing", "incompatible"):
            lines.append(f"  regressed: {name}: {r.status}")
        else:
            lines.append(
                f"  regressed: {name}: {format_value(r.baseline, r.unit)} -> "
                f"{format_value(r.candidate, r.unit)} {r.unit} "
                f"(allowed worsening {format_value(r.allowed)})"
            )
    return lines


def format_comparison(
    c: Comparison, *, only_changed: bool = False, diagnostics: bool = False
) -> str:
    """The verdict (PASS/FAIL, score, regressions), then a table of the metrics.

    Parameters
    ----------
    c : Comparison
    only_changed : bool
        Leave out rows whose status is ``same``.
    diagnostics : bool
        Include the diagnostic (non-key) metrics in the table (default: key metrics only).
    """
    head = f"{'metric':<34} {'baseline':>11} {'candidate':>11} {'delta':>11} {'allowed':>9}  status"
    lines = verdict_lines(c)
    if c.baseline_label:
        lines += [f"baseline:  {c.baseline_label}", f"candidate: {c.candidate_label}"]
    lines += [f"note: {n}" for n in c.notes]
    lines += ["", head, "-" * len(head)]
    for r in c.rows:
        if only_changed and r.status == "same":
            continue
        if not diagnostics and not r.key:
            continue
        allowed = "" if r.allowed is None else format_value(r.allowed)
        flag = "  REGRESSION" if r.regressed else "" if r.key else "  (diagnostic)"
        lines.append(
            f"{r.metric:<34} {format_value(r.baseline, r.unit):>11} "
            f"{format_value(r.candidate, r.unit):>11} {format_value(r.delta):>11} "
            f"{allowed:>9}  {r.status}{flag}"
        )
    return "\n".join(lines)


def check_same_scenario(
    baseline: dict[str, Any], candidate: dict[str, Any], *, file: str | None = None
) -> None:
    """Refuse to compare metrics of two different scenarios (a CI gate set up wrongly).

    Parameters
    ----------
    baseline, candidate : dict
        Validated metrics documents (:func:`~washout_sim.metrics.load_metrics_json`).
    file : str, optional
        The candidate's file, for the error.

    Raises
    ------
    ConfigError
        If their ``scenario`` differ (``--allow-different-scenarios`` skips this check).
    """
    b, c = baseline.get("scenario"), candidate.get("scenario")
    if b != c:
        raise ConfigError(
            f"is of scenario {c!r}, the baseline of {b!r}: give --allow-different-scenarios "
            "to compare them anyway",
            file=file,
            key="scenario",
        )
