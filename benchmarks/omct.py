"""``washout-sim omct``'s work: all ten OMCT tests at the 12 frequencies, both cores.

What ``omct`` runs between parsing and printing: every (test, frequency) point through
``MotionLoop.run_block`` from neutral, shared out over a process pool
(:func:`washout_sim.omct.run_omct`), real servo, ``paper`` washout, default platform and
amplitudes. ``omct_s`` is its wall time (target <= 10 s on a 2-core machine, issue 17),
``omct_cpu_s`` the CPU time of all its processes (what a loaded machine cannot hide);
``omct_serial_s`` the wall time in one process, so the pool's gain reads as their ratio.
"""

from __future__ import annotations

import os
import time

from benchmarks.timing import Sizes, interleaved
from washout_sim.cueing.loader import load_cueing
from washout_sim.omct import FREQUENCIES_RAD_S, TESTS, run_omct
from washout_sim.omct.signals import n_steps
from washout_sim.platform import load_platform

__all__ = ["bench_omct"]


def bench_omct(sizes: Sizes, *, quick: bool = False) -> dict[str, float]:
    """Wall time of all ten tests (one in quick mode), pooled and in one process."""
    wp, geom = load_cueing("paper"), load_platform("default")
    tests = (2,) if quick else tuple(TESTS)

    def timed(workers: int):
        def fn() -> tuple[float, float]:
            c0, t0 = os.times(), time.perf_counter()
            run_omct(wp, geom, tests=tests, workers=workers)
            wall, c1 = time.perf_counter() - t0, os.times()
            # the pool's workers are joined by then, so their CPU time is counted
            cpu = c1.user + c1.system + c1.children_user + c1.children_system
            return wall, cpu - (c0.user + c0.system + c0.children_user + c0.children_system)

        return fn

    med = interleaved(
        {"pool": timed(2), "serial": timed(1)}, repeats=sizes.repeats, warmup=sizes.warmup
    )
    steps = len(tests) * sum(n_steps(float(w), 1.0 / 120.0) for w in FREQUENCIES_RAD_S)
    return {
        "omct_s": float(med["pool"][0]),
        "omct_cpu_s": float(med["pool"][1]),
        "omct_serial_s": float(med["serial"][0]),
        "omct_steps": float(steps),
    }
