"""The scenario library of a study: flown once, then scored for any parameter set in memory.

:func:`fly_library` flies each scenario in JSBSim once and keeps its aircraft cues
(:class:`FlownScenario`). :func:`evaluate` runs a parameter set over every kept flight
through :meth:`~washout_sim.pipeline.MotionLoop.run_block` -- what ``fly`` and ``replay``
run -- and computes the metrics with :func:`~washout_sim.metrics.compute_metrics` from the
same fields a recording would hold (:func:`~washout_sim.block_signals.block_cue_signals`), so a
trial's numbers are those of ``replay`` with the same parameters; nothing is recorded.

What the metrics compute from the aircraft alone (its perceived cues, its side of the delay
search) is the same in every trial: :func:`prepare_library` computes it once per scenario
(:func:`~washout_sim.metrics.prepare_reference`), and every trial then computes only the
cab's side -- bit for bit the metrics computed without it.

The objective is the library score of :mod:`washout_sim.metrics.score`: the (weighted)
geometric mean over the scenarios of each one's score divided by the seed's washout's
(``paper``) on the same flight, so 1.0 is ``paper`` and every scenario weighs the same
unless ``[objective] weights`` say otherwise; a plain mean let one scenario with a large
score (pull-up's sustained 4 g, which no platform gives) decide every comparison.
``paper``'s scores are computed once per scenario by :func:`prepare_library` as well.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from washout_sim.config_error import ConfigError
from washout_sim.platform import PlatformGeometry
from washout_sim.record.contract import F_A, MOTION_INPUT, W_A
from washout_sim.washout import WashoutParams

if TYPE_CHECKING:
    from washout_sim.metrics import CueReference

__all__ = [
    "FlownScenario",
    "Library",
    "TrialResult",
    "check_scenario",
    "fly_library",
    "prepare_library",
    "evaluate",
    "score_docs",
]


@dataclass(frozen=True, eq=False)
class FlownScenario:
    """The aircraft cues of one flight, as a replay of its recording would read them."""

    name: str
    rate_hz: float
    f_A: np.ndarray  # (n, 3) m/s^2, body FRD at the pilot's head
    w_A: np.ndarray  # (n, 3) rad/s, body

    @property
    def duration_s(self) -> float:
        """Simulated time of the flight, s."""
        return (self.f_A.shape[0] - 1) / self.rate_hz


@dataclass(frozen=True, eq=False)
class Library:
    """What every trial needs: the flights, the platform and the per-scenario weights.

    ``references``: per scenario, the aircraft's side of its metrics
    (:class:`~washout_sim.metrics.CueReference`, from :func:`prepare_library`); None
    computes it in every trial.
    """

    scenarios: tuple[FlownScenario, ...]
    geometry: PlatformGeometry
    weights: tuple[float, ...]
    references: tuple[CueReference, ...] | None = None  # library order
    #: ``paper``'s score per scenario (library order), the objective's reference; None:
    #: computed in every trial (:func:`prepare_library` computes them once).
    paper_scores: tuple[float, ...] | None = None

    @property
    def simulated_s(self) -> float:
        """Simulated seconds one trial evaluates."""
        return sum(s.duration_s for s in self.scenarios)


@dataclass(frozen=True)
class TrialResult:
    """One parameter set over the library."""

    objective: float  # geometric mean of the scores' ratios to paper's (1 = paper, lower is better)
    scores: tuple[float, ...]  # per scenario, library order
    violations: tuple[float, ...]  # per constraint, worst scenario; <= 0 when met
    values: tuple[tuple[str, float], ...]  # constrained metrics, worst scenario

    @property
    def feasible(self) -> bool:
        """Whether every constraint holds in every scenario."""
        return all(v <= 0.0 for v in self.violations)


def check_scenario(name: str):
    """Load a scenario by name or path; a bad one is a :class:`ConfigError` (``--scenarios``
    when it names no file)."""
    from washout_sim.flight.scenario import load_scenario

    try:
        return load_scenario(name)
    except ConfigError as exc:
        if exc.file is None and exc.line is None:
            raise ConfigError(exc.reason, key="--scenarios") from None
        raise


def fly_library(names: list[str], *, progress=None) -> list[FlownScenario]:
    """Fly each scenario once in JSBSim and keep its aircraft cues (no motion, no recording).

    Raises
    ------
    ConfigError
        Unknown or bad scenario, an aircraft JSBSim cannot trim.
    """
    from washout_sim.flight.fdm import FdmError
    from washout_sim.flight.runner import Flight

    out = []
    for name in names:
        sc = check_scenario(name)
        if progress is not None:
            progress(f"flying {sc.name} ({sc.duration_s:g} s, {sc.aircraft})")
        rows = np.empty((sc.n_steps + 1, MOTION_INPUT.size))
        n = 0
        with tempfile.TemporaryDirectory(prefix="washout-sim-jsbsim-") as wd:
            try:
                flight = Flight(sc, Path(wd))
            except FdmError as exc:
                raise ConfigError(str(exc), file=str(sc.path)) from None
            while (s := flight.step()) is not None:
                if n == rows.shape[0]:
                    rows = np.vstack([rows, np.empty_like(rows)])
                rows[n] = s.row[: MOTION_INPUT.size]
                n += 1
        if n < 2:
            raise ConfigError("the flight ended before its second step", file=str(sc.path))
        f_A, w_A = rows[:n, F_A].copy(), rows[:n, W_A].copy()
        f_A.setflags(write=False)
        w_A.setflags(write=False)
        out.append(FlownScenario(sc.name, float(sc.rate_hz), f_A, w_A))
    return out


def _replayed(sc: FlownScenario, params: WashoutParams, geometry: PlatformGeometry):
    """The metrics' input (``CueSignals``) of one flight replayed with ``params``."""
    from washout_sim.block_signals import block_cue_signals
    from washout_sim.pipeline import MotionLoop

    loop = MotionLoop(params, geometry, 1.0 / sc.rate_hz)
    blk = loop.run_block(sc.f_A, sc.w_A)
    return block_cue_signals(loop, sc.f_A, sc.w_A, blk)


def scenario_metrics(
    sc: FlownScenario,
    params: WashoutParams,
    geometry: PlatformGeometry,
    reference: CueReference | None = None,
):
    """The metrics (a ``MetricSet``) of one flight replayed with ``params``.

    ``reference``: the flight's :class:`~washout_sim.metrics.CueReference`, if computed.
    """
    from washout_sim.metrics import compute_metrics

    return compute_metrics(_replayed(sc, params, geometry), reference=reference)


def prepare_library(lib: Library, params: WashoutParams) -> Library:
    """``lib`` with the aircraft's side of each scenario's metrics computed once.

    The reference of a scenario depends on its aircraft cues and the replay's time grid
    only, so one replay with any parameters -- ``params`` -- gives the one every trial uses.

    Parameters
    ----------
    lib : Library
    params : WashoutParams
        Parameters of the one replay per scenario (a study's start).

    Returns
    -------
    Library
        The same flights, platform and weights, with ``references`` and ``paper_scores``
        set.
    """
    from washout_sim.metrics import prepare_reference

    refs = tuple(prepare_reference(_replayed(sc, params, lib.geometry)) for sc in lib.scenarios)
    lib = dataclasses.replace(lib, references=refs)
    return dataclasses.replace(lib, paper_scores=_paper_scores(lib))


def _paper_scores(lib: Library) -> tuple[float, ...]:
    """``paper``'s score on each flight of the library: the objective's reference."""
    from washout_sim.washout import load_washout

    paper = load_washout("paper")
    return tuple(
        scenario_metrics(sc, paper, lib.geometry, ref).value("score")
        for sc, ref in zip(lib.scenarios, _references(lib), strict=True)
    )


def _references(lib: Library) -> tuple[CueReference | None, ...]:
    return lib.references if lib.references is not None else (None,) * len(lib.scenarios)


def score_docs(lib: Library, params: WashoutParams, label: str) -> list[dict]:
    """Metrics JSON documents of ``params`` over the library (for ``washout-sim table``)."""
    from washout_sim.metrics import metrics_to_json
    from washout_sim.pipeline import params_hash

    ph = params_hash(params, lib.geometry)
    return [
        metrics_to_json(
            scenario_metrics(sc, params, lib.geometry, ref),
            scenario=sc.name,
            algorithm=params.algorithm,
            params_hash=ph,
            washout=label,
        )
        for sc, ref in zip(lib.scenarios, _references(lib), strict=True)
    ]


def evaluate(lib: Library, params: WashoutParams, constraints) -> TrialResult:
    """Score ``params`` over every flight of the library.

    Parameters
    ----------
    lib : Library
    params : WashoutParams
    constraints : washout_sim.tune.space.Constraints

    Returns
    -------
    TrialResult
        The objective is the library score: :func:`~washout_sim.metrics.score.ratio_mean`
        of the scenarios' ``score`` over ``paper``'s, weighted (NaN if any is not finite).
    """
    from washout_sim.tune.space import CONSTRAINT_METRICS

    scores, worst = [], {}
    viol = [-math.inf] * len(constraints.bounds)
    for sc, ref in zip(lib.scenarios, _references(lib), strict=True):
        ms = scenario_metrics(sc, params, lib.geometry, ref)
        scores.append(ms.value("score"))
        values = {m: ms.value(m) for m in CONSTRAINT_METRICS.values()}
        for i, v in enumerate(constraints.violations(values)):
            viol[i] = max(viol[i], v)
        for m, v in values.items():
            worst[m] = max(worst.get(m, -math.inf), v) if math.isfinite(v) else math.nan
    from washout_sim.metrics.score import ratio_mean

    paper = lib.paper_scores if lib.paper_scores is not None else _paper_scores(lib)
    ratios = [s / p if p > 0 else math.nan for s, p in zip(scores, paper, strict=True)]
    objective = ratio_mean(ratios, lib.weights)
    return TrialResult(objective, tuple(scores), tuple(viol), tuple(sorted(worst.items())))
