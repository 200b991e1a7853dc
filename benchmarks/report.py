"""Targets of this round, the table for people and the JSON object."""

from __future__ import annotations

import json
import math

from benchmarks.machine import format_machine

__all__ = ["TARGETS", "KEYS", "status", "fly_budget", "format_table", "to_json"]

#: key -> (comparison, target). A miss is reported, never an error (speed is not a test).
#: Issue 30 set the recorder's, replay's, fly's, the filters' and tune's, and kept the
#: motion side where it was (223,535 steps/s, p99 13.7 us: "keep").
TARGETS: dict[str, tuple[str, float]] = {
    "fly_vs_jsbsim": ("<=", 2.0),
    "fly_process_vs_jsbsim_process": ("<=", 2.5),
    "fly_process_vs_jsbsim_process_paired": ("<=", 2.5),
    "help_process_s": ("<=", 0.3),
    "scenarios_process_s": ("<=", 0.3),
    "motion_step_us_p99": ("<=", 15.0),
    "mpc_step_us_p50": ("<=", 700.0),
    "mpc_step_us_p99": ("<=", 2000.0),
    "mpc6_step_us_p50": ("<=", 700.0),
    "mpc6_step_us_p99": ("<=", 2000.0),
    "replay_steps_per_s": (">=", 200000.0),
    "replay_mcap_steps_per_s": (">=", 100000.0),
    "mcap_us_per_step": ("<=", 5.0),
    "filters_vs_scipy": ("<=", 1.0),
    "replay_long_peak_rss_mb": ("<=", 1024.0),
    "omct_s": ("<=", 10.0),
    "tune_scenario_s_per_s": (">=", 2500.0),
    "tune_pool_speedup": (">=", 1.7),
    "tune_dask_speedup": (">=", 1.7),
    "tune_rss_growth_mb": ("<=", 20.0),
    "live_lateness_ms_p99": ("<=", 1.0),
    "live_latency_ms_p99": ("<=", 1.0),
}

#: Every figure, in table order: key -> (unit, what it is).
KEYS: dict[str, tuple[str, str]] = {
    "fly_vs_jsbsim": ("x", "fly (Rerun off) / JSBSim stepping alone, same flight"),
    "fly_s": ("s", "fly, whole command (set-up, loop, MCAP)"),
    "jsbsim_s": ("s", "JSBSim alone: Flight set-up + fdm.run() x n_steps"),
    "flight_s": ("s", "flight side alone: Flight set-up + Flight.step to the end"),
    "fly_vs_jsbsim_cpu": ("x", "the same ratio in CPU time (both processes of fly)"),
    "fly_cpu_s": ("s", "fly, CPU time of both processes"),
    "jsbsim_cpu_s": ("s", "JSBSim alone, CPU time"),
    "flight_cpu_s": ("s", "flight side alone, CPU time"),
    "fly_steps": ("", "loop steps of the flight"),
    "fly_process_vs_jsbsim_process": ("x", "whole processes: fly -q --rerun off / JSBSim script"),
    "fly_process_s": ("s", "python -m washout_sim fly SCENARIO --rerun off -q, whole process"),
    "jsbsim_process_s": ("s", "plain JSBSim script, same aircraft, ICs, rate, duration"),
    "fly_process_vs_jsbsim_process_cpu": ("x", "the same ratio in CPU time"),
    "fly_process_cpu_s": ("s", "fly process, CPU time (its forked child included)"),
    "jsbsim_process_cpu_s": ("s", "JSBSim script process, CPU time"),
    "fly_process_vs_jsbsim_process_paired": (
        "x",
        "the same, median of back-to-back pairs (order alternating)",
    ),
    "fly_process_vs_jsbsim_process_paired_cpu": ("x", "the same pairs' ratio in CPU time"),
    "fly_process_paired_s": ("s", "fly process in those pairs (median)"),
    "jsbsim_process_paired_s": ("s", "JSBSim script process in those pairs (median)"),
    "process_pairs": ("", "pairs timed"),
    "help_process_s": ("s", "python -m washout_sim --help, whole process"),
    "scenarios_process_s": ("s", "python -m washout_sim scenarios, whole process"),
    "python_process_s": ("s", "python -c pass (the interpreter's start-up, for scale)"),
    "help_process_cpu_s": ("s", "--help, CPU time"),
    "scenarios_process_cpu_s": ("s", "scenarios, CPU time"),
    "python_process_cpu_s": ("s", "python -c pass, CPU time"),
    "motion_step_us_p50": ("us", "MotionLoop.step, median step"),
    "fly_mpc_s": ("s", "fly with --washout mpc, in process (median)"),
    "fly_classical_s": ("s", "fly with the classical washout, the same run (median)"),
    "fly_mpc_vs_fly_classical": ("x", "fly with the MPC over fly with the classical washout"),
    "motion_call_us": ("us", "a kernel call with the loop's buffers and rows, doing nothing"),
    "motion_call_arrays": ("", "arrays the loop hands its kernel per call"),
    "motion_step_us_p99": ("us", "MotionLoop.step, 99th percentile"),
    "motion_step_us_max": ("us", "MotionLoop.step, slowest step (median over repeats)"),
    "motion_step_us_max_all": ("us", "MotionLoop.step, slowest step of all repeats"),
    "motion_step_us_mean": ("us", "MotionLoop.step, mean step"),
    "motion_step_cpu_us_p50": ("us", "MotionLoop.step, thread CPU time, median step"),
    "motion_step_cpu_us_p99": ("us", "MotionLoop.step, thread CPU time, 99th percentile"),
    "motion_limited_fraction": ("", "share of steps the smooth limiter scaled"),
    "mpc_step_us_p50": ("us", "MpcCueing.step (full 6 DOF, QPs due included), median step"),
    "mpc_step_us_p99": ("us", "MpcCueing.step, 99th percentile"),
    "mpc_step_us_max": ("us", "MpcCueing.step, slowest step (median over repeats)"),
    "mpc_step_us_max_all": ("us", "MpcCueing.step, slowest step of all repeats"),
    "mpc_step_cpu_us_p50": ("us", "MpcCueing.step, thread CPU time, median step"),
    "mpc_step_cpu_us_p99": ("us", "MpcCueing.step, thread CPU time, 99th percentile"),
    "mpc_solving_steps": ("", "share of steps with at least one QP solve"),
    "mpc_motion_step_us_p50": ("us", "MpcCueing.step + PlatformStage.step (Python), median"),
    "mpc_motion_vs_motion_step": ("x", "that / MotionLoop.step (classical, compiled), medians"),
    "mpc6_step_us_p50": ("us", "Mpc6Cueing.step (coupled 6 DOF, legs), median step"),
    "mpc6_step_us_p99": ("us", "Mpc6Cueing.step, 99th percentile"),
    "mpc6_step_us_max": ("us", "Mpc6Cueing.step, slowest step (median over repeats)"),
    "mpc6_step_cpu_us_p50": ("us", "Mpc6Cueing.step, thread CPU time, median step"),
    "mpc6_step_cpu_us_p99": ("us", "Mpc6Cueing.step, thread CPU time, 99th percentile"),
    "mpc6_vs_mpc_step_p99": ("x", "Mpc6Cueing.step p99 / MpcCueing.step p99, same run"),
    "replay_steps_per_s": (
        "1/s",
        "motion side over the recorded stream (run_block), nothing recorded",
    ),
    "replay_mcap_steps_per_s": ("1/s", "replay --rerun off: read MCAP, motion side, write MCAP"),
    "filters_vs_scipy": ("x", "washout FilterBank.run / best of scipy lfilter, sosfilt"),
    "filters_ours_s": ("s", "FilterBank.run, both washout banks (14 channels)"),
    "filters_lfilter_s": ("s", "scipy.signal.lfilter per channel"),
    "filters_sosfilt_s": ("s", "scipy.signal.sosfilt per channel (tf2sos)"),
    "filters_max_rel_diff": ("", "largest output difference ours vs scipy / peak"),
    "omct_s": ("s", "washout-sim omct's runs: ten tests x 12 frequencies, two processes"),
    "omct_cpu_s": ("s", "the same, CPU time of all its processes"),
    "omct_serial_s": ("s", "the same in one process"),
    "omct_steps": ("", "loop steps of those runs"),
    "tune_scenario_s_per_s": ("1/s", "tune: simulated s evaluated per wall s, one worker"),
    "tune_trial_s": ("s", "tune: one trial over the benchmark flight, one worker"),
    "tune_pool_speedup": ("x", "tune: a batch on a process pool of 2 / on one worker"),
    "tune_dask_speedup": ("x", "tune: a batch on a local Dask cluster of 2 / on one worker"),
    "tune_rss_growth_mb": ("MB", "tune: RSS growth from trial 20 to the last, one worker"),
    "tune_memory_trials": ("", "tune: trials of that measurement (quick 200, full 1000)"),
    "live_lateness_ms_p50": ("ms", "live at 120 Hz: command out after its deadline, median"),
    "live_lateness_ms_p99": ("ms", "the same, 99th percentile"),
    "live_lateness_ms_max": ("ms", "the same, largest"),
    "live_overruns": ("", "live steps not ready by their deadline (run late, not skipped)"),
    "live_latency_ms_p50": ("ms", "live: packet arrival -> its step's command sent, median"),
    "live_latency_ms_p99": ("ms", "the same, 99th percentile"),
    "live_latency_ms_max": ("ms", "the same, largest"),
    "live_steps": ("", "live steps paced (60 s; quick: 3 s, plus 0.5 s and the park)"),
    "live_busy_lateness_ms_p99": ("ms", "live lateness p99, the other core busy"),
    "live_busy_lateness_ms_max": ("ms", "live lateness max, the other core busy"),
    "live_busy_latency_ms_p99": ("ms", "live latency p99, the other core busy"),
    "live_busy_overruns": ("", "live overruns, the other core busy"),
    "mcap_us_per_step": ("us", "MCAP recording (RunRecorder.write_block, Rerun off) per step"),
    "mcap_close_ms": ("ms", "MCAP close: last chunk, summary, fsync, rename (once per run)"),
    "mcap_run_us_per_step": ("us", "both over the flight's steps (the figure before issue 30)"),
    "mcap_library_us_per_step": ("us", "the same recording through mcap.writer.Writer, per step"),
    "mcap_library_vs_framing": ("x", "mcap.writer.Writer / our framing, per step"),
    "mcap_library_layer_us_per_step": ("us", "file layer alone: Writer.add_message per message"),
    "mcap_own_layer_us_per_step": ("us", "file layer alone: our McapFile.write_chunk per chunk"),
    "mcap_library_extra_vs_fly": ("", "Writer's extra cost / fly time (own framing kept if > 0.1)"),
    "mcap_library_extra_vs_replay": ("", "Writer's extra cost / replay --rerun off time (same)"),
    "rerun_us_per_step": ("us", "Rerun save-mode logging (RerunLogger.log_step) per step"),
    "replay_long_peak_rss_mb": ("MB", "replay of replay_long_s of cues: peak RSS, summary incl."),
    "replay_long_s": ("s", "simulated duration of that replay (2 h; quick: 60 s)"),
}


def status(key: str, value: float) -> str:
    """``PASS``/``MISS`` for a targeted figure, ``""`` otherwise."""
    if key not in TARGETS:
        return ""
    op, target = TARGETS[key]
    ok = value <= target if op == "<=" else value >= target
    return "PASS" if ok and math.isfinite(value) else "MISS"


def fly_budget(figures: dict[str, float]) -> dict[str, float]:
    """Where one ``fly`` step goes, microseconds, from the measured figures.

    The flight process: JSBSim (its set-up included) and the rest of the flight side
    (property reads, watchdog, pilot). The motion process: the motion side in blocks (as
    batch replay) and the MCAP recording. ``serial_sum`` is what one process doing both
    would take; ``fly_total`` is what ``fly`` takes per step (wall; the two processes
    overlap), ``fly_cpu_total`` its CPU time per step, both processes together.
    """
    need = ("fly_steps", "fly_s", "fly_cpu_s", "jsbsim_s", "flight_s", "replay_steps_per_s")
    if not all(k in figures for k in (*need, "mcap_us_per_step")):
        return {}
    n = figures["fly_steps"]
    out = {
        "jsbsim": 1e6 * figures["jsbsim_s"] / n,
        "flight_side": 1e6 * (figures["flight_s"] - figures["jsbsim_s"]) / n,
        "motion_block": 1e6 / figures["replay_steps_per_s"],
        "mcap": figures["mcap_us_per_step"],
    }
    out["serial_sum"] = sum(out.values())
    out["fly_total"] = 1e6 * figures["fly_s"] / n
    out["fly_cpu_total"] = 1e6 * figures["fly_cpu_s"] / n
    return out


def _fmt(v: float) -> str:
    if v == 0 or 1e-2 <= abs(v) < 1e6:
        return f"{v:,.3f}" if abs(v) < 100 else f"{v:,.0f}"
    return f"{v:.3g}"


def format_table(figures: dict[str, float], machine: dict, quick: bool, run: str) -> str:
    """The figures with their targets and PASS/MISS, then what was run and the machine."""
    lines = []
    if quick:
        lines.append("QUICK MODE: tiny sizes, the figures mean nothing")
    lines += [f"run: {run}", ""]
    lines.append(f"{'figure':<34} {'value':>12} {'unit':<4} {'target':>10}  {'':4}  what")
    for key, (unit, what) in KEYS.items():
        if key not in figures:
            continue
        v = figures[key]
        tgt = ""
        if key in TARGETS:
            op, t = TARGETS[key]
            tgt = f"{op} {_fmt(t)}"
        lines.append(f"{key:<34} {_fmt(v):>12} {unit:<4} {tgt:>10}  {status(key, v):4}  {what}")
    budget = fly_budget(figures)
    if budget:
        lines += ["", "one fly step, us (from the figures above):"]
        lines += [f"  {k:<12} {v:9.1f}" for k, v in budget.items()]
    lines += ["", format_machine(machine)]
    return "\n".join(lines)


def to_json(figures: dict[str, float], machine: dict, quick: bool, run: str) -> str:
    """One JSON object: every figure at the top level, plus ``status``, ``targets``,
    ``run`` (what was measured), ``machine`` and ``quick``."""
    doc: dict = {k: float(v) for k, v in figures.items()}
    doc["fly_budget_us_per_step"] = fly_budget(figures)
    doc["run"] = run
    doc["status"] = {k: status(k, figures[k]) for k in TARGETS if k in figures}
    doc["targets"] = {k: f"{op} {t:g}" for k, (op, t) in TARGETS.items()}
    doc["machine"] = machine
    doc["quick"] = quick
    return json.dumps(doc, indent=2, allow_nan=True)
