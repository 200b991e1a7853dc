"""``washout-sim live``: the motion side in real time, on cues arriving over UDP.

Each step, at its deadline (:class:`~.pacer.Pacer`): every datagram waiting passes the
intake (:mod:`.intake`: datagrams from a sender not admitted are refused unparsed,
malformed ones dropped, a time stamp out of place ignored or, on a new clock, taken as a
sender restart), the latest accepted sample is held, one step of the
motion loop runs (:meth:`~washout_sim.run.loop.MotionLoop.run_block` on one row, the code
path of ``fly`` and ``replay``), its command is sent (``--send``) and the step is recorded.

A step without a new sample is not fresh: after the platform's ``stale_timeout_s`` the
stage parks the platform (its own ``fault_stale`` event and park); a faulty sample (NaN,
absurd) parks it too. Motion starts at the first sample, and resumes once a park has ended
and the input has been healthy for :data:`RESUME_HOLD_S` (fresh samples no further apart
than ``stale_timeout_s``, each one the cueing algorithm accepts), from neutral with the
fade-in:
the cues the washout sees are ``f = g0 + a (f_A - g0)`` and ``w = a w_A`` with
``g0 = (0, 0, -g)`` (level flight, what neutral stands for) and ``a`` rising from 0 to 1
as a raised cosine over :data:`FADE_IN_S`. Ctrl-C, SIGTERM or ``--duration`` stop the
input: the loop keeps stepping and sending without fresh samples until the platform has
parked at neutral, then the recording is finished (that park's commands carry no fault
bit, unless a fault had parked the platform before the stop).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from array import array
from pathlib import Path

import numpy as np

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.run_failed import RunFailed
from washout_sim.maths.frames import G
from washout_sim.realtime.intake import (
    SENDER_SILENCE_S,
    Intake,
    SenderGate,
    is_loopback,
    parse_allow_from,
)
from washout_sim.realtime.outputs import CommandOutput, make_output
from washout_sim.realtime.pacer import Pacer
from washout_sim.realtime.packets import command_of, parse_csv_packet, parse_jsbsim_packet
from washout_sim.realtime.udp import Receiver

__all__ = [
    "live_run", "live_session", "LiveLoop", "FADE_IN_S", "RESUME_HOLD_S", "LIVE_INPUT_FIELDS",
]  # fmt: skip

#: Fade-in from neutral when motion starts or resumes, s.
FADE_IN_S = 2.0
#: After a park, motion resumes only once the input has been healthy this long, s: a host
#: sending NaN (or absurd) cues parks the platform once, not at every step (at neutral a
#: park ends at once, so resuming on the next sample gave a fault, park and resume per step).
RESUME_HOLD_S = 0.5
#: Level flight's specific force, m/s^2 (standard gravity, the washout's own G).
_G0 = np.array([0.0, 0.0, -G])
#: ``/live/input``: one message per step that accepted packets (about the newest of them).
LIVE_INPUT_FIELDS = (
    ("sample_time_s", 1), ("arrival_s", 1), ("step_delay_s", 1), ("packets", 1),
    ("received", 1), ("malformed", 1), ("ignored", 1), ("refused", 1), ("restarts", 1),
)  # fmt: skip
_LIVE_INPUT_UNITS = {
    "sample_time_s": "s, the sender's time stamp of the newest packet taken",
    "arrival_s": "s, when it was read, on the loop's clock (0 = the first step)",
    "step_delay_s": "s, from its arrival to this step's command leaving",
    "packets": "packets accepted at this step",
    "received": "packets received so far (all)",
    "malformed": "malformed packets dropped so far",
    "ignored": "out-of-order or duplicate packets ignored so far",
    "refused": "packets refused so far (not the pinned or active sender), never parsed",
    "restarts": "restarts of the sender's clock taken up so far",
}
#: Longest stop (input gone, waiting for the park to end), s: bounds an end that cannot park.
_MAX_STOP_S = 60.0

#: The intake's out-of-order bound, as a fraction of the platform's ``stale_timeout_s``.
MAX_BACK_STALE = 0.25


def _xplane(data: bytes):
    from washout_sim.realtime.sim.xplane import parse_xplane

    return parse_xplane(data)


def _flightgear(data: bytes):
    from washout_sim.realtime.sim.flightgear import parse_flightgear_packet

    return parse_flightgear_packet(data)


#: ``--input`` name -> ``bytes -> CueSample`` (names and help: :mod:`.names`).
PARSERS = {"jsbsim": parse_jsbsim_packet, "csv": parse_csv_packet, "xplane": _xplane,
           "flightgear": _flightgear}  # fmt: skip


def fade(t_s: float) -> float:
    """The fade-in factor ``t_s`` after motion (re)starts: raised cosine, 0 -> 1."""
    if t_s >= FADE_IN_S:
        return 1.0
    return 0.5 - 0.5 * math.cos(math.pi * max(0.0, t_s) / FADE_IN_S)


class LiveLoop:
    """The live loop's state: input, fade-in, parking, counters.

    Parameters
    ----------
    loop : MotionLoop
    rec : RunRecorder
    rx : Receiver
    parse : callable
        ``bytes -> CueSample`` (:mod:`.packets`), :class:`PacketError` if malformed.
    rate_hz : float
    output : CommandOutput, optional
    allowed : tuple of AllowedSender
        ``--allow-from`` (:class:`~.intake.SenderGate`).
    pin_first : bool
        Pin the first sender's host (a non-loopback listener without ``allowed``).
    """

    def __init__(
        self, loop, rec, rx: Receiver, parse, rate_hz: float, output=None, *,
        allowed: tuple = (), pin_first: bool = False,
    ) -> None:  # fmt: skip
        self.loop, self.rec, self.rx, self.parse = loop, rec, rx, parse
        self.output: CommandOutput | None = output
        self.dt = 1.0 / rate_hz
        self.pacer = Pacer(rate_hz)
        self.ch_input = rec.mcap.add_signal(
            "/live/input", LIVE_INPUT_FIELDS, units=_LIVE_INPUT_UNITS
        )
        self.k = 0  # steps run (and recorded)
        stale_s = loop.geometry.stale_timeout_s
        gate = SenderGate(allowed, pin_first, round(SENDER_SILENCE_S * 1e9))
        # one datagram out of place never holds the stream back long enough to park
        self.intake = Intake(parse, gate, MAX_BACK_STALE * stale_s)
        self.resumes = 0
        self._fade_k0: int | None = None  # step motion (re)started at; None: not yet
        # the input's health, for resuming: the step it has been healthy since (None: not
        # now), and the last step with a fresh sample
        self._healthy_k0: int | None = None
        self._fresh_k = -(1 << 62)
        self._stale_steps = math.floor(stale_s * rate_hz + 1e-9)
        self._hold_steps = math.ceil(RESUME_HOLD_S * rate_hz - 1e-9)
        self._row = np.full((1, 9), np.nan)
        self._f = np.zeros((1, 3))
        self._w = np.zeros((1, 3))
        self._fresh = np.zeros(1, dtype=bool)
        self._t = np.zeros(1, dtype=np.int64)
        self._t0_ns: int | None = None
        self._delays = array("q")
        self._in = np.zeros(len(LIVE_INPUT_FIELDS))
        self.stop_reason: str | None = None
        self._fault_before_stop = False
        self._last_read_ns = -(1 << 62)
        self._stale_ns = round(loop.geometry.stale_timeout_s * 1e9)

    # -- input ---------------------------------------------------------------------------
    @property
    def sample(self):
        """The newest sample taken (None before the first)."""
        return self.intake.sample

    @property
    def first_malformed(self) -> tuple[str, bytes] | None:
        """The first malformed packet's reason and first bytes (None: none so far)."""
        return self.intake.first_malformed

    def _take(self, t_ns: int, run_events: list) -> bool:
        """Read every waiting datagram; True if a new sample was accepted."""
        return self.intake.take(self.rx.drain_from(), t_ns, run_events, self._arrivals)

    def _healthy(self, fresh: bool) -> bool:
        """Track the input's health (before the step runs); whether it has been healthy
        for :data:`RESUME_HOLD_S`."""
        if fresh:
            if self._healthy_k0 is None or self.k - self._fresh_k > self._stale_steps:
                self._healthy_k0 = self.k
            self._fresh_k = self.k
        elif self.k - self._fresh_k > self._stale_steps:
            self._healthy_k0 = None
        return self._healthy_k0 is not None and self.k - self._healthy_k0 >= self._hold_steps

    # -- one step ------------------------------------------------------------------------
    def step(self, stopping: bool) -> bool:
        """Wait for the next deadline and run it; False when there is nothing more to do."""
        overruns = self.pacer.overruns
        self.pacer.wait()
        late = self.pacer.overruns > overruns
        now = time.monotonic_ns()
        if self._t0_ns is None:
            self._t0_ns = now
        t_ns = round(self.k * self.dt * 1e9)
        events: list[tuple[int, int, str, str]] = []
        self._arrivals: list[tuple[float, int]] = []
        fresh = False if stopping else self._take(t_ns, events)
        if fresh:
            self._last_read_ns = now
        elif late and not stopping and now - self._last_read_ns < self._stale_ns:
            # A step run late catches up a stall of this loop: what the sender sent meanwhile
            # was taken by the first late step, so the loop's own lateness is not the
            # sender's silence (bounded by the wall clock: a dead sender still parks).
            fresh = True
        if self.sample is None:  # nothing has arrived yet: the platform stays at neutral
            for _, t_ev, kind, detail in events:
                self.rec.event(t_ev, kind, detail)
            return not stopping
        st = self.loop.platform
        healthy = self._healthy(fresh)
        if self._fade_k0 is None:
            self.loop.start(_G0, np.zeros(3))
            st.time_origin_s = t_ns / 1e9
            self._fade_k0 = self.k
            events.append((0, t_ns, "live.start", f"first sample; fade-in over {FADE_IN_S:g} s"))
        elif fresh and healthy and st.parked and st.park.phase == "done":
            self.loop.reset()
            st.time_origin_s = t_ns / 1e9  # the stage counts from its reset, the loop runs on
            self._fade_k0 = self.k
            self.resumes += 1
            why = (f"input back (healthy for {RESUME_HOLD_S:g} s) after a park; fade-in from "
                   f"neutral over {FADE_IN_S:g} s")  # fmt: skip
            events.append((0, t_ns, "live.resume", why))
        if stopping and st.parked and st.park.phase == "done":
            return False
        # while parked the command is ignored: the cueing sees the sample itself, so that
        # its verdict on it (input_fault) is the input's health, not the fade's
        parked = st.parked
        a = 1.0 if parked else fade((self.k - self._fade_k0) * self.dt)
        s = self.sample
        self._f[0] = _G0 + a * (s.f_A - _G0)
        self._w[0] = a * s.w_A
        self._fresh[0] = fresh
        blk = self.loop.run_block(self._f, self._w, self._fresh)
        if blk.input_fault[0] or (st.parked and not parked):
            self._healthy_k0 = None  # a faulty sample, or a fault this step
        if self.output is not None:
            # the park that ends a run (no input, by design) is no fault; one before it is
            parked_by = st.fault is not None and (not stopping or self._fault_before_stop)
            fault = bool(blk.input_fault[0]) or parked_by
            self.output.send(command_of(blk, 0, self.k, t_ns / 1e9, fault))
        sent = time.monotonic_ns()
        for _, arrival in self._arrivals:
            self._delays.append(sent - arrival)
        if self._arrivals:
            t_sample, arrival = self._arrivals[-1]
            n = self.intake
            self._in[:] = (
                t_sample, (arrival - self._t0_ns) / 1e9, (sent - arrival) / 1e9,
                len(self._arrivals), n.received, n.malformed, n.ignored, n.refused, n.restarts,
            )  # fmt: skip
            self.rec.mcap.write(self.ch_input, t_ns, self._in)
        self._row[0, 0:3], self._row[0, 3:6], self._row[0, 6:9] = s.f_A, s.w_A, s.attitude
        self._t[0] = t_ns
        self.rec.write_block(self._t, self._row, blk, events)
        self.k += 1
        return True

    # -- the run -------------------------------------------------------------------------
    def run(self, duration_s: float | None, progress: bool = False) -> None:
        """Step until ``duration_s`` (loop time), Ctrl-C or SIGTERM, then park and return."""
        with _stop_flag(self):
            n_end = None if duration_s is None else round(duration_s / self.dt)
            while self.stop_reason is None:
                if n_end is not None and self.pacer.k >= n_end:
                    self.stop_reason = f"--duration {duration_s:g} s reached"
                    break
                self.step(False)
                if progress and self.k % round(1 / self.dt) == 0:
                    print(f"\r  t = {self.k * self.dt:7.1f} s, {self.intake.accepted} samples",
                          end="", file=sys.stderr, flush=True)  # fmt: skip
            if progress:
                print("", file=sys.stderr)
            t_ns = round(self.k * self.dt * 1e9)
            self._fault_before_stop = self.loop.platform.fault is not None
            if self.sample is not None:
                self.rec.event(t_ns, "live.stop", f"{self.stop_reason}: input stopped, parking")
            for _ in range(round(_MAX_STOP_S / self.dt)):
                if not self.step(True):
                    break

    def delays(self) -> np.ndarray:
        """Arrival -> command sent of every accepted packet, s."""
        return np.frombuffer(self._delays, dtype=np.int64) / 1e9 if self._delays else np.zeros(0)

    def notes(self) -> tuple[str, ...]:
        """Summary lines."""
        d = self.delays()
        n = self.intake
        lines = [
            self.pacer.stats().text(),
            f"input: {n.received} packets, {n.accepted} accepted, {n.malformed} "
            f"malformed (dropped), {n.ignored} out of order or duplicate (ignored), "
            f"{n.refused} refused (not the pinned or active sender), {n.headers} headers, "
            f"{n.restarts} sender restarts; {self.resumes} resumes after a park",
        ]
        if self.first_malformed is not None:
            lines.append(f"the first malformed packet: {self.first_malformed[0]}")
        if d.size:
            p50, p99 = np.percentile(d, [50, 99])
            lines.append(f"latency arrival -> command: p50 {p50 * 1e3:.3f} ms, "
                         f"p99 {p99 * 1e3:.3f} ms, max {d.max() * 1e3:.3f} ms")  # fmt: skip
        if self.output is not None:
            s = self.output.sender
            lines.append(f"sent: {s.sent} commands ({s.failed} refused by the OS)")
            lines.extend(self.output.notes())
        lines.append(f"stopped: {self.stop_reason}")
        return tuple(lines)


class _stop_flag:
    """SIGINT, SIGTERM and SIGHUP set ``live.stop_reason`` (the loop then parks) instead of
    raising; a SIGHUP first leaves a hung-up terminal (its output would fail mid-park)."""

    def __init__(self, live: LiveLoop) -> None:
        self.live = live
        self.old: dict = {}

    def __enter__(self):
        from washout_sim.infra.process_signals import stop_signals

        if threading.current_thread() is threading.main_thread():
            for s in stop_signals():  # a SIGHUP ignored (nohup) stays ignored
                self.old[s] = signal.signal(s, self._on)
        return self

    def _on(self, signum, frame) -> None:
        from washout_sim.infra.process_signals import leave_hung_up_terminal, stop_reason

        if signum == signal.SIGHUP:
            leave_hung_up_terminal()
        if self.live.stop_reason is None:
            self.live.stop_reason = stop_reason(signum)

    def __exit__(self, *exc) -> None:
        for s, h in self.old.items():
            signal.signal(s, h)


def _refused(live: LiveLoop, input_format: str) -> str:
    """How many packets arrived, and why they were refused: not an admitted sender, or the
    first malformed one's reason (and the input it looks like)."""
    n = live.intake
    if n.received == 0:
        return "no packet arrived"
    why = f"{n.received} packets arrived, none accepted as --input {input_format}"
    if n.refused:
        why += f" ({n.refused} datagrams refused: not an admitted sender)"
    if n.first_malformed is not None:
        from washout_sim.realtime.sim.sniff import looks_like

        reason, head = n.first_malformed
        why += f" ({n.malformed} malformed; the first: {reason}"
        guess = looks_like(head)
        if guess is not None and not guess.startswith(input_format):
            why += f"; it looks like --input {guess}"
        why += ")"
    if n.ignored:
        why += f" ({n.ignored} out of order or duplicate)"
    return why


def live_run(listen_url: str, **options):
    """Run ``washout-sim live`` (module docstring) and record it; returns a ``RunResult``.

    Arguments as :func:`live_session`.
    """
    return live_session(listen_url, **options)[0]


def live_session(
    listen_url: str,
    *,
    input_format: str,
    washout: str = "paper",
    platform: str = "default",
    output: Path | None = None,
    rerun: str = "off",
    rate_hz: float = 120.0,
    duration_s: float | None = None,
    send: dict | None = None,
    progress: bool = False,
    rig=None,
    subscribe: str | None = None,
    allow_from: list | tuple = (),
):
    """Run ``washout-sim live`` and record it; returns ``(RunResult, LiveLoop)``.

    ``rig`` (a :class:`~washout_sim.realtime.rig.profile.RigProfile`) builds the output in
    place of ``send`` (its errors then name the profile). ``subscribe`` (``udp://HOST:PORT``
    of X-Plane, ``--input xplane``) asks X-Plane for the datarefs from the listening
    socket (:mod:`.sim.xplane_rref`) and ends the subscription at the end; its answers
    pass the intake like any other input. ``allow_from``: the ``--allow-from HOST[:PORT]``
    texts (:mod:`.intake`); none, on a non-loopback listener: the first sender's host is
    pinned.

    Raises
    ------
    ConfigError
        Bad options, parameter files, or an address that cannot be bound.
    """
    from washout_sim.cueing.loader import cueing_label, load_cueing, located_at
    from washout_sim.metrics.recording import recording_metrics
    from washout_sim.platform import load_platform
    from washout_sim.run import files
    from washout_sim.run.loop import MotionLoop, run_metadata

    if not (math.isfinite(rate_hz) and 10.0 <= rate_hz <= 1000.0):
        raise ConfigError(f"must be within 10..1000 Hz, got {rate_hz:g}", key="--rate-hz")
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"must be a positive number of seconds, got {duration_s:g}",
                          key="--duration")  # fmt: skip
    if input_format not in PARSERS:
        raise ConfigError(f"must be one of {', '.join(PARSERS)}", key="--input")
    allowed = tuple(a for text in allow_from for a in parse_allow_from(text))
    with files.option("--washout"):
        wp = load_cueing(washout)
    with files.option("--platform"):
        geom = load_platform(platform)
    out = files.check_output(output or files.default_output("live"))
    # The rig's output is checked before the motion loop is built (about 1 s): a bad
    # template or address is its one line at once.
    if rig is not None:
        cmd_out = rig.make_output(geom, rate_hz)
    else:
        cmd_out = make_output(geometry=geom, rate_hz=rate_hz, **send) if send is not None else None
    try:
        with located_at(washout):
            loop = MotionLoop(wp, geom, 1.0 / rate_hz)
    except BaseException:
        if cmd_out is not None:
            cmd_out.close()
        raise
    meta = run_metadata(
        scenario="live",
        scenario_file="",
        aircraft="",
        rate_hz=rate_hz,
        cueing=wp,
        geometry=geom,
        source=f"live:{input_format}:{listen_url}",
        label=cueing_label(washout),
    )
    rx = sub = None
    try:
        rx = Receiver(listen_url)
        if subscribe is not None:
            from washout_sim.realtime.sim.xplane_rref import Subscription

            sub = Subscription(rx.sock, subscribe, rate_hz)
        make, rrd = files.recorder(out, meta=lambda: meta, attachments=[], loop=lambda: loop,
                              rerun=rerun, name="live",
                              aircraft_fields=files.REPLAY_CUE_FIELDS)  # fmt: skip
        sink = make()
        t0 = time.perf_counter()
        # The first call of the compiled step loads it from the cache (about 0.1 s): done
        # here, on a loop of its own, not at the first sample's deadline.
        MotionLoop(wp, geom, 1.0 / rate_hz).run_block(np.tile(_G0, (2, 1)), np.zeros((2, 3)))
        try:
            pin_first = not allowed and not is_loopback(rx.host)
            live = LiveLoop(loop, sink.rec, rx, PARSERS[input_format], rate_hz, cmd_out,
                            allowed=allowed, pin_first=pin_first)  # fmt: skip
            who = (f"cues only from {', '.join(str(a) for a in allowed)}" if allowed else
                   "the first sender's host will be pinned (no --allow-from)" if pin_first
                   else "cues from any local sender, one at a time")  # fmt: skip
            print(f"live: listening on {listen_url} (port {rx.port}); {who}", file=sys.stderr,
                  flush=True)  # fmt: skip
            live.run(duration_s, progress=progress and sys.stderr.isatty())
        except BaseException:
            sink.abort()
            raise
        if live.k == 0:
            sink.abort()
            raise RunFailed(f"no sample arrived on {listen_url}: "
                            f"{_refused(live, input_format)}; nothing recorded")  # fmt: skip
        with files.replacing(out, rrd):
            mcap = sink.close()
            ms, _ = recording_metrics(mcap)
    finally:
        if rx is not None:
            if sub is not None:
                sub.end()
            rx.close()
        if cmd_out is not None:
            cmd_out.close()
    wall_s = time.perf_counter() - t0
    res = files.RunResult(mcap, rrd, live.k, "completed", "live run completed", wall_s, None,
                    live.notes(), metrics=ms,
                    rig_failure=cmd_out.failure() if cmd_out is not None else None)  # fmt: skip
    return res, live
