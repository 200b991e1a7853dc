"""``fly --realtime``: one motion step per deadline, each step's command sent as it is due.

:class:`PacedSteps` takes the place of ``fly``'s block of samples (the same ``event`` /
``add`` / ``flush`` calls): every sample is run through the motion loop at once (one row of
:meth:`~washout_sim.run.loop.MotionLoop.run_block`, the same code path, bit for bit), the
loop waits for the step's deadline (:class:`~.pacer.Pacer`), sends the command, then
records the step. With a rig attached (``--send``), the end of the flight (or a stop:
Ctrl-C, SIGTERM, SIGHUP) does not leave it where the last step put it: the loop keeps
stepping on the last sample without fresh input until the stale-input park has brought it
to neutral, at rest. That park is the normal end, not a fault: its commands carry the
fault bit only if a fault had parked the platform before the flight ended.

With a rig attached the motion also starts as ``live``'s does: from neutral, at rest, with
the fade-in of :func:`~.live.fade` (the cues the washout sees are ``f = g0 + a (f_A -
g0)`` and ``w = a w_A``, ``a`` rising from 0 to 1 over :data:`~.live.FADE_IN_S`), not at
the trim pose a recorded flight starts from (a rig is at neutral when the run begins). The
recording keeps the aircraft's own cues. Without a rig the recording is an unpaced
``fly``'s, bit for bit.
"""

from __future__ import annotations

import numpy as np

from washout_sim.infra.process_signals import deferred_signals
from washout_sim.maths.frames import G
from washout_sim.realtime.live import FADE_IN_S, fade
from washout_sim.realtime.outputs import CommandOutput
from washout_sim.realtime.pacer import Pacer
from washout_sim.realtime.packets import command_of
from washout_sim.record.contract import F_A, W_A

__all__ = ["PacedSteps", "Pacing"]

#: Level flight's specific force, m/s^2 (standard gravity, the washout's own G): what
#: neutral stands for.
_G0 = np.array([0.0, 0.0, -G])
#: Longest park at the end, s (it takes about stale_timeout_s and a second or two).
_MAX_PARK_S = 60.0


class Pacing:
    """``fly --realtime``: what :func:`washout_sim.run.runs.fly_scenario` paces with.

    Parameters
    ----------
    send : dict, optional
        ``--send``'s output: the keyword arguments of :func:`~.outputs.make_output` but
        the geometry and rate (``url``, ``fmt``, ``template``, ``scale_range``).
    """

    def __init__(self, send: dict | None = None) -> None:
        self.send = send
        self.output: CommandOutput | None = None

    def open(self, geometry, rate_hz: float) -> None:
        """Open the command output, if any (a ``ConfigError`` if it cannot be)."""
        if self.send is not None:
            from washout_sim.realtime.outputs import make_output

            self.output = make_output(geometry=geometry, rate_hz=rate_hz, **self.send)

    def steps(self, sink, rate_hz: float) -> PacedSteps:
        """The run's block: :class:`PacedSteps` over ``sink``."""
        return PacedSteps(sink, rate_hz, self.output)

    def failure(self) -> str | None:
        """Why the command output failed during the run, if it did."""
        return None if self.output is None else self.output.failure()


class PacedSteps:
    """Samples run, paced, sent and recorded one at a time.

    Parameters
    ----------
    sink : washout_sim.run.motion_worker.MotionSink
        The in-process motion loop and recorder.
    rate_hz : float
    output : CommandOutput, optional
        Where each step's command goes (``--send``).
    """

    def __init__(self, sink, rate_hz: float, output: CommandOutput | None = None) -> None:
        self.sink = sink
        self.pacer = Pacer(rate_hz)
        self.output = output
        self.dt = 1.0 / rate_hz
        self.events: list[tuple[int, int, str, str]] = []
        self._t = np.empty(1, dtype=np.int64)
        self._every = max(1, round(rate_hz))
        self.steps = 0
        self.park_steps = 0
        self._row: np.ndarray | None = None
        self._t_ns = 0
        self._fade_f = np.empty((1, 3))
        self._fade_w = np.empty((1, 3))
        self._ending = False  # the end park has begun
        self._fault_before_end = False

    def event(self, t_ns: int, kind: str, detail: str) -> None:
        """A run event, written before the next sample's messages."""
        self.events.append((0, t_ns, kind, detail))

    def add(self, t_ns: int, row) -> bool:
        """Run one sample, wait for its deadline, send and record it; True once a second."""
        self._row = np.array(row, dtype=float)[None, :]
        self._step(t_ns, True)
        return self.steps % self._every == 0

    def _step(self, t_ns: int, fresh: bool) -> None:
        loop, rec, r = self.sink.loop, self.sink.rec, self._row
        self._t_ns = t_ns
        with deferred_signals():
            f, w = r[:, F_A], r[:, W_A]
            if self.output is not None:
                f, w = self._faded(loop, f, w)
            blk = loop.run_block(f, w, None if fresh else np.zeros(1, bool))
            self.pacer.wait()
            if self.output is not None:
                # the end park (stale input, by design) is no fault; one before it is
                parked_by = loop.platform.fault is not None and (
                    not self._ending or self._fault_before_end)  # fmt: skip
                fault = bool(blk.input_fault[0]) or parked_by
                self.output.send(command_of(blk, 0, self.steps, t_ns / 1e9, fault))
            self._t[0] = t_ns
            events, self.events = self.events, []
            rec.write_block(self._t, r, blk, events)
            # counted inside: a stop is delivered as the block ends, and the park that
            # follows must not send this step's sequence number again
            self.steps += 1

    def _faded(self, loop, f: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cues with the fade-in from neutral (module docstring)."""
        if self.steps == 0:
            loop.start(_G0, np.zeros(3))  # at neutral, at rest: where the rig is
        a = fade(self.steps * self.dt) if self.steps * self.dt < FADE_IN_S else 1.0
        np.subtract(f, _G0, out=self._fade_f)
        self._fade_f *= a
        self._fade_f += _G0
        np.multiply(w, a, out=self._fade_w)
        return self._fade_f, self._fade_w

    def flush(self) -> None:
        """Record run events still waiting (every sample is recorded as it comes); with a
        rig attached, park it (module docstring)."""
        events, self.events = self.events, []
        for _, t_ns, kind, detail in events:
            self.sink.event(t_ns, kind, detail)
        st = self.sink.loop.platform
        if self.output is None or self._row is None:
            return
        dt_ns = round(self.dt * 1e9)
        if self.park_steps == 0:
            self._ending = True
            self._fault_before_end = st.fault is not None
            self.sink.event(self._t_ns + dt_ns, "realtime.park", "the flight is over: parking "
                            "the rig (no fresh input until it is at neutral, at rest)")  # fmt: skip
        # called again after a Ctrl-C during the park: it goes on where it was
        while not (st.parked and st.park.phase == "done"):
            if self.park_steps >= round(_MAX_PARK_S / self.dt):
                break
            self.park_steps += 1
            self._step(self._t_ns + dt_ns, False)

    def notes(self) -> tuple[str, ...]:
        """Summary lines: pacing, and what was sent; closes the output."""
        lines = [self.pacer.stats().text()]
        if self.output is not None:
            self.output.close()  # a rig's closing packets first (MOOG: park, disable)
            s = self.output.sender
            lines.append(f"sent: {s.sent} commands ({s.failed} refused by the OS), the last "
                         f"{self.park_steps} parking the rig")  # fmt: skip
            lines.extend(self.output.notes())
        return tuple(lines)
