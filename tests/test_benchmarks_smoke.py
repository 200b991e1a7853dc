"""Smoke test of ``python -m benchmarks``: a ``--quick`` run produces every figure.

Only the presence and finiteness of the figures is checked, never their values: speed
depends on the machine and is not a test.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

FIGURES = (
    "fly_vs_jsbsim",
    "fly_s",
    "jsbsim_s",
    "motion_step_us_p50",
    "motion_step_us_p99",
    "motion_step_us_max",
    "replay_steps_per_s",
    "replay_mcap_steps_per_s",
    "filters_vs_scipy",
    "mcap_us_per_step",
    "mcap_close_ms",
    "rerun_us_per_step",
    "fly_process_vs_jsbsim_process",
    "fly_process_vs_jsbsim_process_paired",
    "fly_process_s",
    "jsbsim_process_s",
    "help_process_s",
    "scenarios_process_s",
    "python_process_s",
    "replay_long_peak_rss_mb",
    "omct_s",
    "tune_scenario_s_per_s",
    "tune_pool_speedup",
    "tune_dask_speedup",
    "tune_rss_growth_mb",
    "live_lateness_ms_p99",
    "live_latency_ms_p99",
    "live_busy_lateness_ms_p99",
    "live_busy_latency_ms_p99",
    "mpc_step_us_p50",
    "mpc_step_us_p99",
    "mpc_step_us_max",
    "mpc6_step_us_p50",
    "mpc6_step_us_p99",
    "mpc6_vs_mpc_step_p99",
    "fly_mpc_vs_fly_classical",
    "motion_call_us",
)
TARGETED = (
    "fly_vs_jsbsim",
    "fly_process_vs_jsbsim_process",
    "fly_process_vs_jsbsim_process_paired",
    "help_process_s",
    "scenarios_process_s",
    "motion_step_us_p99",
    "mpc_step_us_p50",
    "mpc_step_us_p99",
    "mpc6_step_us_p50",
    "mpc6_step_us_p99",
    "replay_steps_per_s",
    "replay_mcap_steps_per_s",
    "mcap_us_per_step",
    "filters_vs_scipy",
    "replay_long_peak_rss_mb",
    "omct_s",
    "tune_scenario_s_per_s",
    "tune_pool_speedup",
    "tune_dask_speedup",
    "tune_rss_growth_mb",
    "live_lateness_ms_p99",
    "live_latency_ms_p99",
)


def test_quick_json_has_every_figure():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--json", "--quick"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(proc.stdout)  # stdout holds the JSON object and nothing else
    for key in FIGURES:
        assert key in doc, f"missing {key}"
        v = doc[key]
        assert isinstance(v, float) and math.isfinite(v), f"{key} = {v!r}"
    assert set(doc["status"]) == set(TARGETED)
    assert set(doc["status"].values()) <= {"PASS", "MISS"}
    assert doc["quick"] is True
    assert doc["machine"]["cores"] >= 1
