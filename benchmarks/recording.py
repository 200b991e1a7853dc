"""Logging cost per loop step: MCAP (everything ``fly`` writes) and Rerun (``save`` mode).

Both step a fresh motion loop over the recorded cues, untimed, and time only the
recording calls of each step with ``time.perf_counter_ns``:

* MCAP: :meth:`RunRecorder.write_block` with Rerun off, over blocks of ``BLOCK_S`` as
  ``fly`` writes them -- the five signal topics, the Foxglove pose, transform and scene
  topics, and events;
* Rerun: :meth:`RerunLogger.log_step` with the arguments :class:`RunRecorder` passes,
  into a temporary ``.rrd``.

The per-step figure is (sum of the step calls + ``close``) / steps, so the batched work
(MCAP chunk compression and writes, Rerun's ``send_columns`` every 120 steps, the final
flush) is amortised over the steps; opening the files is a per-run cost and left out.
Rerun encodes and writes in background threads: with two cores they compete with the
loop, and ``close`` waits for them.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.fixtures import SCENARIO, Cues, new_loop
from benchmarks.timing import Sizes, median_of
from washout_sim.flight.runner import CUE_FIELDS
from washout_sim.pipeline import run_metadata
from washout_sim.platform.stage import OUTPUT
from washout_sim.record import RerunLogger
from washout_sim.record.run_recorder import RunRecorder
from washout_sim.runs import BLOCK_S

__all__ = ["bench_mcap", "bench_rerun"]


def _mcap_once(cues: Cues, n: int, wd: Path, tag: str) -> float:
    loop = new_loop(cues.dt)
    meta = run_metadata(
        scenario=SCENARIO,
        scenario_file="",
        aircraft="737",
        rate_hz=1.0 / cues.dt,
        washout=loop.washout_params,
        geometry=loop.geometry,
        source="fly",
    )
    out = wd / f"mcap-{tag}.mcap"
    rec = RunRecorder(
        out,
        metadata=meta,
        attachments=[],
        geometry=loop.geometry,
        cueing=loop.cueing,
        platform_layout=OUTPUT,
        tilt_rate_limit_rad_s=loop.washout_params.tilt_rate_limit_rad_s,
        rerun_mode="off",
        rrd_path=None,
        aircraft_fields=CUE_FIELDS,
        recording_name=SCENARIO,
    )
    rows = cues.rows[:n]
    t_all = np.round(np.arange(n) * cues.dt * 1e9).astype(np.int64)
    size = max(1, round(BLOCK_S / cues.dt))
    clock = time.perf_counter_ns
    total = 0
    for k0 in range(0, n, size):
        blk_rows = rows[k0 : k0 + size]
        blk = loop.run_block(blk_rows[:, 0:3], blk_rows[:, 3:6])
        t0 = clock()
        rec.write_block(t_all[k0 : k0 + size], blk_rows, blk)
        total += clock() - t0
    t0 = clock()
    rec.close()
    total += clock() - t0
    out.unlink()
    return total / 1e9


def _rerun_once(cues: Cues, n: int, wd: Path, tag: str) -> float:
    loop = new_loop(cues.dt)
    g = loop.geometry
    rrd = wd / f"rerun-{tag}.rrd"
    logger = RerunLogger(
        "save",
        rrd_path=rrd,
        recording_name=SCENARIO,
        geometry={
            "base_joints_B": np.asarray(g.base_joints_m, dtype=float),
            "platform_joints_P": np.asarray(g.platform_joints_m, dtype=float),
            "pilot_head_P": np.asarray(g.pilot_head_m, dtype=float),
            "min_length": g.min_length_m,
            "max_length": g.max_length_m,
            "tilt_rate_limit_rad_s": math.radians(loop.washout_params.tilt.rate_limit_deg_s),
        },
    )
    rows, step, log = cues.rows, loop.step, logger.log_step
    clock = time.perf_counter_ns
    total = 0
    for k in range(n):
        row = rows[k]
        wo, po = step(row[0:3], row[3:6])
        t_ns = round(k * cues.dt * 1e9)
        t0 = clock()
        log(
            t_ns,
            f_aircraft=row[0:3],
            w_aircraft=row[3:6],
            f_cab=po.cab_specific_force,
            w_cab=po.cab_angular_velocity,
            tilt=wo.tilt,
            tilt_rate=wo.tilt_rate,
            lengths=po.length,
            p_BP_B=po.pose[:3],
            attitude=po.pose[3:6],
            legs_top_B=po.legs_top_B,
        )
        total += clock() - t0
    t0 = clock()
    logger.close()
    total += clock() - t0
    if not rrd.stat().st_size > 0:
        raise RuntimeError(f"{rrd} is empty")
    rrd.unlink()
    return total / 1e9


def _bench(once, cues: Cues, sizes: Sizes, key: str) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="bench-record-") as d:
        wd = Path(d)
        once(cues, min(cues.n, sizes.warmup_steps), wd, "warm")
        count = [0]

        def timed() -> float:
            count[0] += 1
            return once(cues, cues.n, wd, str(count[0]))

        s, _ = median_of(timed, repeats=sizes.repeats, warmup=0)
    return {key: s / cues.n * 1e6}


def bench_mcap(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """``mcap_us_per_step``: MCAP recording per loop step, microseconds (median)."""
    return _bench(_mcap_once, cues, sizes, "mcap_us_per_step")


def bench_rerun(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """``rerun_us_per_step``: Rerun ``save`` logging per loop step, microseconds (median)."""
    return _bench(_rerun_once, cues, sizes, "rerun_us_per_step")
