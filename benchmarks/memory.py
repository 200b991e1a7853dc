"""Peak memory of a long replay: the whole ``replay`` command, summary metrics included.

A two-row CSV of level flight spanning the duration is a legal input (``replay`` resamples
it to the loop rate), so a 2 h replay needs no large input file. The figure is the max RSS
of the command, taken with ``getrusage(RUSAGE_CHILDREN)`` in a fresh process that runs
only it (so no earlier benchmark's child counts).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

__all__ = ["bench_replay_memory", "two_row_csv"]

_G = 9.80665

_MEASURE = """
import json, resource, subprocess, sys
res = subprocess.run(sys.argv[1:], stdin=subprocess.DEVNULL, capture_output=True)
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"rc": res.returncode, "maxrss_kb": ru.ru_maxrss,
                  "stderr": res.stderr.decode(errors="replace")[-400:]}))
"""


def two_row_csv(path: Path, duration_s: float) -> Path:
    """Write level-flight cues at t = 0 and t = ``duration_s`` (the replay CSV format)."""
    row = f"0,0,{-_G},0,0,0,0,0,0"
    path.write_text(f"t,f_x,f_y,f_z,p,q,r,roll,pitch,yaw\n0,{row}\n{duration_s:g},{row}\n")
    return path


def bench_replay_memory(wd: Path, duration_s: float) -> dict[str, float]:
    """Peak RSS (MB) of ``washout-sim replay`` over ``duration_s`` of cues, Rerun off."""
    csv = two_row_csv(wd / f"level-{duration_s:g}s.csv", duration_s)
    out = wd / f"replay-{duration_s:g}s.mcap"
    cmd = [sys.executable, "-m", "washout_sim", "replay", str(csv), "-o", str(out)]
    cmd += ["--rerun", "off", "-q"]
    res = subprocess.run(
        [sys.executable, "-c", _MEASURE, *cmd], capture_output=True, text=True, check=True
    )
    doc = json.loads(res.stdout.strip().splitlines()[-1])
    if doc["rc"] != 0:
        raise RuntimeError(f"replay failed ({doc['rc']}): {doc['stderr']}")
    return {
        "replay_long_peak_rss_mb": doc["maxrss_kb"] / 1024.0,  # Linux: ru_maxrss in KiB
        "replay_long_s": float(duration_s),
    }
