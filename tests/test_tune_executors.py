"""The executors on a synthetic library (no JSBSim): a local Dask cluster's workers run
trials with glibc's adaptive malloc thresholds and without Dask's profiler, and score them
exactly as this process does."""

from __future__ import annotations

import os

import dask
import numpy as np
import pytest
from test_metrics_cue import flight

from washout_sim.platform import load_platform
from washout_sim.tune.executors import Context, DaskExecutor, run_trial
from washout_sim.tune.library import FlownScenario, Library, prepare_library
from washout_sim.tune.space import Constraints
from washout_sim.washout import load_washout

pytest.importorskip("dask.distributed")

TRIALS = [{"tilt.gain": 0.4}, {"tilt.gain": 1.1, "translational.x.omega_hp": 3.0}]


@pytest.fixture(scope="module")
def ctx() -> Context:
    t = np.arange(0.0, 8.0, 1.0 / 120.0)
    f, w = flight(t)
    f, w = 0.2 * f, 0.2 * w  # gentle: within the platform's envelope
    f[:, 2] -= 0.8 * 9.80665
    sc = FlownScenario("synthetic", 120.0, f, w)
    start = load_washout("paper")
    lib = prepare_library(Library((sc,), load_platform("default"), (1.0,)), start)
    return Context(lib, start, Constraints((("max_stroke_use_pct", 100.0),)))


def _bits(results) -> list:
    return [repr(r) for r in results]  # repr: every float's digits, NaN equal to NaN


def test_local_cluster_workers_keep_glibc_malloc_thresholds_and_no_profiler(ctx, monkeypatch):
    # A nanny started with Dask's defaults earlier in this process leaves its
    # MALLOC_TRIM_THRESHOLD_ in os.environ (Dask's documented side effect): not ours.
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    assert dask.config.get("distributed.worker.profile.enabled") is True  # Dask's default
    ex = DaskExecutor(ctx, "local", 1)
    try:
        trim = ex.client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_")
        profile = ex.client.run(dask.config.get, "distributed.worker.profile.enabled")
        assert list(trim.values()) == [None]
        assert list(profile.values()) == [False]
        # only while the cluster started: this process keeps Dask's defaults
        assert dask.config.get("distributed.worker.profile.enabled") is True
        assert "MALLOC_TRIM_THRESHOLD_" not in os.environ
        assert _bits(ex.map(TRIALS)) == _bits(run_trial(ctx, v) for v in TRIALS)
    finally:
        ex.close()
