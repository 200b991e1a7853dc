"""``washout-sim omct``'s work: all ten OMCT tests at the 12 frequencies, both cores.

What ``omct`` runs between parsing and printing: every (test, frequency) point through
``MotionLoop.run_block`` from neutral, shared out over a process pool
(:func:`washout_sim.omct.run_omct`), real servo, ``paper`` washout, default platform and
amplitudes. ``omct_s`` is its wall time (target <= 10 s on a 2-core machine, issue 17);
``omct_serial_s`` the same in one process, so the pool's gain reads as their ratio.
"""

from __future__ import annotations

import time

from benchmarks.timing import Sizes, interleaved
from washout_sim.omct import FREQUENCIES_RAD_S, TESTS, run_omct
from washout_sim.omct.signals import n_steps
from washout_sim.platform import load_platform
from washout_sim.washout import load_washout

__all__ = ["bench_omct"]


def bench_omct(sizes: Sizes, *, quick: bool = False) -> dict[str, float]:
    """Wall time of all ten tests (one in quick mode), pooled and in one process."""
    wp, geom = load_washout("paper"), load_platform("default")
    tests = (2,) if quick else tuple(TESTS)

    def timed(workers: int):
        def fn() -> float:
            t0 = time.perf_counter()
            run_omct(wp, geom, tests=tests, workers=workers)
            return time.perf_counter() - t0

        return fn

    med = interleaved(
        {"pool": timed(2), "serial": timed(1)}, repeats=sizes.repeats, warmup=sizes.warmup
    )
    steps = len(tests) * sum(n_steps(float(w), 1.0 / 120.0) for w in FREQUENCIES_RAD_S)
    return {
        "omct_s": float(med["pool"]),
        "omct_serial_s": float(med["serial"]),
        "omct_steps": float(steps),
    }
