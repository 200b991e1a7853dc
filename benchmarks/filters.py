"""The washout's linear filters in batch against scipy on the same coefficients.

Ours: the two :class:`~washout_sim.maths.lti.FilterBank` objects ``ClassicalWashout`` builds --
the translational bank (position, velocity and acceleration high-passes of x, y, z; nine
channels) and the open-loop bank (tilt low-pass of y and x, rotational high-passes of p,
q, r; five channels) -- each ``run`` over one long ``(n, channels)`` array from the
neutral state. scipy: each channel's own Tustin coefficients (unpadded), called directly
on a contiguous copy of its column (prepared outside the timing; scipy's best case), by
``lfilter`` with a zero initial state, and by ``sosfilt`` after ``tf2sos``. The ratio is
ours over the faster of the two. Outputs are checked to agree, so both sides compute the
same thing.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import signal

from benchmarks.fixtures import WASHOUT
from benchmarks.timing import Sizes, interleaved
from washout_sim.cueing.classical.filters import rotational_tf, tilt_tf, translational_tfs
from washout_sim.cueing.loader import load_cueing
from washout_sim.maths.lti import FilterBank, tustin

__all__ = ["washout_banks", "bench_filters"]

#: Largest relative difference (to the channel's peak) accepted between ours and scipy.
AGREE_REL = 1e-6


def washout_banks(dt: float) -> list[FilterBank]:
    """The translational and open-loop banks of the default washout, as the washout has."""
    p = load_cueing(WASHOUT)
    tr, ro = p.translational, p.rotational
    tfs = [translational_tfs(a) for a in (tr.x, tr.y, tr.z)]
    trans = [tfs[a][kind] for kind in range(3) for a in range(3)]
    lp = tilt_tf(p.tilt)
    ind = [lp, lp, *(rotational_tf(a) for a in (ro.roll, ro.pitch, ro.yaw))]
    return [FilterBank(trans, dt), FilterBank(ind, dt)]


def bench_filters(dt: float, sizes: Sizes) -> dict[str, float]:
    """Time the banks and scipy on ``sizes.filter_samples`` samples per channel.

    Returns ``filters_ours_s``, ``filters_lfilter_s``, ``filters_sosfilt_s`` (medians, s,
    all 14 channels), ``filters_vs_scipy`` and ``filters_max_rel_diff``.
    """
    banks = washout_banks(dt)
    n = sizes.filter_samples
    rng = np.random.default_rng(8)
    inputs = [rng.standard_normal((n, b.n_channels)) for b in banks]
    coeffs = [tustin(tf, dt) for b in banks for tf in b.tfs]
    sos = [signal.tf2sos(b, a) for b, a in coeffs]
    columns = [np.ascontiguousarray(u[:, i]) for u in inputs for i in range(u.shape[1])]
    outs: dict[str, list[np.ndarray]] = {}

    def ours() -> float:
        t0 = time.perf_counter()
        ys = []
        for bank, u in zip(banks, inputs, strict=True):
            bank.reset()
            ys.append(bank.run(u))
        dt_s = time.perf_counter() - t0
        outs["ours"] = [y[:, i] for y in ys for i in range(y.shape[1])]
        return dt_s

    def lfilter() -> float:
        t0 = time.perf_counter()
        ys = [
            signal.lfilter(b, a, x, zi=np.zeros(len(a) - 1))[0]
            for (b, a), x in zip(coeffs, columns, strict=True)
        ]
        dt_s = time.perf_counter() - t0
        outs["lfilter"] = ys
        return dt_s

    def sosfilt() -> float:
        t0 = time.perf_counter()
        ys = [
            signal.sosfilt(s, x, zi=np.zeros((s.shape[0], 2)))[0]
            for s, x in zip(sos, columns, strict=True)
        ]
        dt_s = time.perf_counter() - t0
        outs["sosfilt"] = ys
        return dt_s

    med = interleaved(
        {"ours": ours, "lfilter": lfilter, "sosfilt": sosfilt},
        repeats=max(5, sizes.repeats),
        warmup=sizes.warmup,
    )
    ours_s, lf_s, sos_s = med["ours"], med["lfilter"], med["sosfilt"]
    worst = 0.0
    for other in ("lfilter", "sosfilt"):
        for y, z in zip(outs["ours"], outs[other], strict=True):
            worst = max(worst, float(np.max(np.abs(y - z)) / max(np.max(np.abs(y)), 1e-300)))
    if not worst <= AGREE_REL:
        raise RuntimeError(f"filter outputs disagree with scipy (relative {worst:.3g})")
    return {
        "filters_ours_s": ours_s,
        "filters_lfilter_s": lf_s,
        "filters_sosfilt_s": sos_s,
        "filters_vs_scipy": ours_s / min(lf_s, sos_s),
        "filters_max_rel_diff": worst,
    }
