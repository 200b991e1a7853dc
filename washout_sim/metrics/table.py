"""Several runs side by side: one column per run, the score first (``washout-sim table``).

Below the columns, per tuning (washout, algorithm, parameter hash), its library scores
(:mod:`washout_sim.metrics.score`): the geometric mean of its scores' ratios to ``paper``'s
on the same scenarios (1.0 = the seed's washout) under both threshold sets, the plain mean,
and, given the ideal drive's bounds (``--bounds FILE.json``), each scenario's share of
paper's distance to the bound that the tuning closes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from washout_sim.infra.config_error import ConfigError
from washout_sim.metrics.report import format_value
from washout_sim.metrics.score import (
    THRESHOLD_SETS,
    library_ratio,
    library_score,
    shares_closed,
)
from washout_sim.perception import AXES

__all__ = [
    "BOUND_KINDS",
    "TABLE_ROWS",
    "bounds_document",
    "format_runs_table",
    "load_bounds",
    "read_bounds",
    "runs_table",
]

#: (metric name, row label) of the table, in order.
TABLE_ROWS: tuple[tuple[str, str], ...] = (
    ("score", "score (lower is better)"),
    ("score.measured", "score, measured thresholds"),
    *((f"{a}.perceived.rms_error", f"{a} perceived RMS error") for a in AXES),
    ("overall.perceived.false_cue_time_s", "false-cue time, s"),
    ("overall.perceived.false_cue_count", "false-cue episodes"),
    ("overall.perceived.missing_cue_time_s", "missing-cue time, s"),
    ("stroke.peak_use_pct", "peak stroke use, %"),
    ("velocity.peak_use_pct", "peak velocity use, %"),
    ("acceleration.peak_use_pct", "peak acceleration use, %"),
    ("limiter.interventions", "limiter interventions"),
)

#: The tuning the library ratio is taken against.
REFERENCE = "paper"

#: Largest bounds file read, bytes (a few numbers per scenario).
_BOUNDS_MAX_BYTES = 1 << 20


#: The kinds of ideal-drive bound a bounds file may hold (``cueing.mpc.joint_bound``: the
#: axes sharing a DOF solved together; ``cueing.mpc.bound``: each axis alone).
BOUND_KINDS = ("joint", "axes-apart")


def read_bounds(path: str | Path) -> tuple[str, dict[str, dict[str, float]]]:
    """Read the ideal drive's bounds and which bound they are.

    The file (JSON) is ``{"bound": KIND, "scenarios": {scenario: {"design": b, "measured":
    b}}}`` with ``KIND`` one of :data:`BOUND_KINDS`, as ``scripts/mpc_library.py --bound
    --bounds-json FILE`` writes it (:func:`washout_sim.cueing.mpc.joint_bound.
    scenario_bound_joint`, or with ``--bound-kind axes-apart``
    :func:`washout_sim.cueing.mpc.bound.scenario_bound`); a file of the earlier form, the
    scenarios' object alone, is the axes-apart bound (all there was then).

    Returns
    -------
    kind : str
    bounds : dict
        Scenario -> threshold set -> bound.

    Raises
    ------
    ConfigError
        Unreadable, too large, not JSON, an unknown kind, or a value that is not a finite
        number >= 0 under the keys ``design`` and ``measured``.
    """
    p = Path(path)
    try:
        if p.stat().st_size > _BOUNDS_MAX_BYTES:
            raise ConfigError(f"larger than {_BOUNDS_MAX_BYTES} bytes", file=str(p))
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("file not found", file=str(p)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", file=str(p)) from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not JSON: {exc.msg}", file=str(p), line=exc.lineno) from None
    if not isinstance(data, dict):
        raise ConfigError("expected an object of scenario -> bounds", file=str(p))
    kind = "axes-apart"
    if "bound" in data or "scenarios" in data:
        if set(data) != {"bound", "scenarios"}:
            raise ConfigError('expected {"bound": kind, "scenarios": {...}}', file=str(p))
        kind = data["bound"]
        if kind not in BOUND_KINDS:
            raise ConfigError(f"must be one of {', '.join(BOUND_KINDS)}, got {kind!r}",
                              file=str(p), key="bound")  # fmt: skip
        data = data["scenarios"]
        if not isinstance(data, dict):
            raise ConfigError("expected an object of scenario -> bounds", file=str(p),
                              key="scenarios")  # fmt: skip
    out: dict[str, dict[str, float]] = {}
    for sc, b in data.items():
        if not isinstance(b, dict) or set(b) != set(THRESHOLD_SETS):
            raise ConfigError(
                f"expected {{{', '.join(f'{k!r}: number' for k in THRESHOLD_SETS)}}}",
                file=str(p),
                key=sc,
            )
        for k, v in b.items():
            ok = isinstance(v, int | float) and not isinstance(v, bool)
            if not (ok and math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"must be a finite number >= 0, got {v!r}", file=str(p),
                                  key=f"{sc}.{k}")  # fmt: skip
        out[sc] = {k: float(v) for k, v in b.items()}
    return kind, out


def load_bounds(path: str | Path) -> dict[str, dict[str, float]]:
    """Read the ideal drive's bounds: scenario -> ``{"design": b, "measured": b}``
    (:func:`read_bounds`, without the kind).

    Raises
    ------
    ConfigError
        As :func:`read_bounds`.
    """
    return read_bounds(path)[1]


def bounds_document(kind: str, bounds: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
    """The JSON object :func:`read_bounds` reads: ``{"bound": kind, "scenarios": bounds}``."""
    if kind not in BOUND_KINDS:
        raise ValueError(f"kind must be one of {', '.join(BOUND_KINDS)}, got {kind!r}")
    return {"bound": kind, "scenarios": {s: dict(b) for s, b in bounds.items()}}


def _tuning(doc: dict[str, Any]) -> str:
    """The washout's name for labels: its preset (``washout``), else the algorithm."""
    w = doc.get("washout")
    return w if isinstance(w, str) and w else doc["algorithm"]


def _platform(doc: dict[str, Any]) -> dict[str, str] | None:
    """The run's platform (``{"name", "hash"}``), or None (a document made before it)."""
    p = doc.get("platform")
    if isinstance(p, dict) and isinstance(p.get("name"), str) and isinstance(p.get("hash"), str):
        return {"name": p["name"], "hash": p["hash"]}
    return None


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def runs_table(
    docs: Sequence[dict[str, Any]], bounds: Mapping[str, Mapping[str, float]] | None = None
) -> dict[str, Any]:
    """The table of several runs as a JSON-ready dict.

    Parameters
    ----------
    docs : sequence of dict
        Validated metrics documents (:func:`~washout_sim.metrics.metrics_to_json`).
    bounds : mapping, optional
        Scenario -> threshold set -> the ideal drive's bound (:func:`load_bounds`).

    Returns
    -------
    dict
        ``{"columns": [{"scenario", "algorithm", "params_hash", "washout", "platform"}],
        "rows":
        [{"metric", "label", "unit", "values": [float | None, ...]}], "library_scores":
        [...]}``; one library entry per tuning (washout, algorithm and parameter hash):
        ``washout, algorithm, params_hash, runs``, and per threshold set (``design``,
        ``measured``) ``{"mean", "ratio", "closed": {scenario: share}}``: the mean score,
        the geometric mean of the ratios to ``paper``'s (None without a paper run on each
        of its scenarios) and the shares of paper's distance to the bound closed (empty
        without bounds). ``score`` repeats the design mean.
    """
    columns = [
        {**{k: d[k] for k in ("scenario", "algorithm", "params_hash")}, "washout": _tuning(d),
         "platform": _platform(d)}
        for d in docs
    ]  # fmt: skip
    rows = []
    for name, label in TABLE_ROWS:
        entries = [d["metrics"].get(name) for d in docs]
        unit = next((e["unit"] for e in entries if e is not None), "")
        rows.append(
            {
                "metric": name,
                "label": label,
                "unit": unit,
                "values": [None if e is None else e["value"] for e in entries],
            }
        )
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for d in docs:
        groups.setdefault((_tuning(d), d["algorithm"], d["params_hash"]), []).append(d)
    paper: dict[str, dict[str, Any]] = {}
    for d in docs:
        if _tuning(d) == REFERENCE:
            paper.setdefault(d["scenario"], d)
    libs = []
    for (tuning, alg, ph), group in groups.items():
        entry: dict[str, Any] = {
            "washout": tuning,
            "algorithm": alg,
            "params_hash": ph,
            "runs": len(group),
        }
        for ts in THRESHOLD_SETS:
            closed = {}
            if bounds is not None:
                b = {sc: v[ts] for sc, v in bounds.items()}
                shares = shares_closed(group, paper, b, thresholds=ts)
                closed = {k: _finite(v) for k, v in shares.items()}
            entry[ts] = {
                "mean": _finite(library_score(group, thresholds=ts)),
                "ratio": _finite(library_ratio(group, paper, thresholds=ts)),
                "closed": closed,
            }
        entry["score"] = entry["design"]["mean"]
        libs.append(entry)
    return {"columns": columns, "rows": rows, "library_scores": libs}


def _rig_label(p: dict[str, str] | None) -> str:
    if p is None:
        return "platform ?"
    return f"{p['name'] or 'platform'} ({p['hash'][:8]})"


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100.0 * x:.0f} %"


def _library_lines(table: dict[str, Any]) -> list[str]:
    lines = []
    for g in table["library_scores"]:
        tag = f"({g['params_hash'][:8]})" if g["params_hash"] else ""
        name = f"{g['washout']} {tag}".strip()
        d, m = g["design"], g["measured"]
        lines.append(
            f"library {name} over {g['runs']} run(s): ratio to {REFERENCE} "
            f"{format_value(d['ratio'])} (measured thresholds {format_value(m['ratio'])}); "
            f"mean score {format_value(d['mean'])} (measured {format_value(m['mean'])})"
        )
        if d["closed"]:
            shares = ", ".join(
                f"{sc} {_pct(v)} ({_pct(m['closed'].get(sc))})" for sc, v in d["closed"].items()
            )
            lines.append(f"  share of {REFERENCE}'s distance to the bound closed: {shares}")
    return lines


def format_runs_table(table: dict[str, Any], *, markdown: bool = False) -> str:
    """Text (or Markdown) form of :func:`runs_table`'s result."""
    heads = [f"{c['scenario']} / {c['washout']}" for c in table["columns"]]
    rigs = {(c.get("platform") or {}).get("hash") for c in table["columns"]}
    if len(rigs) > 1:  # runs on more than one platform: say which column is which
        heads = [h + f" @ {_rig_label(c.get('platform'))}"
                 for h, c in zip(heads, table["columns"], strict=True)]  # fmt: skip
    body = [[r["label"], *(format_value(v, r["unit"]) for v in r["values"])] for r in table["rows"]]
    lib = _library_lines(table)
    if markdown:
        lines = ["| metric | " + " | ".join(heads) + " |"]
        lines.append("|---|" + "---:|" * len(heads))
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines + [""] + [f"- {x.strip()}" for x in lib])
    widths = [max(len(x) for x in col) for col in zip(["metric", *heads], *body, strict=True)]
    fmt = [f"{{:<{widths[0]}}}", *(f"{{:>{w}}}" for w in widths[1:])]
    head = "  ".join(f.format(x) for f, x in zip(fmt, ["metric", *heads], strict=True))
    lines = [head, "-" * len(head)]
    lines += ["  ".join(f.format(x) for f, x in zip(fmt, row, strict=True)) for row in body]
    return "\n".join(lines + lib)
