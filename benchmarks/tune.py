"""``washout-sim tune``'s trials: simulated seconds per wall second, speed-up, memory.

A trial replays the benchmark flight's aircraft cues (kept in memory, as ``tune`` keeps
the flights of its library) through the motion loop and computes the metrics and the
score (:func:`washout_sim.tune.executors.run_trial`). Each trial takes other parameters
(tilt gain and surge high-pass frequency on a grid), as a study's would.

- ``tune_scenario_s_per_s``: simulated seconds evaluated per wall second, one worker in
  this process (target >= 600: a 60 s scenario in 0.1 s, issue 18).
- ``tune_pool_speedup`` and ``tune_dask_speedup``: one batch of trials on two workers
  (process pool; local Dask cluster of two processes) against one worker; the executors
  are started and warmed up before the clock starts (target >= 1.7x each).
- ``tune_rss_growth_mb``: growth of this process's resident memory from trial 20 to the
  last of many trials (200 in quick mode, 1000 in full), one worker: memory stays flat.
"""

from __future__ import annotations

import time

from benchmarks.fixtures import PLATFORM, WASHOUT, Cues
from benchmarks.timing import Sizes, interleaved, note
from washout_sim.cueing.loader import load_cueing
from washout_sim.platform import load_platform
from washout_sim.record.contract import F_A, W_A
from washout_sim.tune.executors import Context, DaskExecutor, LocalExecutor
from washout_sim.tune.library import FlownScenario, Library, prepare_library
from washout_sim.tune.space import Constraints

__all__ = ["bench_tune"]


def _context(cues: Cues) -> Context:
    sc = FlownScenario("bench", 1.0 / cues.dt, cues.rows[:, F_A].copy(), cues.rows[:, W_A].copy())
    start = load_cueing(WASHOUT)
    # as `tune` does: the aircraft's side of the metrics computed once, before the trials
    lib = prepare_library(Library((sc,), load_platform(PLATFORM), (1.0,)), start)
    return Context(lib, start, Constraints((("max_stroke_use_pct", 100.0),)))


def _trials(n: int, offset: int = 0) -> list[dict[str, float]]:
    return [
        {"tilt.gain": 0.3 + 0.9 * ((i * 37) % 101) / 100.0,
         "translational.x.omega_hp": 0.8 + 3.2 * ((i * 53) % 97) / 96.0}
        for i in range(offset, offset + n)
    ]  # fmt: skip


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def bench_tune(cues: Cues, sizes: Sizes, *, quick: bool = False) -> dict[str, float]:
    """The figures of the module docstring."""
    ctx = _context(cues)
    sim_s = ctx.library.simulated_s
    n_batch = 8 if quick else 16
    one = LocalExecutor(ctx, 1)
    one.map(_trials(2))  # compiled kernels loaded, perception filters built once

    def timed(ex):
        def fn() -> float:
            t0 = time.perf_counter()
            ex.map(_trials(n_batch))
            return time.perf_counter() - t0

        return fn

    pool = LocalExecutor(ctx, 2)
    dask = DaskExecutor(ctx, "local", 2)
    try:
        for ex in (pool, dask):
            ex.map(_trials(4))  # workers up, the library received, kernels loaded
        med = interleaved(
            {"one": timed(one), "pool": timed(pool), "dask": timed(dask)},
            repeats=sizes.repeats,
            warmup=0,
        )
    finally:
        pool.close()
        dask.close()
    n_mem = 200 if quick else 1000
    note(f"tune: memory over {n_mem} trials, one worker")
    rss0 = 0.0
    for i, values in enumerate(_trials(n_mem)):
        one.map([values])
        if i == 19:
            rss0 = _rss_mb()
    growth = _rss_mb() - rss0
    return {
        "tune_scenario_s_per_s": n_batch * sim_s / med["one"],
        "tune_trial_s": med["one"] / n_batch,
        "tune_pool_speedup": med["one"] / med["pool"],
        "tune_dask_speedup": med["one"] / med["dask"],
        "tune_rss_growth_mb": growth,
        "tune_memory_trials": float(n_mem),
    }
