"""cProfile of the fly loop and of the motion step: where the time goes.

cProfile charges its own overhead per Python call, so call-heavy code looks slower than it
is (the fly takes about twice as long under the profiler); the shares are still the right
guide to what to optimise. JSBSim is a Cython extension whose calls cProfile does not
see: ``fdm.run()`` and every ``fdm[...]`` property access are counted in the own time of
their callers (``Flight.step`` and ``Flight._sense``).
"""

from __future__ import annotations

import cProfile
import os
import pstats
import tempfile
from collections import defaultdict
from pathlib import Path

from benchmarks.fixtures import Cues, new_loop
from washout_sim.record.contract import F_A, W_A
from washout_sim.run.runs import fly_scenario

__all__ = ["profile_fly", "profile_motion", "format_profile"]


def profile_fly(scenario: str | Path) -> pstats.Stats:
    """Profile one ``fly`` (Rerun off), in one process: a forked motion process would take
    its share of the work out of the profile."""
    old = os.environ.get("WASHOUT_SIM_FORK")
    os.environ["WASHOUT_SIM_FORK"] = "0"
    try:
        with tempfile.TemporaryDirectory(prefix="bench-profile-") as wd:
            pr = cProfile.Profile()
            pr.enable()
            fly_scenario(scenario, rerun="off", progress=False, output=Path(wd) / "p.mcap")
            pr.disable()
    finally:
        if old is None:
            del os.environ["WASHOUT_SIM_FORK"]
        else:
            os.environ["WASHOUT_SIM_FORK"] = old
    return pstats.Stats(pr)


def profile_motion(cues: Cues) -> pstats.Stats:
    """Profile ``MotionLoop.step`` over the whole cue stream."""
    loop = new_loop(cues.dt)
    step, rows = loop.step, cues.rows
    pr = cProfile.Profile()
    pr.enable()
    for k in range(cues.n):
        step(rows[k, F_A], rows[k, W_A])
    pr.disable()
    return pstats.Stats(pr)


def _where(filename: str) -> str:
    """A short name for a function's file: ``washout_sim/...``, a library, or builtins."""
    if filename == "~":
        return "(C builtins)"
    p = Path(filename)
    parts = p.parts
    for root in ("washout_sim", "benchmarks"):
        if root in parts:
            return "/".join(parts[parts.index(root) :])
    if "site-packages" in parts:
        return parts[parts.index("site-packages") + 1] + " (library)"
    return p.name


def format_profile(stats: pstats.Stats, title: str, top: int = 15) -> str:
    """Top functions by own time and own time by file, as percentages of the total."""
    entries = stats.stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    total = sum(v[2] for v in entries.values()) or 1.0
    rows = sorted(entries.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    lines = [f"{title}: {total:.2f} s under the profiler", ""]
    lines.append(f"  {'own %':>6} {'cum %':>6} {'calls':>8}  function")
    for (file, line, name), (_, nc, tt, ct, _) in rows:
        where = _where(file)
        label = name if where == "(C builtins)" else f"{where}:{line}({name})"
        lines.append(f"  {100 * tt / total:6.1f} {100 * ct / total:6.1f} {nc:8d}  {label}")
    by_file: dict[str, float] = defaultdict(float)
    for (file, _, _), v in entries.items():
        by_file[_where(file)] += v[2]
    lines += ["", f"  {'own %':>6}  file"]
    for where, tt in sorted(by_file.items(), key=lambda kv: kv[1], reverse=True)[:top]:
        lines.append(f"  {100 * tt / total:6.1f}  {where}")
    return "\n".join(lines)
