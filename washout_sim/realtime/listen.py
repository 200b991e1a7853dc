"""``washout-sim listen``: what a rig would receive, printed and recorded (bench testing).

Listening ends on ``--count``, ``--idle-timeout``, Ctrl-C, SIGTERM or SIGHUP (the terminal
closed), or when nobody reads stdout any more (``listen | head``); each is an ordinary end.
With ``-o FILE`` the rows go to ``.FILE.partial`` beside it, flushed after every batch of
packets, and the partial file is renamed onto ``FILE`` at the end, whichever way it came:
what was received is kept under the final name. A listen that received nothing writes
nothing (an existing ``FILE`` is left as it was, not replaced by a header alone). A write
that fails (a full disk) ends listening with :class:`~washout_sim.infra.run_failed.RunFailed`:
``FILE`` is left as it was, the partial file is kept and named.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.process_signals import leave_hung_up_terminal, stop_reason, stop_signals
from washout_sim.infra.run_failed import RunFailed, write_failure
from washout_sim.realtime.packets import PacketError, decode_binary
from washout_sim.realtime.udp import Receiver

__all__ = ["listen", "ListenResult", "BINARY_COLUMNS"]

#: Columns of the CSV file ``listen -o`` writes for binary packets.
BINARY_COLUMNS = "arrival_s,seq,t,flags,l1,l2,l3,l4,l5,l6,x,y,z,roll,pitch,yaw"
#: Columns for text packets.
TEXT_COLUMNS = "arrival_s,text"
#: Longest wait for a packet before looking at the stop flag and the idle time, s.
_POLL_S = 0.2


@dataclass(frozen=True)
class ListenResult:
    """What a listen did.

    Attributes
    ----------
    received : int
        Packets received and decoded (printed, recorded).
    malformed : int
        Packets dropped as malformed (every format but text).
    first_malformed : str or None
        Why the first of them was dropped.
    stop : str
        Why listening ended.
    output : pathlib.Path or None
        The CSV file written, or None: no ``-o``, or nothing received (nothing written).
    """

    received: int
    malformed: int
    first_malformed: str | None
    stop: str
    output: Path | None


def _row(arrival_s: float, data: bytes, fmt) -> tuple[str, str]:
    """(line printed, CSV row) of one packet; PacketError if a binary one is malformed."""
    if not isinstance(fmt, str):  # a rig format's decoder (.rig.decoders)
        return fmt.row(arrival_s, data)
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


class _CsvFile:
    """The rows of ``listen -o``: in the partial file, renamed onto ``path`` by :meth:`finish`."""

    def __init__(self, path: Path, header: str) -> None:
        from washout_sim.infra.output_path import partial_path_for

        self.path, self.tmp = path, partial_path_for(path)
        self.rows = 0
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.f = open(self.tmp, "w", encoding="ascii", newline="")  # noqa: SIM115
        except OSError as exc:
            raise ConfigError(f"cannot write: {exc.strerror or exc}", file=str(path)) from None
        self._guard(self.f.write, header + "\n")

    def write(self, row: str) -> None:
        self._guard(self.f.write, row + "\n")
        self.rows += 1

    def flush(self) -> None:
        self._guard(self.f.flush)

    def _guard(self, op, *args) -> None:
        try:
            op(*args)
        except OSError as exc:
            try:
                self.f.close()  # flushes what it can, closes the descriptor anyway
            except OSError:
                pass
            raise RunFailed(
                f"{write_failure(exc)} after {self.rows} packets: not written; what was "
                f"recorded is kept in {self.tmp} (its last line may be cut)",
                file=self.path,
            ) from None

    def finish(self) -> bool:
        """Close; rename onto the final name if a packet was recorded (True), else drop."""
        self.flush()
        self._guard(self.f.close)
        if self.rows == 0:
            self.tmp.unlink(missing_ok=True)
            return False
        self._guard(os.replace, self.tmp, self.path)
        return True


class _StopOnSignals:
    """SIGINT, SIGTERM and SIGHUP end listening (:attr:`reason`), as ``--count`` does.

    A flag, not an exception: a row is never cut in half, the file is finished in order.
    The loop looks at it at least every :data:`_POLL_S`.
    """

    def __init__(self) -> None:
        self.reason: str | None = None
        self._old: dict = {}

    def __enter__(self) -> _StopOnSignals:
        if threading.current_thread() is threading.main_thread():
            for s in stop_signals():  # a SIGHUP ignored (nohup) stays ignored
                self._old[s] = signal.signal(s, self._on)
        return self

    def _on(self, signum, frame) -> None:
        if signum == getattr(signal, "SIGHUP", None):
            leave_hung_up_terminal()  # each packet is printed: that must not fail now
        if self.reason is None:
            self.reason = stop_reason(signum)

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def _print(line: str) -> bool:
    """Print ``line`` on stdout; False if nobody reads it any more (its stream is then
    pointed at ``/dev/null``, so the exit's own flush does not fail again)."""
    try:
        print(line, flush=True)
    except OSError:  # a closed pipe (`listen | head`), a hung-up terminal
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, sys.stdout.fileno())
            os.close(null)
        except (OSError, ValueError, AttributeError):
            pass
        return False
    return True


def _check_options(count: int | None, idle_timeout_s: float | None) -> None:
    if count is not None and not count >= 1:
        raise ConfigError(f"must be a positive number of packets, got {count}", key="--count")
    if idle_timeout_s is not None and not (math.isfinite(idle_timeout_s) and idle_timeout_s > 0):
        raise ConfigError(f"must be a positive, finite number of seconds, got {idle_timeout_s:g}",
                          key="--idle-timeout")  # fmt: skip


def listen(
    url: str,
    *,
    fmt: str = "binary",
    output: Path | None = None,
    count: int | None = None,
    idle_timeout_s: float | None = None,
    quiet: bool = False,
) -> ListenResult:
    """Receive command packets, print each on stdout and record it in ``output`` (CSV).

    Until ``count`` packets arrived, nothing more arrived for ``idle_timeout_s`` after the
    first one, Ctrl-C, SIGTERM, SIGHUP, or stdout closed (module docstring: what becomes
    of ``output`` in each case). Malformed binary packets are dropped and counted: the
    first one is reported on stderr at once, the count when listening ends.

    Raises
    ------
    ConfigError
        Bad options, an output that cannot be written, an address that cannot be bound.
    RunFailed
        Writing ``output`` failed (a full disk): it is left as it was, the partial file
        is kept.
    """
    from washout_sim.infra.output_path import check_output_file

    _check_options(count, idle_timeout_s)
    if fmt not in ("binary", "text"):
        from washout_sim.realtime.rig.decoders import listen_decoder

        fmt = listen_decoder(fmt)
    if output is not None:
        output = check_output_file(output, suffix=".csv")
    with _StopOnSignals() as stop:
        rx = Receiver(url, key="address")
        lis = _Loop(rx, fmt, count, idle_timeout_s, quiet, stop)
        try:
            print(f"listening on udp://{url.split('://', 1)[-1].rsplit(':', 1)[0]}:{rx.port}",
                  file=sys.stderr, flush=True)  # fmt: skip
            written = False
            if output is not None:
                cols = fmt.columns if not isinstance(fmt, str) else (
                    BINARY_COLUMNS if fmt == "binary" else TEXT_COLUMNS)  # fmt: skip
                lis.rows = _CsvFile(output, cols)
            try:
                why = lis.run()
            finally:
                # whatever ended it (a write that failed has closed the file: kept as it is)
                if lis.rows is not None and not lis.rows.f.closed:
                    written = lis.rows.finish()
        finally:
            rx.close()
            if lis.malformed:
                what = "packet" if lis.malformed == 1 else "packets"
                print(f"{lis.malformed} malformed {what} dropped (the first: "
                      f"{lis.first_malformed})", file=sys.stderr)  # fmt: skip
    return ListenResult(lis.received, lis.malformed, lis.first_malformed, why,
                        output if written else None)  # fmt: skip


class _Loop:
    """The listening loop and its counts."""

    def __init__(self, rx, fmt, count, idle_timeout_s, quiet, stop: _StopOnSignals) -> None:
        self.rx, self.fmt, self.count, self.idle_s = rx, fmt, count, idle_timeout_s
        self.printing = not quiet
        self.stop = stop
        self.rows: _CsvFile | None = None
        self.received = self.malformed = 0
        self.first_malformed: str | None = None

    def run(self) -> str:
        """Receive until a stop (module docstring); returns why it stopped."""
        t0 = time.monotonic_ns()
        last = None  # the idle time counts from the first packet
        while True:
            if self.stop.reason is not None:
                return self.stop.reason
            if self.count is not None and self.received >= self.count:
                return f"--count {self.count} reached"
            wait = _POLL_S
            if self.idle_s is not None and last is not None:
                left = last + self.idle_s - time.monotonic()
                if left <= 0.0:
                    return f"nothing more for --idle-timeout {self.idle_s:g} s"
                wait = min(wait, left)
            if not self.rx.wait(wait):
                continue
            for data, t_ns in self.rx.drain():
                last = time.monotonic()
                self._take((t_ns - t0) / 1e9, data)
                if self.count is not None and self.received >= self.count:
                    break
            if self.rows is not None:
                self.rows.flush()

    def _take(self, arrival_s: float, data: bytes) -> None:
        try:
            line, row = _row(arrival_s, data, self.fmt)
        except PacketError as exc:
            self.malformed += 1
            if self.first_malformed is None:
                self.first_malformed = str(exc)
                print(f"malformed packet ({exc}): dropped; further ones are only counted",
                      file=sys.stderr, flush=True)  # fmt: skip
            return
        self.received += 1
        if self.printing and not _print(line):
            self.printing = False
            self.stop.reason = self.stop.reason or "stdout closed"
        if self.rows is not None:
            self.rows.write(row)
