"""``washout-sim listen``: what a rig would receive, printed and recorded (bench testing)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from washout_sim.realtime.packets import PacketError, decode_binary
from washout_sim.realtime.udp import Receiver

__all__ = ["listen", "BINARY_COLUMNS"]

#: Columns of the CSV file ``listen -o`` writes for binary packets.
BINARY_COLUMNS = "arrival_s,seq,t,flags,l1,l2,l3,l4,l5,l6,x,y,z,roll,pitch,yaw"


def _row(arrival_s: float, data: bytes, fmt: str) -> tuple[str, str]:
    """(line printed, CSV row) of one packet; PacketError if a binary one is malformed."""
    if fmt == "text":
        text = data.decode("ascii", "backslashreplace").rstrip("\r\n")
        quoted = '"' + text.replace('"', '""') + '"'
        return text, f"{arrival_s:.6f},{quoted}"
    c = decode_binary(data)
    vals = [*c.lengths_m, *c.pose]
    line = (
        f"seq {c.seq} t {c.t_s:.4f} flags {c.flags} "
        f"L [{', '.join(f'{v:.4f}' for v in c.lengths_m)}]"
    )
    return line, ",".join([f"{arrival_s:.6f}", str(c.seq), repr(c.t_s), str(c.flags),
                           *(repr(v) for v in vals)])  # fmt: skip


def listen(
    url: str,
    *,
    fmt: str = "binary",
    output: Path | None = None,
    count: int | None = None,
    idle_timeout_s: float | None = None,
    quiet: bool = False,
) -> int:
    """Receive command packets until ``count`` arrived, nothing more arrived for
    ``idle_timeout_s`` after the first one, or Ctrl-C; print each on stdout and append
    it to ``output`` (CSV, header first).

    Malformed binary packets are counted and reported on stderr. The CSV file is written
    under a temporary name and renamed when listening ends, so nothing is overwritten by
    a listen that failed to start. Returns the number of packets received.
    """
    from washout_sim.output_path import check_output_file

    if output is not None:
        output = check_output_file(output, suffix=".csv")
    rx = Receiver(url, key="address")
    print(f"listening on udp://{url.split('://', 1)[-1].rsplit(':', 1)[0]}:{rx.port}",
          file=sys.stderr, flush=True)  # fmt: skip
    n = bad = 0
    tmp = None
    f = None
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        tmp = output.with_name(f".{output.name}.partial")
        f = open(tmp, "w", encoding="ascii")
        f.write((BINARY_COLUMNS if fmt == "binary" else "arrival_s,text") + "\n")
    t0 = time.monotonic_ns()
    last = None  # the idle time counts from the first packet
    try:
        while count is None or n < count:
            wait = 0.2 if idle_timeout_s is None else min(0.2, idle_timeout_s)
            if not rx.wait(wait):
                idle = last is not None and time.monotonic() - last >= (idle_timeout_s or 0.0)
                if idle_timeout_s is not None and idle:
                    break
                continue
            for data, t_ns in rx.drain():
                last = time.monotonic()
                try:
                    line, row = _row((t_ns - t0) / 1e9, data, fmt)
                except PacketError as exc:
                    bad += 1
                    print(f"malformed packet ({exc}): dropped", file=sys.stderr)
                    continue
                n += 1
                if not quiet:
                    print(line, flush=True)
                if f is not None:
                    f.write(row + "\n")
                if count is not None and n >= count:
                    break
    except KeyboardInterrupt:
        pass
    finally:
        rx.close()
        if f is not None:
            f.close()
            os.replace(tmp, output)
    if bad:
        print(f"{bad} malformed packets dropped", file=sys.stderr)
    return n
