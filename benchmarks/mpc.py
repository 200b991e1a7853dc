"""The MPC cueing algorithm: its step alone, and with the platform stage behind it.

``mpc_step_us_*``: :meth:`washout_sim.cueing.mpc.MpcCueing.step` per loop step, full 6 DOF (the
four channels' model steps and the QP solves due at that step: with the preset, 30 solves
per second and channel spread over the 120 Hz loop, one QP a step), over the benchmark's
recorded cue stream, from its trim. ``mpc_motion_step_us_p50``: the same step plus the
platform stage (``PlatformStage.step``, anti-windup), both in Python as
:func:`washout_sim.tune.mpc_library.run_mpc` runs them, against the classical
``MotionLoop.step`` (one compiled kernel) of the same stream: ``mpc_motion_vs_motion_step``.
``mpc6_step_us_*``: the coupled MPC (``mpc6``) beside it, in turns over the same stream.
Until the loop runs any cueing algorithm (its registry), ``fly`` cannot fly the MPC, so
there is no ``fly_mpc_vs_fly_classical`` figure yet.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from benchmarks.fixtures import PLATFORM, Cues, new_loop
from benchmarks.timing import Sizes, interleaved, percentile_us

__all__ = ["bench_fly_mpc", "bench_mpc"]


def _per_step_ns(
    cues: Cues, n: int, with_stage: bool, preset: str = "mpc"
) -> tuple[np.ndarray, np.ndarray, int]:
    """Wall and thread-CPU durations of ``n`` steps of a fresh MPC (``preset`` ``mpc``, the
    decoupled one, or ``mpc6``, the coupled one), ns; and its solves."""
    from washout_sim.cueing.loader import load_cueing
    from washout_sim.cueing.registry import make_cueing
    from washout_sim.platform import PlatformStage, load_platform

    geom = load_platform(PLATFORM)
    mpc = make_cueing(load_cueing(preset), cues.dt, geom)
    rows = cues.rows
    mpc.reset(rows[0, 0:3], rows[0, 3:6])
    stage = PlatformStage(geom, cues.dt)
    p0 = np.array([0.0, 0.0, -geom.neutral_height_m])
    v = mpc.view()
    pos, att = v["position_B"], v["attitude"]
    stage.reset(np.concatenate([p0 + pos, att]))
    it = mpc.layout.at("solver_iterations")
    wall = np.empty(n, dtype=np.int64)
    cpu = np.empty(n, dtype=np.int64)
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    solves = 0
    cmd = np.empty(3)
    for k in range(n):
        f, w = rows[k, 0:3], rows[k, 3:6]
        c0 = cpu_clock()
        t0 = clock()
        mpc.step(f, w)
        if with_stage:
            np.add(p0, pos, out=cmd)
            po = stage.step(cmd, att)
            if po.scale < 1.0:
                mpc.apply_limit(po.scale)
        t1 = clock()
        cpu[k] = cpu_clock() - c0
        wall[k] = t1 - t0
        solves += mpc.out[it] > 0
    return wall, cpu, solves


def _classical_p50(cues: Cues, n: int) -> float:
    loop = new_loop(cues.dt)
    rows = cues.rows
    wall = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        loop.step(rows[k, 0:3], rows[k, 3:6])
        wall[k] = clock() - t0
    return percentile_us(wall, 50)


def bench_mpc(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """Per-step timing of the MPC over the whole stream (medians over repeats).

    Returns
    -------
    dict of str to float
        ``mpc_step_us_p50``, ``_p99``, ``_max`` (median over repeats of each repeat's
        figure), ``mpc_step_us_max_all`` (the worst step of all repeats),
        ``mpc_step_cpu_us_p50`` / ``_p99`` (thread CPU time), ``mpc_solving_steps``
        (fraction of steps with at least one QP), ``mpc_motion_step_us_p50`` and
        ``mpc_motion_vs_motion_step`` (see the module docstring); ``mpc6_step_us_*`` and
        ``mpc6_step_cpu_us_*`` the same of the coupled MPC (preset ``mpc6``: one QP over
        all six DOF every solve, the legs' rows renewed), measured in turns with the
        decoupled one, and ``mpc6_vs_mpc_step_p99``.
    """
    _per_step_ns(cues, min(cues.n, sizes.warmup_steps), False)
    _per_step_ns(cues, min(cues.n, sizes.warmup_steps), False, "mpc6")
    per: dict[str, list] = {"mpc": [], "mpc6": []}
    solves = 0
    for _ in range(max(1, sizes.repeats)):  # taking turns: the machine's load hits both
        for preset, rows in per.items():
            wall, cpu, n_solves = _per_step_ns(cues, cues.n, False, preset)
            solves = n_solves if preset == "mpc" else solves
            rows.append(
                (
                    percentile_us(wall, 50),
                    percentile_us(wall, 99),
                    wall.max() / 1e3,
                    percentile_us(cpu, 50),
                    percentile_us(cpu, 99),
                )
            )
    p50, p99, mx, c50, c99 = (statistics.median(c) for c in zip(*per["mpc"], strict=True))
    q50, q99, qmx, d50, d99 = (statistics.median(c) for c in zip(*per["mpc6"], strict=True))
    both, classical = [], []
    for _ in range(max(1, sizes.repeats)):  # taking turns: the machine's load hits both
        both.append(percentile_us(_per_step_ns(cues, cues.n, True)[0], 50))
        classical.append(_classical_p50(cues, cues.n))
    m50, c_50 = statistics.median(both), statistics.median(classical)
    return {
        "mpc_step_us_p50": p50,
        "mpc_step_us_p99": p99,
        "mpc_step_us_max": mx,
        "mpc_step_us_max_all": max(row[2] for row in per["mpc"]),
        "mpc_step_cpu_us_p50": c50,
        "mpc_step_cpu_us_p99": c99,
        "mpc_solving_steps": solves / cues.n,
        "mpc_motion_step_us_p50": m50,
        "mpc_motion_vs_motion_step": m50 / c_50,
        "mpc6_step_us_p50": q50,
        "mpc6_step_us_p99": q99,
        "mpc6_step_us_max": qmx,
        "mpc6_step_cpu_us_p50": d50,
        "mpc6_step_cpu_us_p99": d99,
        "mpc6_vs_mpc_step_p99": q99 / p99,
    }


def bench_fly_mpc(scenario, workdir, sizes: Sizes) -> dict[str, float]:
    """``fly_mpc_vs_fly_classical``: the whole ``fly`` (in process, Rerun off) with
    ``--washout mpc`` over ``fly`` with the default classical washout, taking turns,
    medians of wall time; ``fly_mpc_s`` and ``fly_classical_s`` beside it."""
    from washout_sim.run.runs import fly_scenario

    def once(washout: str):
        def run() -> float:
            out = workdir / f"fly-{washout}.mcap"
            t0 = time.perf_counter()
            res = fly_scenario(scenario, washout=washout, rerun="off", progress=False, output=out)
            dt = time.perf_counter() - t0
            if res.end_kind != "completed":
                raise RuntimeError(f"benchmark flight did not complete: {res.end_message}")
            out.unlink()
            return dt

        return run

    med = interleaved(
        {"mpc": once("mpc"), "classical": once("paper")},
        repeats=max(1, sizes.repeats),
        warmup=1,
    )
    return {
        "fly_mpc_s": med["mpc"],
        "fly_classical_s": med["classical"],
        "fly_mpc_vs_fly_classical": med["mpc"] / med["classical"],
    }
