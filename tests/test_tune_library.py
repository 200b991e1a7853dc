"""A trial over a prepared library (the aircraft's side of the metrics computed once per
scenario) scores exactly as over an unprepared one: same objective, scores, constraint
values, bit for bit, also after the library is pickled to a worker."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from washout_sim.platform import load_platform
from washout_sim.tune.library import Library, evaluate, fly_library, prepare_library, score_docs
from washout_sim.tune.space import Constraints, apply_params
from washout_sim.washout import load_washout

pytestmark = pytest.mark.slow  # flies two scenarios in JSBSim

CONSTRAINTS = Constraints((("max_stroke_use_pct", 100.0), ("max_velocity_use_pct", 50.0)))
TRIALS = [
    {},
    {"tilt.gain": 0.35, "translational.x.omega_hp": 3.5},
    {"tilt.gain": 1.2, "translational.x.omega_hp": 0.8},
]


@pytest.fixture(scope="module")
def library() -> Library:
    flown = fly_library(["pull-up", "level-to-climb"])
    return Library(tuple(flown), load_platform("default"), (1.0, 2.0))


def _bits(result) -> tuple:
    def b(x: float) -> bytes:
        return np.float64(x).tobytes()

    return (
        b(result.objective),
        tuple(map(b, result.scores)),
        tuple(map(b, result.violations)),
        tuple((name, b(v)) for name, v in result.values),
    )


def test_a_prepared_library_scores_every_trial_bit_for_bit_as_an_unprepared_one(library):
    start = load_washout("paper")
    # prepared from another parameter set than the trials': the reference is the aircraft's
    prepared = prepare_library(library, load_washout("simona"))
    assert library.references is None and len(prepared.references) == 2
    shipped = pickle.loads(pickle.dumps(prepared))  # as a Dask worker receives it
    for values in TRIALS:
        params = apply_params(start, values)
        want = _bits(evaluate(library, params, CONSTRAINTS))
        assert _bits(evaluate(prepared, params, CONSTRAINTS)) == want, values
        assert _bits(evaluate(shipped, params, CONSTRAINTS)) == want, values


def test_the_table_of_a_prepared_library_is_the_unprepared_one(library):
    start = load_washout("paper")
    prepared = prepare_library(library, start)
    assert score_docs(prepared, start, "paper") == score_docs(library, start, "paper")


def test_the_objective_is_the_library_score_paper_is_1(library):
    """The objective is the weighted geometric mean of each scenario's score over paper's
    (issue 27: scenarios weigh alike, pull-up's 4 g does not decide it): paper itself is
    exactly 1, and a trial's objective is its ratios' weighted geometric mean."""
    prepared = prepare_library(library, load_washout("paper"))
    paper = evaluate(prepared, load_washout("paper"), CONSTRAINTS)
    assert paper.objective == 1.0 and paper.scores == prepared.paper_scores
    simona = evaluate(prepared, load_washout("simona"), CONSTRAINTS)
    r = np.array(simona.scores) / np.array(prepared.paper_scores)
    w = np.array(library.weights)
    assert simona.objective == pytest.approx(np.prod(r ** (w / w.sum())), rel=1e-12)
    # ranked as the library score ranks them: simona is worse than paper on both flights
    assert (r > 1).all() and simona.objective > 1.0
