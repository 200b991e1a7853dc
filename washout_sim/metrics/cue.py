"""Cue metrics: how well the cab's cues follow the aircraft's, raw and as perceived.

Per axis (f_x, f_y, f_z, w_roll, w_pitch, w_yaw) and on both raw and perceived signals:
RMS error, Pearson correlation (Khusro et al. 2020, Vehicles 2(4):625), least-squares gain
and delay; false-cue *episodes* on the perceived signals (the score's input) and a per-sample
false-cue count on the raw signals (a diagnostic); then overall figures, platform usage and
one cue-fidelity score (:mod:`washout_sim.metrics.score`).

Thresholds: the perceived signals are scored against the design thresholds
(:func:`~washout_sim.perception.scoring_thresholds`), the raw diagnostics against the
measured ones (:class:`~washout_sim.perception.PerceptionThresholds`); see
:mod:`washout_sim.perception.thresholds` for why.

Specific force z carries gravity (-9.81 m/s^2) in both aircraft and cab. Errors and
correlation are unaffected by the common offset; gain, delay and false cues are computed on
deviations from the gravity level, which for perceived signals is the otolith's static
response to gravity, ``K * (-g)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from washout_sim.maths.frames import G
from washout_sim.metrics.metric import METRIC_SPECS, Metric, MetricSet
from washout_sim.metrics.score import THRESHOLD_SETS, score_parts
from washout_sim.metrics.signals import CueSignals
from washout_sim.perception import (
    AXES,
    CanalParams,
    OtolithParams,
    PerceptionThresholds,
    perceive,
    scoring_thresholds,
)

__all__ = [
    "MetricOptions",
    "CueReference",
    "prepare_reference",
    "compute_metrics",
    "rms_error",
    "correlation",
    "ls_gain",
    "delay_s",
    "false_cue_mask",
    "false_cue_episodes",
    "episodes",
]


@dataclass(frozen=True)
class MetricOptions:
    """How the cue metrics are computed.

    Parameters
    ----------
    thresholds : PerceptionThresholds
        Thresholds for the raw signals (diagnostics, activity floor): measured, Benson
        1986 / 1989 by default.
    scoring : PerceptionThresholds
        Thresholds for the perceived signals (false-cue episodes, the score): the design
        values of :func:`~washout_sim.perception.scoring_thresholds` by default.
    otolith, canals : OtolithParams, CanalParams
        Perception model parameters for the ``perceived`` metrics.
    max_lag_s : float
        Delay search window, s: a delay is searched in ``[0, max_lag_s)``.
    activity_floor : float
        Correlation, gain and delay of an axis are undefined (NaN) when the aircraft's RMS
        deviation in it is below this fraction of the axis's threshold: a still aircraft
        axis has no shape to follow.
    min_peak_correlation : float
        A delay is reported only when the cross-correlation peak reaches this (project
        choice, 0.5: below it the two signals share too little shape for a lag to mean
        anything).
    false_cue_min_s : float
        Shortest false-cue episode counted, s (project choice, 0.5 s: no published minimum
        was available; it removes the sub-second flicker of a signal hovering at threshold
        and the canal model's lead transients, and keeps anything a pilot could identify as
        motion with a direction).
    false_cue_release : float
        Hysteresis: an episode starts when the cab cue exceeds the threshold and ends when it
        falls below ``false_cue_release`` times it (project choice, 0.8).
    """

    thresholds: PerceptionThresholds = field(default_factory=PerceptionThresholds)
    scoring: PerceptionThresholds = field(default_factory=scoring_thresholds)
    otolith: OtolithParams = field(default_factory=OtolithParams)
    canals: CanalParams = field(default_factory=CanalParams)
    max_lag_s: float = 2.0
    activity_floor: float = 0.1
    min_peak_correlation: float = 0.5
    false_cue_min_s: float = 0.5
    false_cue_release: float = 0.8

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_lag_s) and self.max_lag_s > 0.0):
            raise ValueError("max_lag_s must be positive")
        if not (math.isfinite(self.activity_floor) and self.activity_floor >= 0.0):
            raise ValueError("activity_floor must be >= 0")
        if not (0.0 <= self.min_peak_correlation <= 1.0):
            raise ValueError("min_peak_correlation must be in [0, 1]")
        if not (math.isfinite(self.false_cue_min_s) and self.false_cue_min_s >= 0.0):
            raise ValueError("false_cue_min_s must be >= 0")
        if not (0.0 < self.false_cue_release <= 1.0):
            raise ValueError("false_cue_release must be in (0, 1]")


def _joint(a: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = np.isfinite(a) & np.isfinite(c)
    return a[m], c[m]


def rms_error(a: np.ndarray, c: np.ndarray) -> float:
    """RMS of ``c - a`` over the samples where both are finite (NaN if none).

    Parameters
    ----------
    a, c : numpy.ndarray, shape ``(n,)``
        Aircraft and cab signal.
    """
    a, c = _joint(np.asarray(a, float), np.asarray(c, float))
    if a.size == 0:
        return math.nan
    return float(np.sqrt(np.mean((c - a) ** 2)))


def correlation(a: np.ndarray, c: np.ndarray) -> float:
    """Pearson correlation of ``c`` with ``a`` over jointly finite samples.

    NaN when fewer than two samples remain or either signal is constant there.
    """
    a, c = _joint(np.asarray(a, float), np.asarray(c, float))
    if a.size < 2:
        return math.nan
    a = a - a.mean()
    c = c - c.mean()
    den = math.sqrt(float(a @ a) * float(c @ c))
    if den == 0.0:
        return math.nan
    return float(np.clip((a @ c) / den, -1.0, 1.0))


def ls_gain(a: np.ndarray, c: np.ndarray) -> float:
    """Least-squares scale ``k`` minimising ``|c - k a|`` (jointly finite samples).

    Pass deviations from the gravity level for specific force z. NaN if ``a`` is all zero.
    """
    a, c = _joint(np.asarray(a, float), np.asarray(c, float))
    aa = float(a @ a)
    if aa == 0.0:
        return math.nan
    return float(a @ c) / aa


def _fast_len(n: int) -> int:
    """The smallest ``2^i 3^j 5^k >= n``: an FFT length pocketfft is quick at."""
    best = 1 << max(0, (n - 1).bit_length())
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def delay_s(
    a: np.ndarray, c: np.ndarray, dt: float, max_lag_s: float, min_peak: float = 0.5
) -> float:
    """Lag of ``c`` behind ``a`` at the cross-correlation peak, s, where it is defined.

    At each lag the score is the Pearson correlation of the overlapping, jointly finite
    samples (so neither the overlap's length nor the signal's spectrum biases it). The
    peak is searched over ``+-max_lag_s`` and refined by a parabola through its neighbours
    (sub-sample). The delay is defined only when it means a delay:

    - both signals vary, and the peak correlation is at least ``min_peak``;
    - the peak lies inside the window, not on its edge (an edge peak means the true lag, if
      any, is beyond the window);
    - it is causal: the cab does not lead the aircraft (a peak more than half a sample
      before zero lag gives NaN; within half a sample it is reported as 0).

    Otherwise the result is NaN (``null`` in JSON), never the window's edge.

    Parameters
    ----------
    a, c : numpy.ndarray, shape ``(n,)``
        Aircraft and cab signal.
    dt : float
        Sample time, s.
    max_lag_s : float
        Search window, s.
    min_peak : float
        Smallest peak correlation for which a delay is reported.
    """
    a = np.asarray(a, float)
    c = np.asarray(c, float)
    m = np.isfinite(a) & np.isfinite(c)
    return _delay_from(_delay_reference(a, m, dt, max_lag_s), c, min_peak)


@dataclass(frozen=True, eq=False)
class _DelayReference:
    """The aircraft's side of :func:`delay_s`, for the jointly finite samples ``finite``.

    ``spectra`` is None when no delay is defined whatever the cab does (fewer than three
    samples, or an aircraft signal without variation).
    """

    finite: np.ndarray  # (n,) bool
    dt: float
    max_lag: int = 0
    nfft: int = 0
    spectra: tuple[np.ndarray, np.ndarray] | None = None  # conj(rfft) of the mask, of a0
    sel: np.ndarray | None = None  # (2 max_lag + 1,) bool: lags with >= 3 sample pairs
    pairs: np.ndarray | None = None  # sample pairs at the selected lags
    s_a: np.ndarray | None = None  # sum of a0 over each overlap
    var_a: np.ndarray | None = None  # sum of squared deviations of a0 over each overlap
    ok_a: np.ndarray | None = None  # the aircraft varies over the overlap
    lags: np.ndarray | None = None  # the selected lags, samples


def _xc(product: np.ndarray, nfft: int, max_lag: int) -> np.ndarray:
    """``sum_k u[k + lag] v[k]`` for ``lag = -max_lag .. max_lag``, from the product
    ``rfft(u, nfft) * conj(rfft(v, nfft))``."""
    r = np.fft.irfft(product, nfft)
    return np.concatenate([r[nfft - max_lag :], r[: max_lag + 1]])


def _delay_reference(a: np.ndarray, m: np.ndarray, dt: float, max_lag_s: float) -> _DelayReference:
    """What :func:`delay_s` computes from the aircraft signal ``a`` alone over the jointly
    finite samples ``m``: the same for every cab signal that is finite there."""
    if m.sum() < 3:
        return _DelayReference(m, dt)
    mf = m.astype(float)
    a0 = np.where(m, a - a[m].mean(), 0.0)
    if not a0.any():
        return _DelayReference(m, dt)
    n = a0.size
    max_lag = min(n - 1, max(1, int(round(max_lag_s / dt))))
    nfft = _fast_len(n + max_lag)  # no circular wrap within the window
    f_m = np.fft.rfft(mf, nfft)
    conj_m = np.conj(f_m)
    conj_a = np.conj(np.fft.rfft(a0, nfft))
    # Pearson correlation of the overlapping, jointly finite parts at each lag: an exact
    # delayed copy scores 1 at its lag whatever the signal's spectrum or length.
    pairs = np.rint(_xc(f_m * conj_m, nfft, max_lag))
    s_a = _xc(f_m * conj_a, nfft, max_lag)
    s_aa = _xc(f_m * np.conj(np.fft.rfft(a0 * a0, nfft)), nfft, max_lag)
    sel = pairs >= 3
    n_p, s_a = pairs[sel], s_a[sel]
    var_a = s_aa[sel] - s_a**2 / n_p
    # An overlap without variance (to FFT rounding) has no correlation to offer.
    ok_a = var_a > 1e-9 * float(a0 @ a0)
    lags = np.arange(-max_lag, max_lag + 1)[sel]
    return _DelayReference(m, dt, max_lag, nfft, (conj_m, conj_a), sel, n_p, s_a, var_a, ok_a, lags)


def _delay_from(ref: _DelayReference, c: np.ndarray, min_peak: float) -> float:
    """:func:`delay_s` of the cab signal ``c`` against the aircraft's side ``ref``."""
    if ref.spectra is None:
        return math.nan
    m, nfft, max_lag = ref.finite, ref.nfft, ref.max_lag
    c0 = np.where(m, c - c[m].mean(), 0.0)
    if not (c0.any() and ref.sel.any()):
        return math.nan
    conj_m, conj_a = ref.spectra
    f_c = np.fft.rfft(c0, nfft)
    sel, n_p = ref.sel, ref.pairs
    s_c = _xc(f_c * conj_m, nfft, max_lag)[sel]
    s_cc = _xc(np.fft.rfft(c0 * c0, nfft) * conj_m, nfft, max_lag)[sel]
    s_ac = _xc(f_c * conj_a, nfft, max_lag)[sel]
    cov = s_ac - ref.s_a * s_c / n_p
    var_a = ref.var_a
    var_c = s_cc - s_c**2 / n_p
    ok = ref.ok_a & (var_c > 1e-9 * float(c0 @ c0))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(ok, cov / np.sqrt(np.where(ok, var_a * var_c, 1.0)), -np.inf)
    lags = ref.lags
    k = int(np.argmax(r))
    if not r[k] >= min_peak or k == 0 or k == r.size - 1:
        return math.nan  # no clear peak, or one on the window's edge
    offset = 0.0
    y0, y1, y2 = r[k - 1], r[k], r[k + 1]
    curv = y0 - 2.0 * y1 + y2
    if curv < 0.0 and np.isfinite(curv):
        offset = 0.5 * (y0 - y2) / curv
    lag = float(lags[k] + offset)
    if lag < -0.5:
        return math.nan  # the cab leads: not a delay
    return max(lag, 0.0) * ref.dt


def false_cue_mask(a: np.ndarray, c: np.ndarray, threshold: float) -> np.ndarray:
    """Samples where the cab gives a false cue.

    A false cue: the cab cue exceeds the threshold while the aircraft cue does not, or both
    exceed it with opposite signs. Non-finite samples are never false cues.

    Parameters
    ----------
    a, c : numpy.ndarray, shape ``(n,)``
        Aircraft and cab cue, as deviations from their rest level (gravity removed in z).
    threshold : float
        Perception threshold, same unit.

    Returns
    -------
    numpy.ndarray of bool, shape ``(n,)``
    """
    a = np.asarray(a, float)
    c = np.asarray(c, float)
    with np.errstate(invalid="ignore"):
        felt = np.abs(c) > threshold
        wrong = _not_given(a, c, threshold)
    return felt & wrong & np.isfinite(a)


def _not_given(a: np.ndarray, c: np.ndarray, threshold: float) -> np.ndarray:
    """Where the aircraft does not give the cab's cue: below threshold, or the other sign."""
    return (np.abs(a) <= threshold) | (a * c < 0.0)


def false_cue_episodes(
    a: np.ndarray,
    c: np.ndarray,
    threshold: float,
    dt: float,
    *,
    min_duration_s: float = 0.5,
    release: float = 0.8,
) -> np.ndarray:
    """False-cue episodes: where the cab gives a cue the aircraft does not.

    The two kinds of false cue of the motion-cueing literature (REFERENCE.md: "wrong-sign
    or above-threshold cues that the aircraft did not have"): the cab cue is above the
    threshold with the sign opposite to the aircraft's, or above it while the aircraft's is
    below it. Stretches where that holds and that are separated only by dips in which the
    cab cue stays above ``release * threshold`` (and the aircraft still does not give the
    same cue) are one episode (hysteresis); an episode runs from its first to its last
    sample above the threshold, and episodes shorter than ``min_duration_s`` are dropped.
    Non-finite samples end an episode and never belong to one.

    Parameters
    ----------
    a, c, threshold
        As :func:`false_cue_mask`.
    dt : float
        Sample time, s.
    min_duration_s : float
        Shortest episode counted, s.
    release : float
        Hysteresis ratio in ``(0, 1]``: the level, as a fraction of ``threshold``, below
        which the cab cue ends an episode.

    Returns
    -------
    numpy.ndarray of int, shape ``(k, 2)``
        Start and end (exclusive) sample index of each episode, in time order.
    """
    a = np.asarray(a, float)
    c = np.asarray(c, float)
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(a) & np.isfinite(c)
        not_given = _not_given(a, c, threshold)
        start = finite & (np.abs(c) > threshold) & not_given
        hold = finite & (np.abs(c) > release * threshold) & not_given
    if not start.any():
        return np.empty((0, 2), dtype=np.int64)
    # Runs of `hold`; `start` implies `hold`, so an episode is the part of a run from its
    # first to its last sample above the threshold: the hysteresis bridges dips that stay
    # above the release level, it does not stretch the tail of a cue that faded.
    edges = np.diff(np.concatenate(([0], hold.view(np.int8), [0])))
    run_lo = np.flatnonzero(edges == 1)
    run_hi = np.flatnonzero(edges == -1)
    starts = np.flatnonzero(start)
    first = np.searchsorted(starts, run_lo)  # first start sample at or after a run's start
    last = np.searchsorted(starts, run_hi) - 1  # last start sample before a run's end
    has = first <= last
    lo = starts[np.minimum(first, starts.size - 1)]
    hi = starts[np.maximum(last, 0)] + 1
    keep = has & ((hi - lo) * dt >= min_duration_s - 1e-9 * dt)
    return np.column_stack([lo[keep], hi[keep]]).astype(np.int64)


def _episode_mask(n: int, ep: np.ndarray) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    for lo, hi in ep:
        mask[lo:hi] = True
    return mask


def episodes(mask: np.ndarray) -> int:
    """Number of contiguous runs of ``True`` in a boolean ``(n,)`` array."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return 0
    return int(m[0]) + int(np.count_nonzero(m[1:] & ~m[:-1]))


def _peak_abs(x: np.ndarray) -> float:
    x = np.abs(np.asarray(x, float))
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def _cue_metrics(
    out: dict[str, float],
    domain: str,
    A: np.ndarray,
    C: np.ndarray,
    rest: np.ndarray,
    dt: float,
    options: MetricOptions,
    inactive: set[str],
    delays: tuple[_DelayReference, ...] | None = None,
) -> None:
    """Per-axis and overall metrics of one domain (``""`` raw or ``"perceived."``).

    Raw: per-sample false cues against the measured thresholds (diagnostic). Perceived:
    false-cue episodes against the scoring thresholds. ``delays``: the aircraft's side of
    each axis's delay (:class:`CueReference`), used where its finite samples are the
    jointly finite ones.
    """
    perceived = bool(domain)
    thr = np.array((options.scoring if perceived else options.thresholds).as_tuple())
    floor = np.array(options.thresholds.as_tuple())
    fc_name = "false_cue_" if perceived else "raw_false_cue_"
    n = A.shape[0]
    union = np.zeros(n, dtype=bool)
    # perceived: missing cues, and both kinds again under the measured thresholds (the
    # score under both sets, :mod:`washout_sim.metrics.score`)
    missing = np.zeros(n, dtype=bool)
    weights, corrs, rms_thr = [], [], []
    for i, axis in enumerate(AXES):
        # one axis at a time: long runs never hold more than a column of deviations
        a, c = A[:, i], C[:, i]
        a_dev, c_dev = a - rest[i], c - rest[i]
        key = f"{axis}.{domain}"
        rms = rms_error(a, c)
        mask = np.isfinite(a) & np.isfinite(c)
        activity = _rms(a_dev[mask]) / floor[i]
        active = bool(activity >= options.activity_floor) and mask.sum() >= 2
        out[key + "rms_error"] = rms
        out[key + "correlation"] = correlation(a, c) if active else math.nan
        out[key + "gain"] = ls_gain(a_dev, c_dev) if active else math.nan
        if active:
            ref = delays[i] if delays is not None else None
            if ref is None or not np.array_equal(ref.finite, mask):
                ref = _delay_reference(a, mask, dt, options.max_lag_s)  # as delay_s does
            out[key + "delay_s"] = _delay_from(ref, c, options.min_peak_correlation)
        else:
            out[key + "delay_s"] = math.nan
            inactive.add(axis)
        a_m = np.where(mask, a_dev, np.nan)
        if perceived:

            def eps(x: np.ndarray, y: np.ndarray, t: float) -> np.ndarray:
                return false_cue_episodes(
                    x,
                    y,
                    t,
                    dt,
                    min_duration_s=options.false_cue_min_s,
                    release=options.false_cue_release,
                )

            ep = eps(a_m, c_dev, thr[i])
            fc = _episode_mask(n, ep)
            count = ep.shape[0]
            # a missing cue is a false cue with the roles exchanged: the aircraft's cue is
            # above threshold and the cab does not give it (below threshold or reversed)
            ep_m = eps(c_dev, a_m, thr[i])
            mc = _episode_mask(n, ep_m)
            missing |= mc
            out[key + "missing_cue_count"] = float(ep_m.shape[0])
            out[key + "missing_cue_time_s"] = float(np.count_nonzero(mc)) * dt
            # not catalogued: the inputs of ``score.measured``, taken out by the caller
            for kind, ep_x in (
                ("false", eps(a_m, c_dev, floor[i])),
                ("missing", eps(c_dev, a_m, floor[i])),
            ):
                out[f"_measured.{axis}.{kind}"] = float(np.sum(ep_x[:, 1] - ep_x[:, 0])) * dt
        else:
            fc = false_cue_mask(a_m, c_dev, thr[i])
            count = episodes(fc)
        union |= fc
        out[key + fc_name + "count"] = float(count)
        out[key + fc_name + "time_s"] = float(np.count_nonzero(fc)) * dt
        r = out[key + "correlation"]
        if math.isfinite(r):
            weights.append(activity)
            corrs.append(r)
        if math.isfinite(rms):
            rms_thr.append(rms / thr[i])
    o = f"overall.{domain}"
    out[o + "correlation"] = (
        float(np.dot(weights, corrs) / np.sum(weights)) if weights else math.nan
    )
    out[o + "worst_rms_error_thr"] = max(rms_thr) if rms_thr else math.nan
    # Counted once however many axes overlap.
    out[o + fc_name + "count"] = float(episodes(union))
    out[o + fc_name + "time_s"] = float(np.count_nonzero(union)) * dt
    if perceived:
        out[o + "missing_cue_count"] = float(episodes(missing))
        out[o + "missing_cue_time_s"] = float(np.count_nonzero(missing)) * dt


def _perceived(
    t: np.ndarray, f: np.ndarray, w: np.ndarray, dt: float, opt: MetricOptions
) -> np.ndarray:
    """Perceived specific force and rates side by side, shape ``(n, 6)``."""
    out = np.empty((t.shape[0], 6))
    out[:, :3], out[:, 3:] = perceive(t, f, w, dt, otolith=opt.otolith, canals=opt.canals)
    return out


@dataclass(frozen=True, eq=False)
class _DomainReference:
    """The aircraft's signals of one domain (raw or perceived) and their delay sides."""

    A: np.ndarray  # (n, 6), AXES order, read-only
    delays: tuple[_DelayReference, ...]  # per axis, over the aircraft's finite samples


def _domain_reference(A: np.ndarray, dt: float, opt: MetricOptions) -> _DomainReference:
    A.setflags(write=False)
    finite = np.isfinite(A)
    delays = tuple(
        _delay_reference(A[:, i], finite[:, i], dt, opt.max_lag_s) for i in range(len(AXES))
    )
    return _DomainReference(A, delays)


@dataclass(frozen=True, eq=False)
class CueReference:
    """The aircraft's side of the cue metrics of one run, computed once for many cabs.

    Made by :func:`prepare_reference`; passed to :func:`compute_metrics` for any
    :class:`~washout_sim.metrics.CueSignals` with the same aircraft cues and sample time
    (a replay of the same flight with other washout parameters), it gives exactly the
    metrics computed without it. It holds the aircraft's signals side by side, raw and
    perceived, and per axis and domain the aircraft's spectra and overlap sums of the
    delay search.

    Attributes
    ----------
    dt : float
        Sample time it was made for, s (``CueSignals.dt``).
    options : MetricOptions
        Options it was made with.
    f_aircraft, w_aircraft : numpy.ndarray, shape ``(n, 3)``
        The aircraft cues it was made from (the arrays of the signals, not copies).
    """

    dt: float
    options: MetricOptions
    f_aircraft: np.ndarray
    w_aircraft: np.ndarray
    raw: _DomainReference
    perceived: _DomainReference

    def mismatch(self, sig: CueSignals, options: MetricOptions) -> str | None:
        """Why this reference does not serve ``sig`` with ``options``; None if it does."""
        if options != self.options:
            return "it was made with other metric options"
        if sig.dt != self.dt:
            return f"it was made for dt = {self.dt!r} s, the signals have {sig.dt!r} s"
        if not (
            _same_bits(self.f_aircraft, sig.f_aircraft)
            and _same_bits(self.w_aircraft, sig.w_aircraft)
        ):
            return "it was made from other aircraft cues"
        return None


def _same_bits(x: np.ndarray, y: np.ndarray) -> bool:
    # bit for bit (signed zeros and NaN payloads included): the metrics must not move
    return x is y or (x.shape == y.shape and np.array_equal(x.view(np.uint64), y.view(np.uint64)))


# Absurd but finite input (a 1e300 cue, what a hostile stream sends) overflows to inf in the
# squares and spectra; non-finite results are what the metrics report as n/a, so numpy's
# RuntimeWarning about them is noise on the user's terminal, not news.
_OVERFLOW_IS_NA = np.errstate(over="ignore", invalid="ignore")


@_OVERFLOW_IS_NA
def prepare_reference(sig: CueSignals, options: MetricOptions | None = None) -> CueReference:
    """The aircraft's side of the cue metrics of ``sig``, for :func:`compute_metrics`.

    Everything the metrics compute from the aircraft cues alone: the perceived aircraft
    cues, the aircraft's spectra and overlap sums of the delay search. It is the same for
    every cab that follows these aircraft cues (a tuning study replays one flight with
    many parameter sets), so it is computed once per flight instead of once per run.

    Parameters
    ----------
    sig : CueSignals
        Any run of the aircraft cues; only ``t``, ``f_aircraft`` and ``w_aircraft`` are read.
    options : MetricOptions, optional
        The options the metrics will be computed with.

    Returns
    -------
    CueReference
    """
    opt = MetricOptions() if options is None else options
    dt = sig.dt
    raw = _domain_reference(np.hstack([sig.f_aircraft, sig.w_aircraft]), dt, opt)
    perceived = _domain_reference(
        _perceived(sig.t, sig.f_aircraft, sig.w_aircraft, dt, opt), dt, opt
    )
    return CueReference(dt, opt, sig.f_aircraft, sig.w_aircraft, raw, perceived)


@_OVERFLOW_IS_NA
def compute_metrics(
    sig: CueSignals,
    options: MetricOptions | None = None,
    *,
    reference: CueReference | None = None,
) -> MetricSet:
    """Compute every cue and platform metric of one run.

    Parameters
    ----------
    sig : CueSignals
    options : MetricOptions, optional
    reference : CueReference, optional
        The aircraft's side, computed once by :func:`prepare_reference` for these aircraft
        cues and options: the result is bit for bit the same, without recomputing it.

    Returns
    -------
    MetricSet
        Metrics named as in :data:`~washout_sim.metrics.METRIC_SPECS`, in that order.

    Notes
    -----
    Perceived signals come from :func:`washout_sim.perception.perceive` applied to the
    aircraft and to the cab alike, each started from its own first sample's steady state.
    Non-finite samples are excluded per axis; ``data.nonfinite_samples`` counts them.

    Raises
    ------
    ValueError
        ``reference`` was made for other aircraft cues, sample time or options.
    """
    opt = MetricOptions() if options is None else options
    dt = sig.dt
    if reference is not None and (why := reference.mismatch(sig, opt)) is not None:
        raise ValueError(f"reference does not match the signals: {why}")
    rest_raw = np.array([0.0, 0.0, -G, 0.0, 0.0, 0.0])
    # Perceived rest level: the models' static response to gravity and to no rotation.
    rest_p = np.array([0.0, 0.0, -G * opt.otolith.dc_gain, 0.0, 0.0, 0.0])
    values: dict[str, float] = {}
    inactive: set[str] = set()
    # One domain at a time, its arrays dropped before the next (bounded memory on long runs).
    if reference is None:
        A = np.hstack([sig.f_aircraft, sig.w_aircraft])
        delays = None
    else:
        A, delays = reference.raw.A, reference.raw.delays
    C = np.hstack([sig.f_cab, sig.w_cab])
    _cue_metrics(values, "", A, C, rest_raw, dt, opt, inactive, delays)
    bad = ~(np.isfinite(A).all(axis=1) & np.isfinite(C).all(axis=1))
    n_bad = int(np.count_nonzero(bad))
    del A, C, bad
    inactive_p: set[str] = set()
    if reference is None:
        A, delays = _perceived(sig.t, sig.f_aircraft, sig.w_aircraft, dt, opt), None
    else:
        A, delays = reference.perceived.A, reference.perceived.delays
    _cue_metrics(
        values,
        "perceived.",
        A,
        _perceived(sig.t, sig.f_cab, sig.w_cab, dt, opt),
        rest_p,
        dt,
        opt,
        inactive_p,
        delays,
    )
    del A

    tilt_rate_peak = _peak_abs(sig.tilt_rate)
    values["tilt.peak_rad"] = _peak_abs(sig.tilt)
    values["tilt_rate.peak_rad_s"] = tilt_rate_peak
    values["tilt_rate.peak_over_limit"] = (
        tilt_rate_peak / sig.tilt_rate_limit if sig.tilt_rate_limit > 0.0 else math.nan
    )
    mid = 0.5 * (sig.leg_length_max + sig.leg_length_min)
    half = 0.5 * (sig.leg_length_max - sig.leg_length_min)
    values["stroke.peak_use_pct"] = 100.0 * _peak_abs(sig.leg_length - mid) / half
    values["velocity.peak_use_pct"] = 100.0 * _peak_abs(sig.leg_velocity) / sig.leg_velocity_max
    values["acceleration.peak_use_pct"] = (
        100.0 * _peak_abs(sig.leg_acceleration) / sig.leg_acceleration_max
    )
    values["limiter.interventions"] = float(sig.limiter_interventions)
    values["fk.residual_max_m"] = _peak_abs(sig.fk_residual)
    values["data.nonfinite_samples"] = float(n_bad)
    moving = [a for a in AXES if a not in inactive_p]
    errors = {a: values[f"{a}.perceived.rms_error"] for a in AXES}
    duration = sig.n * dt
    measured = {
        kind: {a: values.pop(f"_measured.{a}.{kind}") for a in AXES}
        for kind in ("false", "missing")
    }
    for name, thr, false_s, missing_s in (
        (
            THRESHOLD_SETS["design"],
            opt.scoring,
            {a: values[f"{a}.perceived.false_cue_time_s"] for a in AXES},
            {a: values[f"{a}.perceived.missing_cue_time_s"] for a in AXES},
        ),
        (THRESHOLD_SETS["measured"], opt.thresholds, measured["false"], measured["missing"]),
    ):
        thresholds = dict(zip(AXES, thr.as_tuple(), strict=True))
        values.update(
            score_parts(errors, moving, thresholds, false_s, missing_s, duration, name=name)
        )

    notes = []
    if n_bad:
        notes.append(
            f"{n_bad} of {sig.n} samples have a non-finite cue; "
            "cue metrics use the finite samples only"
        )
    for label, axes in (("raw", inactive), ("perceived", inactive_p)):
        if axes:
            names = ", ".join(a for a in AXES if a in axes)
            notes.append(
                f"{label}: aircraft still (< {opt.activity_floor:g} x threshold) in {names}; "
                "correlation, gain and delay undefined there"
            )
    for name in ("leg_length", "leg_velocity", "leg_acceleration", "tilt", "tilt_rate"):
        if not np.isfinite(getattr(sig, name)).all():
            notes.append(f"{name} has non-finite samples; peaks use the finite ones")

    metrics = {
        name: Metric(values[name], spec.unit, spec.better, spec.description)
        for name, spec in METRIC_SPECS.items()
    }
    thresholds = dict(zip(AXES, opt.thresholds.as_tuple(), strict=True))
    return MetricSet(metrics, tuple(notes), thresholds)
