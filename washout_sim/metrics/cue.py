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

import functools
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
    return _rms_error(*_joint(np.asarray(a, float), np.asarray(c, float)))


def _rms_error(a: np.ndarray, c: np.ndarray) -> float:
    # the _joint samples (the per-axis metrics share them)
    if a.size == 0:
        return math.nan
    return float(np.sqrt(np.mean((c - a) ** 2)))


def correlation(a: np.ndarray, c: np.ndarray) -> float:
    """Pearson correlation of ``c`` with ``a`` over jointly finite samples.

    NaN when fewer than two samples remain or either signal is constant there.
    """
    return _correlation(*_joint(np.asarray(a, float), np.asarray(c, float)))


def _correlation(
    a: np.ndarray, c: np.ndarray, mean_a: float | None = None, mean_c: float | None = None
) -> float:
    # mean_a, mean_c: a.mean() and c.mean() if the caller has them
    if a.size < 2:
        return math.nan
    a = a - (a.mean() if mean_a is None else mean_a)
    c = c - (c.mean() if mean_c is None else mean_c)
    den = math.sqrt(float(a @ a) * float(c @ c))
    if den == 0.0:
        return math.nan
    return float(min(max((a @ c) / den, -1.0), 1.0))  # np.clip's result, NaN included


def ls_gain(a: np.ndarray, c: np.ndarray) -> float:
    """Least-squares scale ``k`` minimising ``|c - k a|`` (jointly finite samples).

    Pass deviations from the gravity level for specific force z. NaN if ``a`` is all zero.
    """
    return _ls_gain(*_joint(np.asarray(a, float), np.asarray(c, float)))


def _ls_gain(a: np.ndarray, c: np.ndarray) -> float:
    aa = float(a @ a)
    if aa == 0.0:
        return math.nan
    return float(a @ c) / aa


@functools.lru_cache(maxsize=32)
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


class _DelayReference:
    """The aircraft's side of :func:`delay_s`, for the jointly finite samples ``finite``.

    ``spectra`` is None when no delay is defined whatever the cab does (fewer than three
    samples, or an aircraft signal without variation). Not to be changed once made (a
    plain class, not a dataclass: the module is imported when a run closes, where defining
    a dataclass costs about a millisecond).
    """

    __slots__ = ("finite", "dt", "max_lag", "nfft", "spectra", "sel", "pairs", "s_a",
                 "var_a", "ok_a", "lags")  # fmt: skip

    def __init__(
        self,
        finite: np.ndarray,  # (n,) bool
        dt: float,
        max_lag: int = 0,
        nfft: int = 0,
        spectra: tuple[np.ndarray, ...] | None = None,  # conj(rfft) of the mask, of a0
        sel: np.ndarray | None = None,  # (2 max_lag + 1,) bool: lags with >= 3 sample pairs
        pairs: np.ndarray | None = None,  # sample pairs at the selected lags
        s_a: np.ndarray | None = None,  # sum of a0 over each overlap
        var_a: np.ndarray | None = None,  # sum of squared deviations of a0 over each overlap
        ok_a: np.ndarray | None = None,  # the aircraft varies over the overlap
        lags: np.ndarray | None = None,  # the selected lags, samples
    ) -> None:
        self.finite, self.dt, self.max_lag, self.nfft, self.spectra = (
            finite, dt, max_lag, nfft, spectra
        )  # fmt: skip
        self.sel, self.pairs, self.s_a, self.var_a, self.ok_a, self.lags = (
            sel, pairs, s_a, var_a, ok_a, lags
        )  # fmt: skip


def _xc(product: np.ndarray, nfft: int, max_lag: int) -> np.ndarray:
    """``sum_k u[k + lag] v[k]`` for ``lag = -max_lag .. max_lag``, from the product
    ``rfft(u, nfft) * conj(rfft(v, nfft))``."""
    r = np.fft.irfft(product, nfft)
    return np.concatenate([r[nfft - max_lag :], r[: max_lag + 1]])


def _lag_window(n: int, dt: float, max_lag_s: float) -> tuple[int, int]:
    """The delay search's largest lag and FFT length for ``n`` samples."""
    max_lag = min(n - 1, max(1, int(round(max_lag_s / dt))))
    return max_lag, _fast_len(n + max_lag)  # no circular wrap within the window


def _delay_reference(a: np.ndarray, m: np.ndarray, dt: float, max_lag_s: float) -> _DelayReference:
    """What :func:`delay_s` computes from the aircraft signal ``a`` alone over the jointly
    finite samples ``m``: the same for every cab signal that is finite there."""
    a0 = _centred(a, m)
    if a0 is None:
        return _DelayReference(m, dt)
    max_lag, nfft = _lag_window(a0.size, dt, max_lag_s)
    f_m = np.fft.rfft(m.astype(float), nfft)
    conj_m = np.conj(f_m)
    conj_a = np.conj(np.fft.rfft(a0, nfft))
    overlaps = _overlaps(_xc(f_m * conj_m, nfft, max_lag), max_lag)
    s_a = _xc(f_m * conj_a, nfft, max_lag)
    s_aa = _xc(f_m * np.conj(np.fft.rfft(a0 * a0, nfft)), nfft, max_lag)
    return _reference(m, dt, max_lag, nfft, (conj_m, conj_a), overlaps, s_a, s_aa, float(a0 @ a0))


def _centred(a: np.ndarray, m: np.ndarray, joint: _Joint | None = None) -> np.ndarray | None:
    """``a`` less its mean over ``m``, zero outside ``m``; None when no delay is defined
    whatever the cab does (fewer than three samples, or no variation). ``joint``: what
    the caller knows of ``m`` and the mean (:class:`_Joint`)."""
    if (m.sum() if joint is None else joint.count) < 3:
        return None
    if joint is None:
        a0 = np.where(m, a - a[m].mean(), 0.0)
    else:
        a0 = joint.centred(a, joint.mean_a)
    return a0 if a0.any() else None


class _Joint:
    """An axis's jointly finite samples ``m`` (all of them: ``full``), their number and
    the means over them of the aircraft's and the cab's signal: what the per-axis metrics
    share instead of selecting them again."""

    __slots__ = ("m", "full", "count", "mean_a", "mean_c")

    def __init__(self, m: np.ndarray, full: bool, count: int, mean_a: float, mean_c: float):
        self.m, self.full, self.count, self.mean_a, self.mean_c = m, full, count, mean_a, mean_c

    def centred(self, x: np.ndarray, mean: float) -> np.ndarray:
        """``np.where(m, x - mean, 0.0)``, without the selection when it selects all."""
        return x - mean if self.full else np.where(self.m, x - mean, 0.0)


def _overlaps(pairs: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From the mask's lag sums with itself (:func:`_xc`): the lags with at least three
    sample pairs (bool), their sample pairs and the lags, samples."""
    pairs = np.rint(pairs)
    sel = pairs >= 3
    return sel, pairs[sel], np.arange(-max_lag, max_lag + 1)[sel]


def _reference(
    m: np.ndarray,
    dt: float,
    max_lag: int,
    nfft: int,
    spectra: tuple[np.ndarray, ...],
    overlaps: tuple[np.ndarray, np.ndarray, np.ndarray],
    s_a: np.ndarray,
    s_aa: np.ndarray,
    aa: float,
) -> _DelayReference:
    """A :class:`_DelayReference` from the mask's :func:`_overlaps`, the lag sums of
    ``a0`` and ``a0**2`` with the mask (:func:`_xc`) and ``aa = a0 @ a0``."""
    # Pearson correlation of the overlapping, jointly finite parts at each lag: an exact
    # delayed copy scores 1 at its lag whatever the signal's spectrum or length.
    sel, n_p, lags = overlaps
    s_a = s_a[sel]
    var_a = s_aa[sel] - s_a**2 / n_p
    # An overlap without variance (to FFT rounding) has no correlation to offer.
    ok_a = var_a > 1e-9 * aa
    return _DelayReference(m, dt, max_lag, nfft, spectra, sel, n_p, s_a, var_a, ok_a, lags)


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
    s_c = _xc(f_c * conj_m, nfft, max_lag)
    s_cc = _xc(np.fft.rfft(c0 * c0, nfft) * conj_m, nfft, max_lag)
    s_ac = _xc(f_c * conj_a, nfft, max_lag)
    return _peak_lag(ref, s_c, s_cc, s_ac, float(c0 @ c0), min_peak)


def _peak_lag(
    ref: _DelayReference,
    s_c: np.ndarray,
    s_cc: np.ndarray,
    s_ac: np.ndarray,
    cc: float,
    min_peak: float,
) -> float:
    """The delay from the cab's lag sums (:func:`_xc` of ``c0`` and ``c0**2`` with the
    mask, of ``c0`` with ``a0``) and ``cc = c0 @ c0``."""
    sel, n_p = ref.sel, ref.pairs
    s_c, s_cc, s_ac = s_c[sel], s_cc[sel], s_ac[sel]
    cov = s_ac - ref.s_a * s_c / n_p
    var_a = ref.var_a
    var_c = s_cc - s_c**2 / n_p
    ok = ref.ok_a & (var_c > 1e-9 * cc)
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


#: The most memory the delay searches' shared buffers may take, bytes (:class:`_DelayWork`:
#: about 100 bytes per FFT point, so runs up to about 12 min at 120 Hz); a longer run's
#: searches transform one signal per call, as :func:`delay_s` does (bounded memory).
_WORK_BYTES = 8 << 20

#: An aircraft side to compute: ``(a, m)`` as :func:`_delay_reference` takes them.
_Source = tuple[np.ndarray, np.ndarray]


class _DelayWork:
    """What the delay searches of one run share: FFT buffers and the mask's spectrum.

    numpy plans an FFT (its twiddle factors) at every call, which costs a good part of a
    minute's transform: an axis's transforms go in one call (``a0``, ``a0**2``, ``c0``,
    ``c0**2``) and its inverse transforms in another (132 calls a run became 26), in two
    buffers reused from axis to axis (a new large array is page faults, which cost as much
    again: all six axes in one call was slower for that). The mask's spectrum
    and sample pairs are those of every axis with the same finite samples (most often all
    of them). numpy transforms each row of a batch as it transforms it alone, so the numbers
    are bit for bit those of :func:`_delay_reference` and :func:`_delay_from`.

    Parameters
    ----------
    n : int
        Samples of every signal searched.
    dt, max_lag_s : float
        As :func:`delay_s` takes them.
    """

    def __init__(self, n: int, dt: float, max_lag_s: float) -> None:
        self.n, self.dt, self.max_lag_s = n, dt, max_lag_s
        self.max_lag, self.nfft = _lag_window(n, dt, max_lag_s) if n >= 3 else (0, 1)
        self.batched = 100 * self.nfft <= _WORK_BYTES
        self._real: np.ndarray | None = None  # (5, nfft): signals in, lag sums out
        self._spec: np.ndarray | None = None  # (5, nfft // 2 + 1): spectra, products
        self._masks: list[tuple] = []  # (mask, all samples, f_m, conj_m, overlaps)
        # the lag window of an inverse transform (:func:`_xc`): the last lags, the first
        self._window = np.r_[self.nfft - self.max_lag : self.nfft, : self.max_lag + 1]

    def _buffers(self) -> tuple[np.ndarray, np.ndarray]:
        if self._real is None or self._spec is None:
            self._real = np.empty((5, self.nfft))
            self._spec = np.empty((5, self.nfft // 2 + 1), dtype=complex)
        return self._real, self._spec

    def _mask(self, m: np.ndarray, full: bool | None) -> tuple:
        """``rfft`` of the mask ``m``, its conjugate and its :func:`_overlaps`; ``full``:
        whether ``m`` selects every sample, if known."""
        for u, u_full, f_m, conj_m, overlaps in self._masks:
            if (full and u_full) or u is m or np.array_equal(u, m):
                return f_m, conj_m, overlaps
        f_m = np.fft.rfft(m.astype(float), self.nfft)
        conj_m = np.conj(f_m)
        overlaps = _overlaps(_xc(f_m * conj_m, self.nfft, self.max_lag), self.max_lag)
        self._masks.append((m, bool(m.all()) if full is None else full, f_m, conj_m, overlaps))
        return f_m, conj_m, overlaps

    def delay(
        self,
        src: _Source | _DelayReference,
        c: np.ndarray | None,
        min_peak: float,
        *,
        keep: bool = False,
        joint: _Joint | None = None,
    ) -> tuple[_DelayReference, float]:
        """The aircraft's side and the delay of cab signal ``c`` (None: NaN) against it.

        ``src`` is a reference made for these samples or the ``(a, m)`` to make one from;
        ``keep``: the reference made keeps its spectra, to serve other cab signals later
        (otherwise it serves this one only); ``joint``: the facts of the samples ``m``
        the caller has (:class:`_Joint`).
        """
        if not self.batched:
            ref = src
            if not isinstance(ref, _DelayReference):
                ref = _delay_reference(*ref, self.dt, self.max_lag_s)
            return ref, (math.nan if c is None else _delay_from(ref, c, min_peak))
        n, nfft, max_lag = self.n, self.nfft, self.max_lag
        a0: np.ndarray | None = None
        if isinstance(src, _DelayReference):
            ref = src
            if ref.spectra is None or c is None or not ref.sel.any():
                return ref, math.nan
            if (ref.nfft, ref.max_lag) != (nfft, max_lag):  # made for other samples
                return ref, _delay_from(ref, c, min_peak)
            m = ref.finite
        else:
            a, m = src
            a0 = _centred(a, m, joint)
            if a0 is None:
                return _DelayReference(m, self.dt), math.nan
        real, spec = self._buffers()
        if a0 is not None:
            aa = float(a0 @ a0)
            real[0, :n] = a0
            np.multiply(a0, a0, out=real[1, :n])
            del a0
        scored = False
        if c is not None:
            if joint is None:
                c0 = np.where(m, c - c[m].mean(), 0.0)
            else:
                c0 = joint.centred(c, joint.mean_c)
            if c0.any():
                scored, cc = True, float(c0 @ c0)
                real[2, :n] = c0
                np.multiply(c0, c0, out=real[3, :n])
            del c0
        made = not isinstance(src, _DelayReference)
        lo, hi = (0 if made else 2), (4 if scored else 2)
        if lo == hi:  # a given reference and a cab without variation
            return ref, math.nan
        np.fft.rfft(real[lo:hi, :n], nfft, axis=1, out=spec[lo:hi])
        # The products _delay_reference and _delay_from transform, in their operand order
        # (the rows: 0 a0, 1 a0**2, 2 c0, 3 c0**2, 4 the cross term).
        if made:
            f_m, conj_m, overlaps = self._mask(m, None if joint is None else joint.full)
            np.conjugate(spec[0], out=spec[0])
            conj_a = spec[0].copy() if keep else spec[0]  # read before s_a replaces it
        else:
            conj_m, conj_a = ref.spectra
        if scored:
            np.multiply(spec[2], conj_a, out=spec[4])  # s_ac
            np.multiply(spec[2], conj_m, out=spec[2])  # s_c
            np.multiply(spec[3], conj_m, out=spec[3])  # s_cc
        if made:
            np.multiply(f_m, spec[0], out=spec[0])  # s_a
            np.conjugate(spec[1], out=spec[1])
            np.multiply(f_m, spec[1], out=spec[1])  # s_aa
        hi = 5 if scored else 2
        np.fft.irfft(spec[lo:hi], nfft, axis=1, out=real[lo:hi])
        sums = np.zeros((5, self._window.size))
        sums[lo:hi] = real[lo:hi, self._window]  # what _xc keeps of each
        if made:
            spectra = (conj_m, conj_a) if keep else ()  # () serves this cab only
            ref = _reference(m, self.dt, max_lag, nfft, spectra, overlaps, sums[0], sums[1], aa)
        if not (scored and ref.sel.any()):
            return ref, math.nan
        return ref, _peak_lag(ref, sums[2], sums[3], sums[4], cc, min_peak)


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
        abs_a, abs_c = np.abs(a), np.abs(c)
        lo, hi = _episodes(
            finite, abs_a, abs_c, a * c < 0.0, threshold, dt, min_duration_s, release
        )
    return np.column_stack([lo, hi]).astype(np.int64)


def _episodes(
    finite: np.ndarray | None,
    abs_a: np.ndarray,
    abs_c: np.ndarray,
    opposite: np.ndarray,
    threshold: float,
    dt: float,
    min_duration_s: float,
    release: float,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`false_cue_episodes` from ``finite``, ``|a|``, ``|c|`` and ``a * c < 0`` (what
    its four uses per axis share): the episodes' starts and ends, int64 arrays. ``finite``
    None: ``a`` is NaN wherever either is not finite (no comparison holds there)."""
    not_given = (abs_a <= threshold) | opposite
    level = release * threshold
    hold = (abs_c > level) & not_given
    if finite is not None:
        hold &= finite
    if level <= threshold:  # above the threshold is above the release level: hold too
        start = hold & (abs_c > threshold)
    else:
        start = (
            (abs_c > threshold) & not_given
            if finite is None
            else finite & (abs_c > threshold) & not_given
        )
    if not start.any():
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    # Runs of `hold`; `start` implies `hold`, so an episode is the part of a run from its
    # first to its last sample above the threshold: the hysteresis bridges dips that stay
    # above the release level, it does not stretch the tail of a cue that faded.
    padded = np.zeros(hold.size + 2, dtype=bool)
    padded[1:-1] = hold
    edges = np.flatnonzero(padded[1:] != padded[:-1])  # rise, fall, rise, fall, ...
    run_lo, run_hi = edges[0::2], edges[1::2]
    starts = np.flatnonzero(start)
    first = np.searchsorted(starts, run_lo)  # first start sample at or after a run's start
    last = np.searchsorted(starts, run_hi) - 1  # last start sample before a run's end
    has = first <= last
    lo = starts[np.minimum(first, starts.size - 1)]
    hi = starts[np.maximum(last, 0)] + 1
    keep = has & ((hi - lo) * dt >= min_duration_s - 1e-9 * dt)
    return lo[keep].astype(np.int64, copy=False), hi[keep].astype(np.int64, copy=False)


def _episode_mask(n: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    for i, j in zip(lo.tolist(), hi.tolist(), strict=True):
        mask[i:j] = True
    return mask


def episodes(mask: np.ndarray) -> int:
    """Number of contiguous runs of ``True`` in a boolean ``(n,)`` array."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return 0
    return int(m[0]) + int(np.count_nonzero(m[1:] & ~m[:-1]))


def _peak_abs(x: np.ndarray) -> float:
    x = np.abs(np.asarray(x, float))
    peak = x.max() if x.size else math.nan
    if math.isfinite(peak):  # no inf, no NaN (max propagates it): the finite ones' peak
        return float(peak)
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def _cue_metrics(
    out: dict[str, float],
    domain: str,
    A: list[np.ndarray],
    C: list[np.ndarray],
    rest: np.ndarray,
    dt: float,
    options: MetricOptions,
    inactive: set[str],
    work: _DelayWork,
    delays: tuple[_DelayReference, ...] | None = None,
) -> list[np.ndarray]:
    """Per-axis and overall metrics of one domain (``""`` raw or ``"perceived."``).

    Raw: per-sample false cues against the measured thresholds (diagnostic). Perceived:
    false-cue episodes against the scoring thresholds. ``delays``: the aircraft's side of
    each axis's delay (:class:`CueReference`), used where its finite samples are the
    jointly finite ones. ``A``, ``C``: the aircraft's and the cab's signal per axis, ``(n,)``
    each, in :data:`AXES` order; ``work``: the delay searches' shared buffers. Returns
    each axis's jointly finite samples.
    """
    perceived = bool(domain)
    thr = np.array((options.scoring if perceived else options.thresholds).as_tuple())
    floor = np.array(options.thresholds.as_tuple())
    fc_name = "false_cue_" if perceived else "raw_false_cue_"
    n = A[0].shape[0]
    union = np.zeros(n, dtype=bool)
    # perceived: missing cues, and both kinds again under the measured thresholds (the
    # score under both sets, :mod:`washout_sim.metrics.score`)
    missing = np.zeros(n, dtype=bool)
    weights, corrs, rms_thr = [], [], []
    masks = []
    for i, axis in enumerate(AXES):
        # one axis at a time: long runs never hold more than a column of deviations
        a, c = A[i], C[i]
        key = f"{axis}.{domain}"
        mask = np.isfinite(a) & np.isfinite(c)
        masks.append(mask)
        full = bool(mask.all())
        # what rms_error and correlation select (a copy of all, if all)
        a_j, c_j = (a.copy(), c.copy()) if full else (a[mask], c[mask])
        # and ls_gain of the deviations a - rest: the same samples (the rest level is finite,
        # so the deviations are finite where the signals are: _rms has none to drop)
        a_d, c_d = a_j - rest[i], c_j - rest[i]
        rms = _rms_error(a_j, c_j)
        activity = (float(np.sqrt(np.mean(a_d**2))) if a_d.size else math.nan) / floor[i]
        active = bool(activity >= options.activity_floor) and a_j.size >= 2
        out[key + "rms_error"] = rms
        out[key + "gain"] = _ls_gain(a_d, c_d) if active else math.nan
        del a_d, c_d
        if active:
            joint = _Joint(mask, full, a_j.size, a_j.mean(), c_j.mean())
            out[key + "correlation"] = _correlation(a_j, c_j, joint.mean_a, joint.mean_c)
            del a_j, c_j
            ref = delays[i] if delays is not None else None
            if ref is None or not np.array_equal(ref.finite, mask):
                ref = (a, mask)  # made from the joint samples, as delay_s does
            _, out[key + "delay_s"] = work.delay(ref, c, options.min_peak_correlation, joint=joint)
        else:
            del a_j, c_j
            out[key + "correlation"] = math.nan
            out[key + "delay_s"] = math.nan
            inactive.add(axis)
        a_m = a - rest[i] if full else np.where(mask, a - rest[i], np.nan)
        c_dev = c - rest[i]
        if perceived:
            with np.errstate(invalid="ignore"):
                abs_a, abs_c = np.abs(a_m), np.abs(c_dev)
                opposite = a_m * c_dev < 0.0
            del a_m, c_dev

            def eps(
                abs_x: np.ndarray, abs_y: np.ndarray, t: float, opposite=opposite
            ) -> tuple[np.ndarray, np.ndarray]:
                # false_cue_episodes(x, y, t, ...) of the x and y whose |.| these are; a_m
                # is NaN wherever the two are not both finite (no finite mask needed)
                return _episodes(
                    None,
                    abs_x,
                    abs_y,
                    opposite,
                    t,
                    dt,
                    options.false_cue_min_s,
                    options.false_cue_release,
                )

            lo, hi = eps(abs_a, abs_c, thr[i])
            fc = _episode_mask(n, lo, hi)
            count = lo.size
            # a missing cue is a false cue with the roles exchanged: the aircraft's cue is
            # above threshold and the cab does not give it (below threshold or reversed)
            lo, hi = eps(abs_c, abs_a, thr[i])
            mc = _episode_mask(n, lo, hi)
            missing |= mc
            out[key + "missing_cue_count"] = float(lo.size)
            out[key + "missing_cue_time_s"] = float(np.count_nonzero(mc)) * dt
            # not catalogued: the inputs of ``score.measured``, taken out by the caller
            for kind, (lo, hi) in (
                ("false", eps(abs_a, abs_c, floor[i])),
                ("missing", eps(abs_c, abs_a, floor[i])),
            ):
                out[f"_measured.{axis}.{kind}"] = float(np.sum(hi - lo)) * dt
            del abs_a, abs_c, opposite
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
    return masks


def _perceived(
    t: np.ndarray, f: np.ndarray, w: np.ndarray, dt: float, opt: MetricOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Perceived specific force and rates, shape ``(n, 3)`` each."""
    return perceive(t, f, w, dt, otolith=opt.otolith, canals=opt.canals)


def _columns(f: np.ndarray, w: np.ndarray) -> list[np.ndarray]:
    """The six axes' signals of ``f`` and ``w`` (``(n, 3)`` each), views in AXES order."""
    return [f[:, 0], f[:, 1], f[:, 2], w[:, 0], w[:, 1], w[:, 2]]


class _DomainReference:
    """The aircraft's signals of one domain (raw or perceived) and their delay sides."""

    __slots__ = ("A", "delays")

    def __init__(self, A: np.ndarray, delays: tuple[_DelayReference, ...]) -> None:
        self.A = A  # (n, 6), AXES order, read-only
        self.delays = delays  # per axis, over the aircraft's finite samples


def _domain_reference(A: np.ndarray, work: _DelayWork) -> _DomainReference:
    A.setflags(write=False)
    finite = np.isfinite(A)
    delays = tuple(
        work.delay((A[:, i], finite[:, i]), None, 0.0, keep=True)[0] for i in range(len(AXES))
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
    work = _DelayWork(sig.n, dt, opt.max_lag_s)
    raw = _domain_reference(np.hstack([sig.f_aircraft, sig.w_aircraft]), work)
    perceived = _domain_reference(
        np.hstack(_perceived(sig.t, sig.f_aircraft, sig.w_aircraft, dt, opt)), work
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
    # The delay searches' buffers, shared by the two domains and their axes.
    work = _DelayWork(sig.n, dt, opt.max_lag_s)
    # One domain at a time, its arrays dropped before the next (bounded memory on long runs).
    if reference is None:
        A, delays = _columns(sig.f_aircraft, sig.w_aircraft), None
    else:
        A, delays = list(reference.raw.A.T), reference.raw.delays
    masks = _cue_metrics(
        values, "", A, _columns(sig.f_cab, sig.w_cab), rest_raw, dt, opt, inactive, work, delays
    )
    # a sample is bad where any of its twelve cues is not finite: not jointly in some axis
    finite = np.logical_and.reduce(masks)  # (the delay work keeps the masks: no in-place)
    n_bad = sig.n - int(np.count_nonzero(finite))
    del A, masks, finite
    inactive_p: set[str] = set()
    if reference is None:
        A, delays = _columns(*_perceived(sig.t, sig.f_aircraft, sig.w_aircraft, dt, opt)), None
    else:
        A, delays = list(reference.perceived.A.T), reference.perceived.delays
    C = _columns(*_perceived(sig.t, sig.f_cab, sig.w_cab, dt, opt))
    _cue_metrics(values, "perceived.", A, C, rest_p, dt, opt, inactive_p, work, delays)
    del A, C, work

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
