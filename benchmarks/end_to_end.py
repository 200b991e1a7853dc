"""End to end: ``fly`` (Rerun off) against JSBSim stepping alone.

The baseline builds :class:`~washout_sim.flight.runner.Flight` -- the same JSBSim model,
rate, initial conditions, turbulence seed and trim as ``fly`` -- and then calls
``fdm.run()`` ``n_steps`` times with nothing else: no property reads, no pilot, no motion
side, no recording. Both timings include the set-up (model load, initial conditions,
trim); ``fly`` also loads the scenario, washout and platform and opens and closes the MCAP.
A third timing, the flight side alone (``Flight.step`` to the end: JSBSim plus the property
reads, watchdog and scripted pilot), splits the difference into flight side and the rest.
Each is timed as wall time and as CPU time; the CPU ratio is the one to trust on a machine
shared with other work. ``fly`` runs the motion side and the recording in a forked process
on a machine with two cores (``washout_sim.run.motion_worker``): its wall time is what a user
waits, its CPU time counts both processes (this one and the waited-for child).
"""

from __future__ import annotations

import resource
import tempfile
import time
from pathlib import Path

from benchmarks.timing import Sizes, interleaved
from washout_sim.flight.runner import Flight
from washout_sim.flight.scenario import load_scenario
from washout_sim.run.runs import fly_scenario

__all__ = ["bench_fly"]


def _cpu_s() -> float:
    """CPU time of this process and of its waited-for children, s."""
    me, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _jsbsim_alone(scenario: str | Path) -> tuple[float, float]:
    sc = load_scenario(scenario)
    with tempfile.TemporaryDirectory(prefix="bench-jsbsim-") as wd:
        t0, c0 = time.perf_counter(), _cpu_s()
        flight = Flight(sc, Path(wd))
        run = flight.fdm.run
        for _ in range(sc.n_steps):
            run()
        return time.perf_counter() - t0, _cpu_s() - c0


def _flight_side(scenario: str | Path) -> tuple[float, float]:
    sc = load_scenario(scenario)
    with tempfile.TemporaryDirectory(prefix="bench-flight-") as wd:
        t0, c0 = time.perf_counter(), _cpu_s()
        flight = Flight(sc, Path(wd))
        step = flight.step
        while step() is not None:
            pass
        dt, dc = time.perf_counter() - t0, _cpu_s() - c0
        assert flight.end is not None and flight.end.completed, flight.end
        return dt, dc


def bench_fly(scenario: str | Path, workdir: Path, sizes: Sizes) -> tuple[dict[str, float], Path]:
    """Time ``fly`` and its JSBSim baseline.

    Returns
    -------
    figures : dict
        ``fly_s``, ``jsbsim_s``, ``flight_s`` (medians of wall time, s), the same as
        CPU time (``*_cpu_s``, forked child included: what the run costs in all),
        ``fly_vs_jsbsim``, ``fly_vs_jsbsim_cpu`` and ``fly_steps``.
    mcap : pathlib.Path
        The recording of the last ``fly`` (its cues feed the other benchmarks).
    """
    runs: list[Path] = []
    steps = [0]

    def fly_once() -> tuple[float, float]:
        out = workdir / f"fly-{len(runs)}.mcap"
        if runs:
            runs[-1].unlink()  # keep the disk use to one recording
        t0, c0 = time.perf_counter(), _cpu_s()
        res = fly_scenario(scenario, rerun="off", progress=False, output=out)
        dt, dc = time.perf_counter() - t0, _cpu_s() - c0
        if res.end_kind != "completed":
            raise RuntimeError(f"benchmark flight did not complete: {res.end_message}")
        runs.append(out)
        steps[0] = res.steps
        return dt, dc

    med = interleaved(
        {
            "fly": fly_once,
            "jsbsim": lambda: _jsbsim_alone(scenario),
            "flight": lambda: _flight_side(scenario),
        },
        repeats=sizes.repeats,
        warmup=sizes.warmup,
    )
    figures: dict[str, float] = {}
    for name, (wall, cpu) in med.items():
        figures[f"{name}_s"] = wall
        figures[f"{name}_cpu_s"] = cpu
    figures["fly_vs_jsbsim"] = figures["fly_s"] / figures["jsbsim_s"]
    figures["fly_vs_jsbsim_cpu"] = figures["fly_cpu_s"] / figures["jsbsim_cpu_s"]
    figures["fly_steps"] = float(steps[0])
    return figures, runs[-1]
