"""Batch perception of a cue history: otolith on specific force, canals on body rates."""

from __future__ import annotations

import threading

import numpy as np

from washout_sim.perception.canals import CanalParams, SemicircularCanals
from washout_sim.perception.otolith import Otolith, OtolithParams

__all__ = ["perceive"]


def _hold_nonfinite(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bridge non-finite samples with the last finite value per column (leading: the first).

    Returns the filled copy and the finite mask, both ``(n, ch)``; an all-non-finite
    column is filled with zeros.
    """
    finite = np.isfinite(u)
    if finite.all():  # the usual run: nothing to bridge (the filled copy is a copy of u)
        return u.copy(), finite
    n = u.shape[0]
    idx = np.where(finite, np.arange(n)[:, None], -1)
    np.maximum.accumulate(idx, axis=0, out=idx)
    first = np.argmax(finite, axis=0)  # first finite row per column (0 if none)
    idx = np.where(idx < 0, first[None, :], idx)
    filled = np.take_along_axis(u, idx, axis=0)
    filled[:, ~finite.any(axis=0)] = 0.0
    return filled, finite


_MODELS = threading.local()  # per thread: a model's state is reset and run in one call
_MODELS_KEPT = 8  # (model, dt, parameters) kept per thread; a study uses one or two


def _model(kind: type[Otolith | SemicircularCanals], dt: float, params):
    """A model of ``kind`` for ``dt`` and ``params`` (None: the defaults), built once.

    Building one designs and discretises its three filters (about 0.5 ms for the otolith,
    0.8 ms for the canals); every replay a study scores perceives the cab's cues with the
    same ones. :func:`_filter` resets the state before it runs, so a kept model gives the
    numbers of a new one bit for bit.
    """
    cache = getattr(_MODELS, "cache", None)
    if cache is None:
        cache = _MODELS.cache = {}
    key = (kind, float(dt), params)
    model = cache.get(key)
    if model is None:
        if len(cache) >= _MODELS_KEPT:
            cache.clear()
        model = cache[key] = kind(dt, params)
    return model


def _filter(model: Otolith | SemicircularCanals, u: np.ndarray) -> np.ndarray:
    filled, finite = _hold_nonfinite(u)
    model.reset(filled[0])  # steady state: a constant input (1 g) gives no start-up transient
    y = model.run(filled)
    y[~finite] = np.nan
    return y


def perceive(
    t: np.ndarray,
    f: np.ndarray,
    w: np.ndarray,
    dt: float,
    *,
    otolith: OtolithParams | None = None,
    canals: CanalParams | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Perceived specific force and body rates for a uniformly sampled cue history.

    Parameters
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Sample times, s (checked against ``f`` and ``w`` for length only).
    f : numpy.ndarray, shape ``(n, 3)``
        Specific force at the head, body FRD, m/s^2 (gravity reaction included).
    w : numpy.ndarray, shape ``(n, 3)``
        Body rates (p, q, r), rad/s.
    dt : float
        Sample time, s.
    otolith, canals : OtolithParams, CanalParams, optional
        Model parameters; defaults as in REFERENCE.md.

    Returns
    -------
    f_perceived : numpy.ndarray, shape ``(n, 3)``, m/s^2
    w_perceived : numpy.ndarray, shape ``(n, 3)``, rad/s

    Notes
    -----
    The filters start in the steady state for the first sample, so a constant input (level
    flight at 1 g) gives a constant output (``K`` times it for the otolith, zero for the
    canals). Non-finite input samples (a park after a fault) are bridged by holding the last
    finite value, so that one NaN does not poison the filter state for the rest of the run;
    the output is NaN at those samples.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    w = np.asarray(w, dtype=float)
    n = t.shape[0]
    if t.ndim != 1 or f.shape != (n, 3) or w.shape != (n, 3):
        raise ValueError(
            f"expected t (n,), f (n, 3), w (n, 3); got {t.shape}, {f.shape}, {w.shape}"
        )
    if n == 0:
        return np.empty((0, 3)), np.empty((0, 3))
    f_p = _filter(_model(Otolith, dt, otolith), f)
    w_p = _filter(_model(SemicircularCanals, dt, canals), w)
    return f_p, w_p
