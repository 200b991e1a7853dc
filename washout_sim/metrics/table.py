"""Several runs side by side: one column per run, the score first (``washout-sim table``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from washout_sim.metrics.report import format_value
from washout_sim.metrics.score import library_score
from washout_sim.perception import AXES

__all__ = ["TABLE_ROWS", "runs_table", "format_runs_table"]

#: (metric name, row label) of the table, in order.
TABLE_ROWS: tuple[tuple[str, str], ...] = (
    ("score", "score (lower is better)"),
    *((f"{a}.perceived.rms_error", f"{a} perceived RMS error") for a in AXES),
    ("overall.perceived.false_cue_time_s", "false-cue time, s"),
    ("overall.perceived.false_cue_count", "false-cue episodes"),
    ("stroke.peak_use_pct", "peak stroke use, %"),
    ("velocity.peak_use_pct", "peak velocity use, %"),
    ("acceleration.peak_use_pct", "peak acceleration use, %"),
    ("limiter.interventions", "limiter interventions"),
)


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


def runs_table(docs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The table of several runs as a JSON-ready dict.

    Parameters
    ----------
    docs : sequence of dict
        Validated metrics documents (:func:`~washout_sim.metrics.metrics_to_json`).

    Returns
    -------
    dict
        ``{"columns": [{"scenario", "algorithm", "params_hash", "washout", "platform"}],
        "rows":
        [{"metric", "label", "unit", "values": [float | None, ...]}], "library_scores":
        [{"washout", "algorithm", "params_hash", "runs", "score"}]}``; one library score per
        tuning (washout, algorithm and parameter hash), the mean of its runs' scores.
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
    libs = []
    for (tuning, alg, ph), group in groups.items():
        s = library_score(group)
        libs.append(
            {
                "washout": tuning,
                "algorithm": alg,
                "params_hash": ph,
                "runs": len(group),
                "score": s if math.isfinite(s) else None,
            }
        )
    return {"columns": columns, "rows": rows, "library_scores": libs}


def _rig_label(p: dict[str, str] | None) -> str:
    if p is None:
        return "platform ?"
    return f"{p['name'] or 'platform'} ({p['hash'][:8]})"


def format_runs_table(table: dict[str, Any], *, markdown: bool = False) -> str:
    """Text (or Markdown) form of :func:`runs_table`'s result."""
    heads = [f"{c['scenario']} / {c['washout']}" for c in table["columns"]]
    rigs = {(c.get("platform") or {}).get("hash") for c in table["columns"]}
    if len(rigs) > 1:  # runs on more than one platform: say which column is which
        heads = [h + f" @ {_rig_label(c.get('platform'))}"
                 for h, c in zip(heads, table["columns"], strict=True)]  # fmt: skip
    body = [[r["label"], *(format_value(v, r["unit"]) for v in r["values"])] for r in table["rows"]]
    lib = []
    for g in table["library_scores"]:
        tag = f"({g['params_hash'][:8]})" if g["params_hash"] else ""
        name = f"{g['washout']} {tag}".strip()
        lib.append(f"library score {name}: {format_value(g['score'])} over {g['runs']} run(s)")
    if markdown:
        lines = ["| metric | " + " | ".join(heads) + " |"]
        lines.append("|---|" + "---:|" * len(heads))
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines + [""] + [f"- {x}" for x in lib])
    widths = [max(len(x) for x in col) for col in zip(["metric", *heads], *body, strict=True)]
    fmt = [f"{{:<{widths[0]}}}", *(f"{{:>{w}}}" for w in widths[1:])]
    head = "  ".join(f.format(x) for f, x in zip(fmt, ["metric", *heads], strict=True))
    lines = [head, "-" * len(head)]
    lines += ["  ".join(f.format(x) for f, x in zip(fmt, row, strict=True)) for row in body]
    return "\n".join(lines + lib)
