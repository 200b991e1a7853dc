"""Cue metrics: how well the cab's cues follow the aircraft's, raw and as perceived.

Per axis (f_x, f_y, f_z, w_roll, w_pitch, w_yaw) and on both raw and perceived signals:
RMS error, Pearson correlation (Khusro et al. 2020, Vehicles 2(4):625), least-squares gain,
delay and false cues; then overall figures and platform-usage metrics.

Specific force z carries gravity (-9.81 m/s^2) in both aircraft and cab. Errors and
correlation are unaffected by the common offset; gain, delay and false cues are computed on
deviations from the gravity level, which for perceived signals is the otolith's static
response to gravity, ``K * (-g)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sp_fft

from washout_sim.frames import G
from washout_sim.metrics.metric import METRIC_SPECS, Metric, MetricSet
from washout_sim.metrics.signals import CueSignals
from washout_sim.perception import (
    AXES,
    CanalParams,
    OtolithParams,
    PerceptionThresholds,
    perceive,
)

__all__ = [
    "MetricOptions",
    "compute_metrics",
    "rms_error",
    "correlation",
    "ls_gain",
    "delay_s",
    "false_cue_mask",
    "episodes",
]


@dataclass(frozen=True)
class MetricOptions:
    """How the cue metrics are computed.

    Parameters
    ----------
    thresholds : PerceptionThresholds
        Perception thresholds per axis (Benson 1986 / 1989 by default).
    otolith, canals : OtolithParams, CanalParams
        Perception model parameters for the ``perceived`` metrics.
    max_lag_s : float
        Delay search window, +-s.
    activity_floor : float
        Correlation, gain and delay of an axis are undefined (NaN) when the aircraft's RMS
        deviation in it is below this fraction of the axis's threshold: a still aircraft
        axis has no shape to follow.
    """

    thresholds: PerceptionThresholds = field(default_factory=PerceptionThresholds)
    otolith: OtolithParams = field(default_factory=OtolithParams)
    canals: CanalParams = field(default_factory=CanalParams)
    max_lag_s: float = 2.0
    activity_floor: float = 0.1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_lag_s) and self.max_lag_s > 0.0):
            raise ValueError("max_lag_s must be positive")
        if not (math.isfinite(self.activity_floor) and self.activity_floor >= 0.0):
            raise ValueError("activity_floor must be >= 0")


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


def delay_s(a: np.ndarray, c: np.ndarray, dt: float, max_lag_s: float) -> float:
    """Lag of ``c`` behind ``a`` at the cross-correlation peak, s (positive: cab lags).

    At each lag the score is the Pearson correlation of the overlapping, jointly finite
    samples (so neither the overlap's length nor the signal's spectrum biases it). The
    peak is searched within ``+-max_lag_s`` and refined by a parabola through its
    neighbours (sub-sample). NaN if the signals are constant or the peak is not positive.

    Parameters
    ----------
    a, c : numpy.ndarray, shape ``(n,)``
    dt : float
        Sample time, s.
    max_lag_s : float
        Search window, s.
    """
    a = np.asarray(a, float)
    c = np.asarray(c, float)
    m = np.isfinite(a) & np.isfinite(c)
    if m.sum() < 3:
        return math.nan
    mf = m.astype(float)
    a0 = np.where(m, a - a[m].mean(), 0.0)
    c0 = np.where(m, c - c[m].mean(), 0.0)
    if not (a0.any() and c0.any()):
        return math.nan
    n = a0.size
    max_lag = min(n - 1, max(1, int(round(max_lag_s / dt))))
    nfft = sp_fft.next_fast_len(2 * n - 1, real=True)
    spectra = [sp_fft.rfft(x, nfft) for x in (mf, a0, c0, a0 * a0, c0 * c0)]
    M, Af, Cf, AAf, CCf = spectra

    def xc(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        # sum over k of u[k + lag] * v[k], for lag = -max_lag .. max_lag
        r = sp_fft.irfft(u * np.conj(v), nfft)
        return np.concatenate([r[nfft - max_lag :], r[: max_lag + 1]])

    # Pearson correlation of the overlapping, jointly finite parts at each lag: an exact
    # delayed copy scores 1 at its lag whatever the signal's spectrum or length.
    pairs = np.rint(xc(M, M))
    s_a, s_c = xc(M, Af), xc(Cf, M)
    s_aa, s_cc, s_ac = xc(M, AAf), xc(CCf, M), xc(Cf, Af)
    lags = np.arange(-max_lag, max_lag + 1)
    sel = pairs >= 3
    if not sel.any():
        return math.nan
    n_p = pairs[sel]
    cov = s_ac[sel] - s_a[sel] * s_c[sel] / n_p
    var_a = s_aa[sel] - s_a[sel] ** 2 / n_p
    var_c = s_cc[sel] - s_c[sel] ** 2 / n_p
    # An overlap without variance (to FFT rounding) has no correlation to offer.
    ok = (var_a > 1e-9 * float(a0 @ a0)) & (var_c > 1e-9 * float(c0 @ c0))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(ok, cov / np.sqrt(np.where(ok, var_a * var_c, 1.0)), -np.inf)
    lags = lags[sel]
    k = int(np.argmax(r))
    if not r[k] > 0.0:
        return math.nan
    offset = 0.0
    if 0 < k < r.size - 1:
        y0, y1, y2 = r[k - 1], r[k], r[k + 1]
        curv = y0 - 2.0 * y1 + y2
        if curv < 0.0 and np.isfinite(curv):
            offset = 0.5 * (y0 - y2) / curv
    return float((lags[k] + offset) * dt)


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
        wrong = (np.abs(a) <= threshold) | (a * c < 0.0)
    return felt & wrong & np.isfinite(a)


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
) -> None:
    """Per-axis and overall metrics of one domain (``""`` raw or ``"perceived."``)."""
    thr = np.array(options.thresholds.as_tuple())
    A_dev = A - rest
    C_dev = C - rest
    union = np.zeros(A.shape[0], dtype=bool)
    weights, corrs, rms_thr = [], [], []
    for i, axis in enumerate(AXES):
        a, c, a_dev, c_dev = A[:, i], C[:, i], A_dev[:, i], C_dev[:, i]
        key = f"{axis}.{domain}"
        rms = rms_error(a, c)
        mask = np.isfinite(a) & np.isfinite(c)
        activity = _rms(a_dev[mask]) / thr[i]
        active = bool(activity >= options.activity_floor) and mask.sum() >= 2
        out[key + "rms_error"] = rms
        out[key + "correlation"] = correlation(a, c) if active else math.nan
        out[key + "gain"] = ls_gain(a_dev, c_dev) if active else math.nan
        out[key + "delay_s"] = delay_s(a, c, dt, options.max_lag_s) if active else math.nan
        if not active:
            inactive.add(axis)
        fc = false_cue_mask(np.where(mask, a_dev, np.nan), c_dev, thr[i])
        union |= fc
        out[key + "false_cue_count"] = float(episodes(fc))
        out[key + "false_cue_time_s"] = float(np.count_nonzero(fc)) * dt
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
    out[o + "false_cue_count"] = float(episodes(union))
    out[o + "false_cue_time_s"] = float(np.count_nonzero(union)) * dt


def compute_metrics(sig: CueSignals, options: MetricOptions | None = None) -> MetricSet:
    """Compute every cue and platform metric of one run.

    Parameters
    ----------
    sig : CueSignals
    options : MetricOptions, optional

    Returns
    -------
    MetricSet
        Metrics named as in :data:`~washout_sim.metrics.METRIC_SPECS`, in that order.

    Notes
    -----
    Perceived signals come from :func:`washout_sim.perception.perceive` applied to the
    aircraft and to the cab alike, each started from its own first sample's steady state.
    Non-finite samples are excluded per axis; ``data.nonfinite_samples`` counts them.
    """
    opt = MetricOptions() if options is None else options
    dt = sig.dt
    A = np.hstack([sig.f_aircraft, sig.w_aircraft])
    C = np.hstack([sig.f_cab, sig.w_cab])
    fa_p, wa_p = perceive(
        sig.t, sig.f_aircraft, sig.w_aircraft, dt, otolith=opt.otolith, canals=opt.canals
    )
    fc_p, wc_p = perceive(sig.t, sig.f_cab, sig.w_cab, dt, otolith=opt.otolith, canals=opt.canals)
    rest_raw = np.array([0.0, 0.0, -G, 0.0, 0.0, 0.0])
    # Perceived rest level: the models' static response to gravity and to no rotation.
    rest_p = np.array([0.0, 0.0, -G * opt.otolith.dc_gain, 0.0, 0.0, 0.0])
    values: dict[str, float] = {}
    inactive: set[str] = set()
    _cue_metrics(values, "", A, C, rest_raw, dt, opt, inactive)
    inactive_p: set[str] = set()
    _cue_metrics(
        values,
        "perceived.",
        np.hstack([fa_p, wa_p]),
        np.hstack([fc_p, wc_p]),
        rest_p,
        dt,
        opt,
        inactive_p,
    )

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
    bad = ~(np.isfinite(A).all(axis=1) & np.isfinite(C).all(axis=1))
    n_bad = int(np.count_nonzero(bad))
    values["data.nonfinite_samples"] = float(n_bad)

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
