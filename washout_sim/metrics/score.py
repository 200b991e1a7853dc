"""One cue-fidelity score per run, and the library scores over many runs (lower is better).

The score measures *cueing*: how far the pilot's perceived motion in the cab is from what
the aircraft's would be. It does not reward or penalise the platform for moving or for
standing still; the platform's limits are constraints, and they hold at every step already
(the smooth limiter and the guards; interventions are a key metric of ``compare``)::

    score = E + F + M
    E = mean over the axes that move of  perceived RMS error / threshold
    F = time with a perceived false cue   (any axis, counted once) / run duration
    M = time with a perceived missing cue (any axis, counted once) / run duration

Why each term is there:

- **E, first and largest**: per-channel RMS error of the perceived cues (Khusro et al.
  2020, Vehicles 2(4):625), in units of the perception threshold so that axes of different
  units add up: 1 means an error as large as the smallest cue a pilot notices. "Axes that
  move": the aircraft's perceived cue has an RMS deviation of at least ``activity_floor``
  times the measured threshold; if no axis moves, all six count. A cab that gives the
  aircraft's perceived cues exactly has E = 0; a cab that does not move has E = the
  aircraft's perceived RMS deviation in thresholds.
- **F, false cues**: cues the pilot feels that the aircraft does not give -- the cab's
  perceived cue above threshold while the aircraft's is below it, or above it with the
  opposite sign (:func:`~washout_sim.metrics.cue.false_cue_episodes`).
- **M, missing cues**: cues the aircraft gives that the pilot does not feel -- the
  aircraft's perceived cue above threshold while the cab's is below it, or of the opposite
  sign (the same episodes with the roles of aircraft and cab exchanged). A motionless
  platform has no false cues, only missing ones; without M the score cannot tell "no
  motion" from "good motion" on the cues it drops. A reversed cue above threshold on both
  sides is both: it withholds the aircraft's cue and gives a wrong one.

F and M are the first two of the four classes of motion-cueing error of Grant & Reid
(1997): false cues, missing cues, scaled cues and phase errors; scaled cues and phase
errors are what E measures. Both are fractions of the run (0..1, episodes of at least
``false_cue_min_s`` with hysteresis), so that a whole run with a missing cue counts as
much as an error of one threshold in E. The weighting (each term once) is a project
choice; no published weighting was available.

Workspace use is not a term: a score that rewards an unused workspace prefers a platform
that does not move (issue 27: with ``U = peak use`` a drive with every gain 0 beat the
seed's washout on 6 of 7 scenarios).

The score is reported under both threshold sets of
:mod:`washout_sim.perception.thresholds`: ``score`` with the design values (the washout
design's; see there why), ``score.measured`` with Benson's measured ones.

Library scores, each scenario weighing the same:

- the *ratio* (:func:`library_ratio`): the geometric mean over the scenarios of each
  scenario's score divided by the ``paper`` preset's on the same scenario (1.0 = the seed's
  washout, lower is better; a scenario no platform can cue, such as a sustained 4 g, no
  longer decides it);
- per scenario, the ratios themselves (:func:`score_ratios`);
- per scenario, the *share closed* (:func:`shares_closed`): ``(paper - drive) / (paper -
  bound)``, the share of paper's distance to the ideal drive's lower bound
  (:mod:`washout_sim.cueing.mpc.bound`) that the drive closes (1 = at the bound, 0 = paper, < 0 =
  worse than paper);
- the plain mean of the scores (:func:`library_score`), kept for reference.

References
----------
Grant, P. R., & Reid, L. D. (1997). Motion washout filter tuning: Rules and requirements.
Journal of Aircraft, 34(2), 145-151.

Khusro et al. (2020). Vehicles, 2(4), 625 (as REFERENCE.md cites it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from washout_sim.perception import AXES

__all__ = [
    "SCORE_PARTS",
    "THRESHOLD_SETS",
    "score_name",
    "score_parts",
    "library_score",
    "library_ratio",
    "ratio_mean",
    "score_ratios",
    "shares_closed",
]

#: Threshold sets the score is reported under: name -> metric-name prefix.
THRESHOLD_SETS: Mapping[str, str] = {"design": "score", "measured": "score.measured"}

_TERMS = ("error_thr", "false_cue_fraction", "missing_cue_fraction")


def score_name(thresholds: str = "design") -> str:
    """The metric name of the score under a threshold set (``design`` or ``measured``).

    Raises
    ------
    ValueError
        Another set.
    """
    try:
        return THRESHOLD_SETS[thresholds]
    except KeyError:
        raise ValueError(f"thresholds must be one of {', '.join(THRESHOLD_SETS)}") from None


#: Metric names of the score and its terms under both threshold sets, in output order.
SCORE_PARTS: tuple[str, ...] = tuple(
    name for p in THRESHOLD_SETS.values() for name in (p, *(f"{p}.{t}" for t in _TERMS))
)


def score_parts(
    errors: Mapping[str, float],
    moving: Iterable[str],
    thresholds: Mapping[str, float],
    false_cue_s: Mapping[str, float],
    missing_cue_s: Mapping[str, float],
    duration_s: float,
    *,
    name: str = "score",
) -> dict[str, float]:
    """The score and its terms (module docstring) from a run's perceived figures.

    Parameters
    ----------
    errors : mapping of str to float
        Perceived RMS error per axis (:data:`~washout_sim.perception.AXES`), SI.
    moving : iterable of str
        Axes in which the aircraft moves (E averages over them).
    thresholds : mapping of str to float
        Threshold per axis, SI.
    false_cue_s, missing_cue_s : mapping of str to float
        Per axis, the time of its perceived false (missing) cue episodes under
        ``thresholds``, s.
    duration_s : float
        Run duration, s (> 0).
    name : str
        The score's metric name; the terms are ``{name}.error_thr``,
        ``{name}.false_cue_fraction`` and ``{name}.missing_cue_fraction``.

    Returns
    -------
    dict of str to float
    """
    axes = [a for a in AXES if a in set(moving)] or list(AXES)
    err = [errors[a] / thresholds[a] for a in axes]
    err = [e for e in err if math.isfinite(e)]
    e = float(np.mean(err)) if err else math.nan
    # false cues: any of the six channels can give one; missing cues: only a channel the
    # aircraft moves in has a cue to miss (the axes E averages over)
    f = sum(false_cue_s[a] for a in AXES) / (len(AXES) * duration_s)
    m = sum(missing_cue_s[a] for a in axes) / (len(axes) * duration_s)
    return {
        name: e + f + m,
        f"{name}.error_thr": e,
        f"{name}.false_cue_fraction": f,
        f"{name}.missing_cue_fraction": m,
    }


def _score(doc: Mapping[str, Any], name: str) -> float:
    v = doc["metrics"].get(name, {}).get("value")
    return math.nan if v is None else float(v)


def library_score(docs: Iterable[Mapping[str, Any]], *, thresholds: str = "design") -> float:
    """Mean score of several runs (metrics JSON documents), NaN if any run has none.

    Parameters
    ----------
    docs : iterable of dict
        Documents of :func:`~washout_sim.metrics.metrics_to_json`, one per scenario.
    thresholds : str
        ``design`` (``score``) or ``measured`` (``score.measured``).

    Returns
    -------
    float
    """
    name = score_name(thresholds)
    scores = [_score(d, name) for d in docs]
    return float(np.mean(scores)) if scores else math.nan


def _paper_score(paper: Mapping[str, Mapping[str, Any]], scenario: str, name: str) -> float:
    """The ``paper`` run's score ``name`` of ``scenario`` (NaN where paper has no run)."""
    p = paper.get(scenario)
    return math.nan if p is None else _score(p, name)


def score_ratios(
    docs: Sequence[Mapping[str, Any]],
    paper: Mapping[str, Mapping[str, Any]],
    *,
    thresholds: str = "design",
) -> dict[str, float]:
    """Each run's score divided by the ``paper`` run's of the same scenario.

    Parameters
    ----------
    docs : sequence of dict
        Metrics documents of one drive.
    paper : mapping of str to dict
        Scenario -> the ``paper`` preset's metrics document.
    thresholds : str
        ``design`` or ``measured``.

    Returns
    -------
    dict of str to float
        Scenario -> ratio; NaN where paper has no run or a score of 0.
    """
    name = score_name(thresholds)
    out = {}
    for d in docs:
        ps = _paper_score(paper, d["scenario"], name)
        out[d["scenario"]] = _score(d, name) / ps if math.isfinite(ps) and ps > 0 else math.nan
    return out


def library_ratio(
    docs: Sequence[Mapping[str, Any]],
    paper: Mapping[str, Mapping[str, Any]],
    *,
    thresholds: str = "design",
) -> float:
    """The library ratio: the geometric mean of :func:`score_ratios` (1.0 = paper).

    NaN if any run has no ratio (or no run is given).
    """
    return ratio_mean(list(score_ratios(docs, paper, thresholds=thresholds).values()))


def ratio_mean(ratios: Sequence[float], weights: Sequence[float] | None = None) -> float:
    """The (weighted) geometric mean of score ratios: the library score's one formula.

    Parameters
    ----------
    ratios : sequence of float
        Per scenario, a score divided by ``paper``'s.
    weights : sequence of float, optional
        Per scenario (``tune``'s ``[objective] weights``); default: all equal.

    Returns
    -------
    float
        NaN if there is no ratio or any is not finite and positive.

    Examples
    --------
    >>> round(ratio_mean([0.5, 2.0]), 12), round(ratio_mean([0.5, 2.0], [3.0, 1.0]), 12)
    (1.0, 0.707106781187)
    """
    r = np.asarray(ratios, dtype=float)
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float)
    if r.size == 0 or not np.all(np.isfinite(r) & (r > 0)):
        return math.nan
    return float(np.exp(np.sum(w * np.log(r)) / np.sum(w)))


def shares_closed(
    docs: Sequence[Mapping[str, Any]],
    paper: Mapping[str, Mapping[str, Any]],
    bounds: Mapping[str, float],
    *,
    thresholds: str = "design",
) -> dict[str, float]:
    """Per scenario, the share of paper's distance to the ideal drive's bound a run closes.

    ``(paper - run) / (paper - bound)``: 1 at the bound, 0 = paper's score, negative when
    worse than paper. NaN where paper or the bound is missing, or paper is at the bound.

    Parameters
    ----------
    docs, paper
        As :func:`score_ratios`.
    bounds : mapping of str to float
        Scenario -> lower bound of the score under ``thresholds``.
    thresholds : str
        ``design`` or ``measured``.
    """
    name = score_name(thresholds)
    out = {}
    for d in docs:
        sc = d["scenario"]
        ps = _paper_score(paper, sc, name)
        gap = ps - bounds.get(sc, math.nan)
        ok = math.isfinite(gap) and gap > 1e-12
        out[sc] = (ps - _score(d, name)) / gap if ok else math.nan
    return out
