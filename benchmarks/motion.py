"""The motion side: one online step, and replay of a whole recorded cue stream.

``MotionLoop.step`` is washout, limiter (with anti-windup back into the washout), inverse
kinematics, actuator guard, servo, forward kinematics and cab cues: one compiled kernel
call plus the Python side's event reporting. Batch replay is ``MotionLoop.run_block`` over
the whole stream, as ``replay`` and ``fly`` run it (in blocks of 0.5 s there): the same
kernel stepped in compiled code, back in Python only when the platform's event queue needs
emptying (its events are records, worded after the block). The
limiter's anti-windup feeds every limited step back into the washout's state, so the
washout cannot run ahead of the platform: there is no vectorised form of the whole loop.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from benchmarks.fixtures import Cues, new_loop
from benchmarks.timing import Sizes, median_of, percentile_us
from washout_sim.cueing.classical.washout import WASHOUT
from washout_sim.cueing.compiled import LOOP
from washout_sim.platform.stage import STAGE
from washout_sim.record.contract import F_A, W_A
from washout_sim.run.runs import replay_cues

__all__ = ["bench_motion_step", "bench_call_dispatch", "bench_replay", "bench_replay_mcap"]


_STAGE, _WASHOUT, _LOOP = STAGE.record_dtype, WASHOUT.record_dtype, LOOP.record_dtype


@numba.njit(nogil=True)
def _nothing(stage, loop, washout, F, W, fresh, k0, cmd_rows, fault_rows, out_rows):
    # views each buffer as its record, as the block kernel does, and reads one field of each
    s = stage.view(_STAGE)[0]
    w = washout.view(_WASHOUT)[0]
    lp = loop.view(_LOOP)[0]
    return s.st.step + w.par.dt + lp.p_neutral_B[2] + F[k0, 0]


def bench_call_dispatch(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """What handing the loop's buffers to its kernel costs per call.

    ``MotionLoop.step`` calls the block kernel (:func:`~washout_sim.cueing.classical
    .algorithm.classical_block`) once per step with each stage's one buffer (the platform
    stage's, the loop's, the washout's) and the block's row arrays: numba checks and
    unboxes each argument. ``motion_call_us`` is a call of a kernel that does nothing but
    view the buffers as their records, with the same arguments; against
    ``motion_step_us_p50`` it is the share of an online step (``live``, ``fly
    --realtime``) spent handing over the data.
    """
    loop = new_loop(cues.dt)
    args = (*loop._args, loop._F1, loop._W1, loop._fresh1, 0, loop._cmd1, loop._fault1,
            loop._out1)  # fmt: skip
    n = max(2000, sizes.warmup_steps)

    def per_call() -> float:
        _nothing(*args)
        t0 = time.perf_counter_ns()
        for _ in range(n):
            _nothing(*args)
        return (time.perf_counter_ns() - t0) / n / 1e3

    calls = [per_call() for _ in range(max(3, sizes.repeats))]
    return {
        "motion_call_us": statistics.median(calls),
        "motion_call_arrays": float(sum(isinstance(a, np.ndarray) for a in args)),
    }


def _per_step_ns(cues: Cues, n: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Wall and thread-CPU durations of ``n`` steps of a fresh loop, ns; limited steps.

    The CPU clock is read outside the wall-clock window, so it does not inflate the wall
    figure; the difference between the two is time the thread was not running (other
    processes on the machine, mostly).
    """
    loop = new_loop(cues.dt)
    step = loop.step
    rows = cues.rows
    wall = np.empty(n, dtype=np.int64)
    cpu = np.empty(n, dtype=np.int64)
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    limited = 0
    for k in range(n):
        f, w = rows[k, F_A], rows[k, W_A]  # views, as fly passes them
        c0 = cpu_clock()
        t0 = clock()
        _, po = step(f, w)
        t1 = clock()
        cpu[k] = cpu_clock() - c0
        wall[k] = t1 - t0
        limited += po.scale < 1.0
    return wall, cpu, limited


def bench_motion_step(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """Per-step timing of ``MotionLoop.step`` over the whole stream, from neutral.

    The p50, p99, max and mean of each repeat are taken, and the median over repeats
    reported; ``motion_step_us_max_all`` is the worst step of all repeats (garbage
    collection and the other processes on the machine included: the loop runs with GC on,
    as ``fly``). ``motion_step_cpu_us_*`` are the same percentiles of the thread's CPU
    time per step (the clock calls in its window, about 0.5 us, included): what the step
    costs when nothing else competes for the core.
    """
    _per_step_ns(cues, min(cues.n, sizes.warmup_steps))
    per = []
    limited = 0
    for _ in range(max(1, sizes.repeats)):
        wall, cpu, limited = _per_step_ns(cues, cues.n)
        per.append(
            (
                percentile_us(wall, 50),
                percentile_us(wall, 99),
                wall.max() / 1e3,
                wall.mean() / 1e3,
                percentile_us(cpu, 50),
                percentile_us(cpu, 99),
            )
        )
    p50, p99, mx, mean, c50, c99 = (statistics.median(c) for c in zip(*per, strict=True))
    return {
        "motion_step_us_p50": p50,
        "motion_step_us_p99": p99,
        "motion_step_us_max": mx,
        "motion_step_us_max_all": max(row[2] for row in per),
        "motion_step_us_mean": mean,
        "motion_step_cpu_us_p50": c50,
        "motion_step_cpu_us_p99": c99,
        "motion_limited_fraction": limited / cues.n,
    }


def _replay_once(cues: Cues, n: int) -> float:
    loop = new_loop(cues.dt)
    f_A, w_A = cues.rows[:n, F_A], cues.rows[:n, W_A]
    t0 = time.perf_counter()
    loop.run_block(f_A, w_A)
    return time.perf_counter() - t0


def bench_replay(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """Steps per second of the motion side over the whole stream (``run_block``), nothing
    recorded."""
    _replay_once(cues, min(cues.n, sizes.warmup_steps))
    s, _ = median_of(lambda: _replay_once(cues, cues.n), repeats=sizes.repeats, warmup=0)
    return {"replay_steps_per_s": cues.n / s}


def bench_replay_mcap(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """Steps per second of ``replay`` (Rerun off) of the recording: read it, run the
    motion side, write the MCAP -- the ``washout-sim replay --rerun off`` command."""
    with tempfile.TemporaryDirectory(prefix="bench-replay-") as wd:
        count = [0]

        def once() -> float:
            out = Path(wd) / f"replay-{count[0]}.mcap"
            count[0] += 1
            t0 = time.perf_counter()
            res = replay_cues(cues.mcap, rerun="off", progress=False, output=out)
            dt = time.perf_counter() - t0
            out.unlink()
            if res.steps != cues.n:
                raise RuntimeError(f"replay ran {res.steps} steps, expected {cues.n}")
            return dt

        s, _ = median_of(once, repeats=sizes.repeats, warmup=sizes.warmup)
    return {"replay_mcap_steps_per_s": cues.n / s}
