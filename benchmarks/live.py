"""``washout-sim live`` at 120 Hz on CSV cues from a sender process over 127.0.0.1.

Pacing lateness (how long after its deadline each step's command went out: p50, p99,
max) and end-to-end latency (a packet's arrival, as read, to the command of the step that
took it leaving), over 60 s of ``live`` (quick: 3 s), Rerun off, MCAP on, ``--send``
binary to a socket nobody reads; then the same with a process spinning on the other core.
Targets (issue 19): p99 <= 1 ms for both.

Run as ``python -m benchmarks.live send PORT SECONDS`` it is the sender: CSV lines at
120 Hz on absolute deadlines, a gentle surge and pitch cue.
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["bench_live"]

RATE_HZ = 120.0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _send(port: int, seconds: float) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    print("ready", flush=True)  # started up: its start-up no longer competes with live
    time.sleep(0.3)
    t0 = time.monotonic()
    for k in range(round(seconds * RATE_HZ)):
        while (left := t0 + k / RATE_HZ - time.monotonic()) > 0:
            time.sleep(left)
        t = k / RATE_HZ
        fx = 1.0 * math.sin(0.5 * t)
        sock.sendto(f"{t!r},{fx!r},0.0,-9.80665,0.0,{0.02 * math.sin(0.3 * t)!r},0.0".encode(),
                    ("127.0.0.1", port))  # fmt: skip
    sock.close()


def _one(seconds: float, busy: bool) -> dict[str, float]:
    from washout_sim.realtime.live import live_session

    port, sink = _free_port(), _free_port()
    procs = []
    try:
        if busy:
            procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        sender = subprocess.Popen(
            [sys.executable, "-m", "benchmarks.live", "send", str(port), str(seconds)],
            stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        procs.append(sender)
        assert sender.stdout.readline().strip() == "ready"
        with tempfile.TemporaryDirectory(prefix="washout-bench-live-") as d:
            _, live = live_session(
                f"udp://127.0.0.1:{port}",
                input_format="csv",
                output=Path(d) / "live.mcap",
                rerun="off",
                rate_hz=RATE_HZ,
                duration_s=seconds + 0.5,
                send={"url": f"udp://127.0.0.1:{sink}", "fmt": "binary", "template": None,
                      "scale_range": None},
            )  # fmt: skip
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()
    s = live.pacer.stats()
    d = live.delays()
    p50, p99 = np.percentile(d, [50, 99]) if d.size else (math.nan, math.nan)
    return {
        "lateness_ms_p50": 1e3 * s.p50_s,
        "lateness_ms_p99": 1e3 * s.p99_s,
        "lateness_ms_max": 1e3 * s.max_s,
        "overruns": float(s.overruns),
        "latency_ms_p50": 1e3 * float(p50),
        "latency_ms_p99": 1e3 * float(p99),
        "latency_ms_max": 1e3 * float(d.max()) if d.size else math.nan,
        "steps": float(s.steps),
    }


def bench_live(*, quick: bool = False) -> dict[str, float]:
    """Live pacing and latency figures, idle machine then the other core busy."""
    seconds = 3.0 if quick else 60.0
    out = {f"live_{k}": v for k, v in _one(seconds, busy=False).items()}
    busy = _one(seconds, busy=True)
    for k in ("lateness_ms_p99", "lateness_ms_max", "latency_ms_p99", "overruns"):
        out[f"live_busy_{k}"] = busy[k]
    return out


if __name__ == "__main__" and sys.argv[1:2] == ["send"]:
    _send(int(sys.argv[2]), float(sys.argv[3]))
