"""How much to measure, and how: warm-up, repeats, medians and percentiles."""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Sizes", "FULL", "QUICK", "median_of", "interleaved", "percentile_us", "note"]


@dataclass(frozen=True)
class Sizes:
    """Sizes of one benchmark run.

    Attributes
    ----------
    duration_s : float or None
        Flight duration; None flies the bundled scenario as it is (60 s).
    repeats : int
        Timed repeats of each measurement (the median is reported).
    warmup : int
        Untimed runs before them.
    warmup_steps : int
        Steps of the untimed warm-up of the per-step measurements.
    filter_samples : int
        Samples per channel of the filter benchmark.
    process_repeats : int
        Timed runs of each whole command (:mod:`benchmarks.process`): a process's time
        varies more than an in-process one, so more of them.
    process_pairs : int
        Back-to-back pairs of ``fly`` and the JSBSim script
        (:func:`benchmarks.process.bench_process_pairs`).
    """

    duration_s: float | None
    repeats: int
    warmup: int
    warmup_steps: int
    filter_samples: int
    process_repeats: int
    process_pairs: int


#: The real figures: a 60 s flight at 120 Hz (7200 steps); one hour at 120 Hz for the filters.
FULL = Sizes(
    duration_s=None,
    repeats=3,
    warmup=1,
    warmup_steps=1200,
    filter_samples=432_000,
    process_repeats=7,
    process_pairs=11,
)
#: Smoke-test sizes: every code path, meaningless figures.
QUICK = Sizes(
    duration_s=1.0,
    repeats=1,
    warmup=1,
    warmup_steps=20,
    filter_samples=5_000,
    process_repeats=1,
    process_pairs=2,
)


def median_of(fn: Callable[[], float], *, repeats: int, warmup: int) -> tuple[float, list[float]]:
    """Call ``fn`` ``warmup`` times untimed, then ``repeats`` times.

    ``fn`` returns its own measured time (so set-up outside the timed part stays out).

    Returns
    -------
    median : float
    values : list of float
        The ``repeats`` measurements, in order.
    """
    for _ in range(warmup):
        fn()
    values = [fn() for _ in range(max(1, repeats))]
    return statistics.median(values), values


def interleaved(
    fns: dict[str, Callable[[], float | tuple[float, ...]]], *, repeats: int, warmup: int
) -> dict[str, float | tuple[float, ...]]:
    """Like :func:`median_of` for several ``fn`` at once, taking turns (a, b, c, a, b, c):
    a change in the machine's load then hits every one of them, not only one, and their
    ratios stay fair.

    Each ``fn`` returns one measurement or a tuple of them (e.g. wall and CPU time);
    the result holds, by name, the median of each.
    """
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    values: dict[str, list] = {name: [] for name in fns}
    for _ in range(max(1, repeats)):
        for name, fn in fns.items():
            values[name].append(fn())
    out: dict[str, float | tuple[float, ...]] = {}
    for name, v in values.items():
        if isinstance(v[0], tuple):
            out[name] = tuple(statistics.median(c) for c in zip(*v, strict=True))
        else:
            out[name] = statistics.median(v)
    return out


def percentile_us(ns: np.ndarray, q: float) -> float:
    """``q``-th percentile (0..100) of durations in ns, in microseconds."""
    return float(np.percentile(ns, q)) / 1e3


def note(msg: str) -> None:
    """A progress line on stderr (stdout carries the table or the JSON object)."""
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)
