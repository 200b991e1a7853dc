"""One cue-fidelity score per run, and the library score over many runs (lower is better).

Formula (project choice, built from the literature's ingredients; no published weighting
was available)::

    score = E + F + U
    E = mean over the axes that move of  perceived RMS error / scoring threshold
    F = perceived false-cue time (any axis, counted once) / run duration
    U = max(peak stroke, velocity, acceleration use) / 100 %

- E: per-channel RMS error of the perceived cues (Khusro et al. 2020, Vehicles 2(4):625),
  in units of the perception threshold (the design values of
  :func:`~washout_sim.perception.scoring_thresholds`), so that axes of different units add
  up: 1 means an error as large as the smallest cue a pilot notices. "Axes that move": the
  aircraft's perceived cue has an RMS deviation of at least ``activity_floor`` times the
  measured threshold; if no axis moves, all six count.
- F: the fraction of the run with a false cue (REFERENCE.md: wrong-sign or above-threshold
  cues that the aircraft did not have), as episodes (:func:`false_cue_episodes`).
- U: workspace use (REFERENCE.md lists it beside error and delay): how close the drive came
  to the platform's limits, 1 at a limit.

A perfect, motionless drive of a still aircraft scores 0. The library score is the mean of
the runs' scores (each scenario weighs the same).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from washout_sim.perception import AXES

__all__ = ["SCORE_PARTS", "score_parts", "library_score"]

#: Metric names of the score and its three terms, in output order.
SCORE_PARTS: tuple[str, ...] = (
    "score",
    "score.error_thr",
    "score.false_cue_fraction",
    "score.workspace_use",
)


def score_parts(
    values: Mapping[str, float],
    moving: Iterable[str],
    thresholds: Mapping[str, float],
    duration_s: float,
) -> dict[str, float]:
    """The score and its terms from a run's metric values.

    Parameters
    ----------
    values : mapping of str to float
        Metric values by name (``{axis}.perceived.rms_error``,
        ``overall.perceived.false_cue_time_s``, ``*.peak_use_pct``).
    moving : iterable of str
        Axes (:data:`~washout_sim.perception.AXES` names) in which the aircraft moves.
    thresholds : mapping of str to float
        Scoring threshold per axis, SI.
    duration_s : float
        Run duration, s (> 0).

    Returns
    -------
    dict of str to float
        Keyed by :data:`SCORE_PARTS`.
    """
    axes = [a for a in AXES if a in set(moving)] or list(AXES)
    err = [values[f"{a}.perceived.rms_error"] / thresholds[a] for a in axes]
    err = [e for e in err if math.isfinite(e)]
    e = float(np.mean(err)) if err else math.nan
    f = values["overall.perceived.false_cue_time_s"] / duration_s
    use = [values[f"{k}.peak_use_pct"] for k in ("stroke", "velocity", "acceleration")]
    use = [u for u in use if math.isfinite(u)]
    u = max(use) / 100.0 if use else math.nan
    return {
        "score": e + f + u,
        "score.error_thr": e,
        "score.false_cue_fraction": f,
        "score.workspace_use": u,
    }


def library_score(docs: Iterable[Mapping[str, Any]]) -> float:
    """Mean score of several runs (metrics JSON documents), NaN if any run has none.

    Parameters
    ----------
    docs : iterable of dict
        Documents of :func:`~washout_sim.metrics.metrics_to_json`, one per scenario.

    Returns
    -------
    float
    """
    scores = []
    for doc in docs:
        v = doc["metrics"].get("score", {}).get("value")
        scores.append(math.nan if v is None else float(v))
    if not scores:
        return math.nan
    return float(np.mean(scores))
