"""``python -m benchmarks [--json] [--quick] [--profile] [--repeats N]`` from the repo root.

Measures, in one run, with warm-up and repeats (medians reported): ``fly`` against JSBSim
alone, in-process and as whole processes (start-up included), the online motion step,
the MPC cueing step, batch replay, the washout filters against scipy, ``tune``'s trials
(one worker and two), the logging cost of MCAP (and of the ``mcap`` package's Writer) and
Rerun, and the peak memory of a 2 h replay. Progress goes to stderr; stdout gets the
table, or with ``--json`` one JSON object. Speed misses are reported, never an error exit.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.end_to_end import bench_fly
from benchmarks.filters import bench_filters
from benchmarks.fixtures import SCENARIO, read_cues, scenario_path
from benchmarks.live import bench_live
from benchmarks.machine import machine_info
from benchmarks.memory import bench_replay_memory
from benchmarks.motion import (
    bench_call_dispatch,
    bench_motion_step,
    bench_replay,
    bench_replay_mcap,
)
from benchmarks.mpc import bench_fly_mpc, bench_mpc
from benchmarks.omct import bench_omct
from benchmarks.process import bench_process_pairs, bench_processes
from benchmarks.profiling import format_profile, profile_fly, profile_motion
from benchmarks.recording import bench_mcap, bench_mcap_library, bench_rerun, library_cost_share
from benchmarks.report import format_table, to_json
from benchmarks.timing import FULL, QUICK, note
from benchmarks.tune import bench_tune

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n")[0])
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quick", action="store_true", help="tiny sizes (smoke test, < 20 s)")
    p.add_argument("--profile", action="store_true", help="also print cProfile summaries")
    p.add_argument("--repeats", type=int, default=None, help="timed repeats (default 3)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run every benchmark; returns 0 (speed misses are reported, not failures)."""
    args = _parser().parse_args(argv)
    sizes = QUICK if args.quick else FULL
    if args.repeats is not None:
        sizes = dataclasses.replace(sizes, repeats=max(1, args.repeats))
    machine = machine_info()
    t_start = time.perf_counter()
    figures: dict[str, float] = {}
    profiles: list[str] = []
    with tempfile.TemporaryDirectory(prefix="washout-bench-") as d:
        wd = Path(d)
        scenario = scenario_path(wd, sizes.duration_s)
        note(f"fly vs JSBSim alone ({scenario}, {sizes.warmup} warm-up + {sizes.repeats})")
        fly_figs, mcap = bench_fly(scenario, wd, sizes)
        figures.update(fly_figs)
        n_proc = sizes.process_repeats
        note(f"whole processes: fly, JSBSim script, --help, scenarios ({n_proc} runs each)")
        figures.update(bench_processes(scenario, wd, sizes))
        note(f"whole processes: fly and the JSBSim script in {sizes.process_pairs} pairs")
        figures.update(bench_process_pairs(scenario, wd, sizes.process_pairs))
        cues = read_cues(mcap)
        note(f"motion step, per step ({cues.n} steps)")
        figures.update(bench_motion_step(cues, sizes))
        figures.update(bench_call_dispatch(cues, sizes))
        note(f"MPC cueing step, per step ({cues.n} steps), alone and with the platform stage")
        figures.update(bench_mpc(cues, sizes))
        note("fly with the MPC against fly with the classical washout")
        figures.update(bench_fly_mpc(scenario, wd, sizes))
        note("replay, motion side only")
        figures.update(bench_replay(cues, sizes))
        note("replay with MCAP (the replay command, Rerun off)")
        figures.update(bench_replay_mcap(cues, sizes))
        note(f"washout filters vs scipy ({sizes.filter_samples} samples x 14 channels)")
        figures.update(bench_filters(cues.dt, sizes))
        note("omct: ten tests x 12 frequencies, two processes and one")
        figures.update(bench_omct(sizes, quick=args.quick))
        note("tune: trials on one worker, a process pool of 2 and a local Dask cluster of 2")
        figures.update(bench_tune(cues, sizes, quick=args.quick))
        note("live at 120 Hz on UDP cues: pacing and latency, then the other core busy")
        figures.update(bench_live(quick=args.quick))
        note("MCAP logging per step")
        figures.update(bench_mcap(cues, sizes))
        note("the same messages through mcap.writer.Writer, per step")
        figures.update(bench_mcap_library(cues, sizes, figures["mcap_us_per_step"]))
        figures.update(library_cost_share(figures))
        note("Rerun logging per step (save mode)")
        figures.update(bench_rerun(cues, sizes))
        long_s = 60.0 if args.quick else 7200.0
        note(f"peak memory of a {long_s:g} s replay (the whole command, summary included)")
        figures.update(bench_replay_memory(wd, long_s))
        if args.profile:
            note("profiling fly and the motion step")
            profiles.append(format_profile(profile_fly(scenario), "fly (Rerun off), cProfile"))
            profiles.append(format_profile(profile_motion(cues), "MotionLoop.step, cProfile"))
    try:
        machine["load_avg_after"] = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        pass
    machine["bench_wall_s"] = round(time.perf_counter() - t_start, 1)
    note(f"done in {machine['bench_wall_s']} s")
    run = (
        f"{SCENARIO} (737, {1.0 / cues.dt:g} Hz, {cues.n} steps); filters "
        f"{sizes.filter_samples} samples x 14 channels; {sizes.repeats} repeats after "
        f"{sizes.warmup} warm-up, medians"
    )
    if args.json:
        for text in profiles:
            print(text + "\n", file=sys.stderr)
        print(to_json(figures, machine, args.quick, run))
    else:
        for text in profiles:
            print(text + "\n")
        print(format_table(figures, machine, args.quick, run))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
