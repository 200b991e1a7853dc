"""``perceive`` keeps its models per thread, per sample time and parameters: a kept model
gives the numbers of a new one bit for bit, whatever ran on it before."""

from __future__ import annotations

import threading

import numpy as np

from washout_sim.perception import CanalParams, Otolith, OtolithParams, SemicircularCanals
from washout_sim.perception import vestibular as vest
from washout_sim.perception.vestibular import perceive

DT = 1.0 / 120.0


def _cues(seed: int, n: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = rng.normal(0.0, 1.0, (n, 3)) + (0.0, 0.0, -9.80665)
    w = rng.normal(0.0, 0.1, (n, 3))
    f[n // 3, 1] = np.nan  # a park's gap: bridged, NaN in the output
    return np.arange(n) * DT, f, w


def _fresh(t, f, w, dt, otolith=None, canals=None):
    """What ``perceive`` computed before it kept models: new ones every call."""
    out = []
    for model, u in ((Otolith(dt, otolith), f), (SemicircularCanals(dt, canals), w)):
        filled, finite = vest._hold_nonfinite(u)
        model.reset(filled[0])
        y = model.run(filled)
        y[~finite] = np.nan
        out.append(y)
    return tuple(out)


def _same_bits(a, b) -> bool:
    return all(
        x.shape == y.shape and np.array_equal(x.view(np.uint64), y.view(np.uint64))
        for x, y in zip(a, b, strict=True)
    )


def test_kept_models_give_the_numbers_of_new_ones_across_inputs_dt_and_parameters():
    slow = OtolithParams(tau_short=1.0)
    calls = [
        (_cues(1), DT, None, None),
        (_cues(2), DT, None, None),  # the same models, another input: state reset first
        (_cues(3), 1.0 / 60.0, None, None),
        (_cues(4), DT, slow, CanalParams(tau_lead=0.1)),
        (_cues(1), DT, None, None),  # back to the first models, after the others ran
    ]
    for (t, f, w), dt, oto, can in calls:
        got = perceive(t, f, w, dt, otolith=oto, canals=can)
        assert _same_bits(got, _fresh(t, f, w, dt, oto, can))
    cache = vest._MODELS.cache
    assert (Otolith, DT, None) in cache and (SemicircularCanals, DT, None) in cache
    assert cache[(Otolith, DT, slow)].params == slow


def test_models_are_kept_per_thread_and_their_number_is_bounded():
    t, f, w = _cues(5)
    perceive(t, f, w, DT)
    mine = vest._MODELS.cache[(Otolith, DT, None)]
    theirs = []

    def other() -> None:
        theirs.append((perceive(t, f, w, DT), vest._MODELS.cache[(Otolith, DT, None)]))

    th = threading.Thread(target=other)
    th.start()
    th.join()
    (result, model), = theirs  # fmt: skip
    assert model is not mine  # no state shared between threads
    assert _same_bits(result, _fresh(t, f, w, DT))
    for i in range(3 * vest._MODELS_KEPT):
        perceive(t[:50], f[:50], w[:50], 1.0 / (100.0 + i))
    assert len(vest._MODELS.cache) <= vest._MODELS_KEPT
