"""Whole processes, as a user runs them: start-up, imports and set-up included.

``fly_process_vs_jsbsim_process`` times ``python -m washout_sim fly SCENARIO --rerun off -q``
against a plain Python script that flies the same aircraft, initial conditions, rate and
duration in JSBSim and nothing else (no pilot, no motion side, no recording): what the
toolchain costs over JSBSim as the user waits for it. ``replay`` of that flight's
recording (``--rerun off -q``: the recording read, the motion side in one process, its
recording and summary), ``--help`` and ``scenarios`` are timed the same way, beside
``python -c pass`` (the interpreter's own start-up on this machine, for scale). Each
command is a subprocess timed with ``time.perf_counter``; the commands take turns (see
:func:`benchmarks.timing.interleaved`) and the medians are reported. CPU time (user +
system of the finished child) is reported too: on a machine shared with other work it is
the steadier figure.
"""

from __future__ import annotations

import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.timing import Sizes, interleaved
from washout_sim.flight.scenario import TURBULENCE_SEVERITY, load_scenario
from washout_sim.maths.frames import FT, KT

__all__ = ["bench_processes", "bench_process_pairs", "jsbsim_script_args"]

# Only jsbsim: what someone flying the scenario's aircraft by hand would write.
_JSBSIM_SCRIPT = """
import json, sys, tempfile
import jsbsim
p = json.loads(sys.argv[1])
with tempfile.TemporaryDirectory() as wd:
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.set_output_path(wd)
    if not fdm.load_model(p["aircraft"]):
        sys.exit("cannot load " + p["aircraft"])
    fdm.disable_output()
    fdm.set_dt(p["dt"])
    for name, value in p["ic"]:
        fdm[name] = value
    if not fdm.run_ic():
        sys.exit("initial conditions rejected")
    for name, value in p["after_ic"]:
        fdm[name] = value
    fdm.do_trim(p["trim_mode"])
    for _ in range(p["n_steps"]):
        fdm.run()
"""


def jsbsim_script_args(scenario: str | Path) -> dict:
    """The scenario's aircraft, initial conditions, step and length for the plain script."""
    sc = load_scenario(scenario)
    ic = sc.initial
    props = [
        ("ic/lat-geod-deg", ic.latitude_deg),
        ("ic/long-gc-deg", ic.longitude_deg),
        ("ic/terrain-elevation-ft", ic.terrain_elevation_ft),
        ("ic/h-agl-ft", 0.0) if ic.on_ground else ("ic/h-sl-ft", ic.altitude_ft),
        ("ic/vc-kts", ic.airspeed_kt),
        ("ic/gamma-deg", 0.0 if ic.on_ground else ic.flight_path_deg),
        ("ic/psi-true-deg", ic.heading_deg),
    ]
    after = [("propulsion/set-running", -1)]
    if sc.turbulence is not None:
        t = sc.turbulence
        milspec = "atmosphere/turbulence/milspec"
        props.append(("atmosphere/randomseed", t.seed))
        after += [
            ("atmosphere/turb-type", 3),  # MIL-F-8785C, as washout_sim.flight.runner sets it
            (f"{milspec}/windspeed_at_20ft_AGL-fps", t.wind_at_20ft_kt * KT / FT),
            (f"{milspec}/severity", TURBULENCE_SEVERITY[t.severity]),
        ]
    return {
        "aircraft": sc.aircraft,
        "dt": sc.dt,
        "n_steps": sc.n_steps,
        "ic": props,
        "after_ic": after,
        "trim_mode": 2 if ic.on_ground else 1,
    }


def _timed(cmd: list[str], cwd: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one run of ``cmd`` as a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run(
        cmd, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {res.returncode}: {res.stderr[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def bench_processes(scenario: str | Path, workdir: Path, sizes: Sizes) -> dict[str, float]:
    """Time the whole commands (see the module docstring).

    Returns
    -------
    dict
        ``fly_process_s``, ``jsbsim_process_s``, ``replay_process_s``, ``help_process_s``,
        ``scenarios_process_s``, ``python_process_s`` (medians of wall time, s), the same
        as ``*_cpu_s``, and ``fly_process_vs_jsbsim_process`` (and ``..._cpu``).
    """
    py = sys.executable
    out = workdir / "fly-process.mcap"
    flown = workdir / "fly-process-input.mcap"  # replay's input, written once untimed
    cli = [py, "-m", "washout_sim"]
    fly = [*cli, "fly", str(scenario), "--rerun", "off", "-q", "-o", str(out)]
    jsb = [py, "-c", _JSBSIM_SCRIPT, json.dumps(jsbsim_script_args(scenario))]
    _timed([*fly[:-1], str(flown)], workdir)
    replay = [*cli, "replay", str(flown), "--rerun", "off", "-q", "-o", str(workdir / "r.mcap")]
    cmds = {
        "fly_process": fly,
        "jsbsim_process": jsb,
        "replay_process": replay,
        "help_process": [*cli, "--help"],
        "scenarios_process": [*cli, "scenarios"],
        "python_process": [py, "-c", "pass"],
    }
    med = interleaved(
        {name: (lambda c=c: _timed(c, workdir)) for name, c in cmds.items()},
        repeats=sizes.process_repeats,
        warmup=sizes.warmup,
    )
    figures: dict[str, float] = {}
    for name, (wall, cpu) in med.items():
        figures[f"{name}_s"] = wall
        figures[f"{name}_cpu_s"] = cpu
    figures["fly_process_vs_jsbsim_process"] = (
        figures["fly_process_s"] / figures["jsbsim_process_s"]
    )
    figures["fly_process_vs_jsbsim_process_cpu"] = (
        figures["fly_process_cpu_s"] / figures["jsbsim_process_cpu_s"]
    )
    return figures


def bench_process_pairs(scenario: str | Path, workdir: Path, pairs: int) -> dict[str, float]:
    """``fly`` and the JSBSim script as whole processes in ``pairs`` back-to-back pairs.

    Each pair runs both commands one after the other (which goes first alternates, so
    neither always runs on a cache the other warmed) and gives one ratio; the median of
    the ratios is the steadiest figure on a shared machine: a burst of load hits both
    halves of a pair, and a pair it spoils is one of many. One untimed pair first.

    Returns
    -------
    dict
        ``fly_process_vs_jsbsim_process_paired`` (median of the pairs' wall-time ratios),
        ``..._paired_cpu`` (the same in CPU time), ``fly_process_paired_s`` and
        ``jsbsim_process_paired_s`` (medians of the halves) and ``process_pairs``.
    """
    py = sys.executable
    out = workdir / "fly-pairs.mcap"
    fly = [py, "-m", "washout_sim", "fly", str(scenario), "--rerun", "off", "-q", "-o", str(out)]
    jsb = [py, "-c", _JSBSIM_SCRIPT, json.dumps(jsbsim_script_args(scenario))]
    _timed(fly, workdir), _timed(jsb, workdir)
    rows = []
    for i in range(max(1, pairs)):
        if i % 2 == 0:
            f, j = _timed(fly, workdir), _timed(jsb, workdir)
        else:
            j, f = _timed(jsb, workdir), _timed(fly, workdir)
        rows.append((f[0] / j[0], f[1] / j[1], f[0], j[0]))
    ratio, ratio_cpu, fly_s, jsb_s = (statistics.median(c) for c in zip(*rows, strict=True))
    return {
        "fly_process_vs_jsbsim_process_paired": ratio,
        "fly_process_vs_jsbsim_process_paired_cpu": ratio_cpu,
        "fly_process_paired_s": fly_s,
        "jsbsim_process_paired_s": jsb_s,
        "process_pairs": float(len(rows)),
    }
