"""The executors on a synthetic library (no JSBSim): a local Dask cluster's workers run
trials with fixed glibc malloc thresholds, without Dask's profiler and with less frequent
housekeeping, and score them exactly as this process does."""

from __future__ import annotations

import os
import time

import dask
import numpy as np
import pytest
from test_metrics_cue import flight

from washout_sim.cueing.loader import load_cueing
from washout_sim.platform import load_platform
from washout_sim.tune.executors import (
    Context,
    DaskExecutor,
    run_trial,
    run_trials,
    split_batch,
)
from washout_sim.tune.library import FlownScenario, Library, prepare_library
from washout_sim.tune.space import Constraints

pytest.importorskip("dask.distributed")

TRIALS = [{"tilt.gain": 0.4}, {"tilt.gain": 1.1, "translational.x.omega_hp": 3.0}]


@pytest.fixture(scope="module")
def ctx() -> Context:
    t = np.arange(0.0, 8.0, 1.0 / 120.0)
    f, w = flight(t)
    f, w = 0.2 * f, 0.2 * w  # gentle: within the platform's envelope
    f[:, 2] -= 0.8 * 9.80665
    sc = FlownScenario("synthetic", 120.0, f, w)
    start = load_cueing("paper")
    lib = prepare_library(Library((sc,), load_platform("default"), (1.0,)), start)
    return Context(lib, start, Constraints((("max_stroke_use_pct", 100.0),)))


def _bits(results) -> list:
    return [repr(r) for r in results]  # repr: every float's digits, NaN equal to NaN


def test_local_cluster_runs_with_fixed_malloc_thresholds_no_profiler_less_housekeeping(
    ctx, monkeypatch
):
    # A nanny started with Dask's defaults earlier in this process leaves its
    # MALLOC_TRIM_THRESHOLD_ in os.environ (Dask's documented side effect): not ours.
    for name in ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_"):
        monkeypatch.delenv(name, raising=False)
    environ = dict(os.environ)
    assert dask.config.get("distributed.worker.profile.enabled") is True  # Dask's default
    ex = DaskExecutor(ctx, "local", 1)
    try:
        env = ex.client.run(
            lambda: (os.environ["MALLOC_TRIM_THRESHOLD_"], os.environ["MALLOC_MMAP_THRESHOLD_"])
        )
        assert list(env.values()) == [(str(64 * 2**20), str(32 * 2**20))]
        # profiler off, housekeeping less often: as the worker sees its configuration
        for key, value in {
            "distributed.worker.profile.enabled": False,
            "distributed.admin.tick.interval": "1s",
            "distributed.admin.system-monitor.interval": "5s",
            "distributed.worker.memory.monitor-interval": "1s",
        }.items():
            assert list(ex.client.run(dask.config.get, key).values()) == [value], key
        tick_s = ex.cluster.scheduler.periodic_callbacks["tick"].callback_time / 1000
        assert tick_s == 1.0  # the scheduler was made with them too
        # only while the cluster started: this process keeps Dask's defaults, its own
        # environment untouched by the nanny
        assert dask.config.get("distributed.worker.profile.enabled") is True
        assert dict(os.environ) == environ
        assert _bits(ex.map(TRIALS)) == _bits(run_trial(ctx, v) for v in TRIALS)
    finally:
        ex.close()


@pytest.mark.parametrize("n, parts", [(16, 2), (7, 3), (5, 8), (1, 4), (9, 1), (4, 0)])
def test_a_batch_splits_into_contiguous_pieces_of_near_equal_size(n, parts):
    batch = list(range(n))
    pieces = split_batch(batch, parts)
    assert [x for p in pieces for x in p] == batch
    assert len(pieces) == min(max(parts, 1), n)
    sizes = [len(p) for p in pieces]
    assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1
    assert split_batch([], parts) == []


class _SyncClient:
    """Runs each submitted task at once; keeps its trials and the workers it asks for."""

    def __init__(self, nthreads: dict[str, int]) -> None:
        self.threads, self.tasks = nthreads, []

    def nthreads(self) -> dict[str, int]:
        return self.threads

    def submit(self, fn, *args, pure=True, workers=None, allow_other_workers=False):
        self.tasks.append((args[1], workers, allow_other_workers))
        return fn(*args)

    def gather(self, futures):
        return list(futures)


def test_dask_map_sends_one_task_per_worker_thread_and_keeps_the_order(ctx):
    trials = [{"tilt.gain": 0.3 + 0.1 * i} for i in range(7)]
    ex = object.__new__(DaskExecutor)  # the cluster stands aside: the split is under test
    ex.client, ex.ctx_future = _SyncClient({"tcp://b": 2, "tcp://a": 1}), ctx
    assert _bits(ex.map(trials)) == _bits(run_trial(ctx, v) for v in trials)
    assert ex.client.tasks == [
        (trials[:3], ["tcp://a"], True),
        (trials[3:5], ["tcp://b"], True),
        (trials[5:], ["tcp://b"], True),
    ]
    ex.client.tasks.clear()
    assert _bits(ex.map(trials[:2])) == _bits(run_trial(ctx, v) for v in trials[:2])
    assert ex.client.tasks == [([trials[0]], ["tcp://a"], True), ([trials[1]], ["tcp://b"], True)]
    ex.client = _SyncClient({})  # no worker yet: one task, for whichever joins
    assert _bits(ex.map(trials[:2])) == _bits(run_trials(ctx, trials[:2]))
    assert ex.client.tasks == [(trials[:2], None, False)]


def test_a_local_cluster_runs_a_batch_on_both_workers_at_once(ctx):
    from dask.distributed import get_task_stream

    ex = DaskExecutor(ctx, "local", 2)
    try:
        trials = [{"tilt.gain": 0.3 + 0.1 * i} for i in range(4)]
        here = [run_trial(ctx, v) for v in trials]
        ex.map(trials)  # the scheduler has seen the task's duration: as in a study
        for _ in range(2):
            # this process busy in between, as the driver asking Optuna for the next
            # batch: the scheduler (in this process) then put both tasks on one worker
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 1.0:
                run_trial(ctx, trials[0])
            with get_task_stream(ex.client) as ts:
                assert _bits(ex.map(trials)) == _bits(here)
            assert len(ts.data) == 2
            assert len({t["worker"] for t in ts.data}) == 2  # not one after the other
    finally:
        ex.close()
