"""Whole runs: ``fly`` a scenario, ``replay`` recorded cues (what the commands call).

Both runs write every topic of the recording contract through :class:`RunRecorder`. A run
that fails on bad input leaves nothing under the final name and never overwrites an
existing recording (the recorder writes a ``.partial`` file and renames it at the end). A
run stopped with Ctrl-C or SIGTERM finishes its files properly.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from washout_sim.cueing.loader import cueing_label, load_cueing, located_at
from washout_sim.flight.cues import CUE_FIELDS, CUE_SIZE
from washout_sim.flight.fdm import FdmError
from washout_sim.flight.scenario import Scenario, load_scenario
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.output_path import partial_path_for
from washout_sim.infra.process_signals import install_signal_handlers
from washout_sim.platform import load_platform
from washout_sim.run.cues_input import (
    CueStream,
    check_grid,
    read_cues_csv,
    read_cues_recording,
    resample,
    split_columns,
)
from washout_sim.run.files import (
    REPLAY_CUE_FIELDS,
    RunResult,
    check_output,
    default_output,
    option,
    recorder,
    replacing,
)
from washout_sim.run.motion_worker import ForkedSink, MotionSink, can_fork

if TYPE_CHECKING:
    from washout_sim.flight.runner import Flight
    from washout_sim.run.loop import MotionLoop


class Pacing(Protocol):
    """What a paced ``fly`` is given (:class:`washout_sim.realtime.paced.Pacing`)."""

    def open(self, geometry, rate_hz: float) -> None:
        """Open the command output, if any (a ``ConfigError`` if it cannot be)."""

    def steps(self, sink, rate_hz: float):
        """The block that runs, paces, sends and records each sample (``event``, ``add``,
        ``flush``, ``notes``)."""

    def failure(self) -> str | None:
        """Why the command output failed during the run, if it did."""


__all__ = ["RunResult", "default_output", "fly_scenario", "replay_cues"]


class _Progress:
    """One status line on a terminal, updated about once per simulated second."""

    def __init__(self, total_s: float, enabled: bool) -> None:
        self.total_s = total_s
        self.enabled = enabled and sys.stderr.isatty()
        self.next_s = 0.0

    def update(self, t_s: float) -> None:
        if self.enabled and t_s >= self.next_s:
            self.next_s = t_s + 1.0
            pct = 100.0 * t_s / self.total_s if self.total_s > 0 else 100.0
            print(
                f"\r  t = {t_s:6.1f} / {self.total_s:.1f} s  ({pct:3.0f} %)",
                end="",
                file=sys.stderr,
                flush=True,
            )

    def done(self) -> None:
        if self.enabled:
            print("\r" + " " * 48 + "\r", end="", file=sys.stderr, flush=True)


def _announce_serving(rec: MotionSink | ForkedSink) -> None:
    if rec.url:
        print(f"run finished; web viewer still at {rec.url} (Ctrl-C to stop)", file=sys.stderr)


def fly_scenario(
    scenario: str | Path,
    *,
    washout: str = "paper",
    platform: str = "default",
    output: Path | None = None,
    rerun: str = "save",
    progress: bool = True,
    pacing: Pacing | None = None,
    single_run: bool = False,
) -> RunResult:
    """Fly a scenario with the full motion loop and record it.

    With ``pacing`` (``fly --realtime``: :class:`washout_sim.realtime.paced.Pacing`) the
    loop is paced to the wall clock at the scenario's rate, step by step, each step's
    command sent where the pacing says (``--send``); the caller composes it, so the runs
    know nothing of real time.

    ``single_run``: this process flies no other run (the CLI). Otherwise, where the motion
    side runs in a forked process, this process first imports what that process needs
    (numba, the loop's and the recorder's modules) once, for every later run's motion
    process to inherit: the flight itself needs no numba (its kernel is built ahead of
    time, :mod:`washout_sim.infra.aot`), and each motion process would import it again.

    Raises
    ------
    ConfigError
        Bad scenario, washout or platform input, or an aircraft JSBSim cannot trim.
    """
    with option("scenario"):
        sc: Scenario = load_scenario(scenario)
    with option("--washout"):
        wp = load_cueing(washout)
    with option("--platform"):
        geom = load_platform(platform)
    realtime = pacing is not None
    if realtime:
        pacing.open(geom, sc.rate_hz)  # the rig output, if any: a bad one fails here
    out = check_output(output or default_output(sc.name))

    def motion_loop() -> MotionLoop:
        from washout_sim.run.loop import MotionLoop

        with located_at(washout):  # the Nyquist bound: a key of the washout file
            return MotionLoop(wp, geom, sc.dt)

    def meta() -> dict[str, str]:
        from washout_sim.run.loop import run_metadata

        return run_metadata(
            scenario=sc.name,
            scenario_file=sc.path.name if sc.path else "",
            aircraft=sc.aircraft,
            rate_hz=sc.rate_hz,
            cueing=wp,
            geometry=geom,
            source="fly",
            label=cueing_label(washout),
        )

    attach = [(sc.path.name, "application/toml", sc.path.read_bytes())] if sc.path else []
    make, rrd = recorder(
        out,
        meta=meta,
        attachments=attach,
        loop=motion_loop,
        rerun=rerun,
        name=sc.name,
        aircraft_fields=CUE_FIELDS,
        steps=sc.n_steps + 1,
    )
    # The flight never waits for the motion side: on two cores they run side by side, and
    # start side by side (the motion process imports numba, builds the loop and opens the
    # recording while this one loads JSBSim). Paced, each step's command is due at its
    # deadline: one process, step by step.
    forked = can_fork(rerun) and not realtime
    if forked and not single_run:
        _import_motion_side()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="washout-sim-jsbsim-") as wd:
        rec = ForkedSink(make, final_path=out, rrd_path=rrd, wait_ready=False) if forked else None
        try:
            # A stop meanwhile (the flight's imports take a few tenths of a second) drops
            # the motion process's files: nothing has run yet.
            with install_signal_handlers():
                from washout_sim.flight.runner import Flight

                flight = Flight(sc, Path(wd))
        except BaseException as exc:
            if rec is not None:
                rec.abort()
            if isinstance(exc, FdmError):
                raise ConfigError(str(exc), file=str(sc.path)) from None
            raise
        if rec is None:
            rec = make()
        if rec.url:
            print(f"live view: {rec.url}", file=sys.stderr)
        prog = _Progress(sc.duration_s, progress)
        if realtime:
            block = pacing.steps(rec, sc.rate_hz)
        else:
            block = _Block(rec, CUE_SIZE, sc.dt)
        n_events = 0
        with _run_guard(rec, prog, lambda: round(flight.k * sc.dt * 1e9), block.flush, out):
            if realtime:
                while (s := flight.step()) is not None:
                    while n_events < len(flight.events):
                        et, kind, detail = flight.events[n_events]
                        block.event(round(et * 1e9), f"flight.{kind}", detail)
                        n_events += 1
                    if block.add(round(s.t * 1e9), s.row):
                        prog.update(s.t)
            else:
                _fly_blocks(flight, block, prog)
            block.flush()
            end = flight.end
            assert end is not None
            if not end.completed:
                rec.event(round(end.t * 1e9), f"flight.{end.kind}", end.message)
        with replacing(out, rrd):
            mcap = _close(rec, keep_serving=rerun == "serve")
            wall_s = time.perf_counter() - t0
            ms = rec.metrics  # the recording's numbers, kept as it was written
    notes = block.notes() if realtime else ()
    rig = pacing.failure() if realtime else None
    return RunResult(mcap, rrd, flight.k, end.kind, end.message, wall_s, rec.url, notes,
                     metrics=ms, rig_failure=rig)  # fmt: skip


def _import_motion_side() -> None:
    """Import the motion process's modules here (see ``single_run`` of :func:`fly_scenario`)."""
    import washout_sim.record.writer  # noqa: F401
    import washout_sim.run.loop  # noqa: F401  (numba and the motion kernels' modules)


def _fly_blocks(flight: Flight, block: _Block, prog: _Progress) -> None:
    """Fly to the end, the samples written straight into ``block``'s rows
    (:meth:`Flight.fill`), a step's events before its sample, as :meth:`_Block.event`."""
    from washout_sim.flight.runner import sample_times

    n_events = len(flight.events)
    while flight.end is None:
        i, k0 = block.n, flight.k
        try:
            j = flight.fill(block.rows, block.t_ns, i, block.size)
        except BaseException:  # a stop: the samples flown so far are recorded
            sample_times(block.t_ns, i, k0, flight.k, flight.dt)
            block.n = i + flight.k - k0
            raise
        if flight.end is not None:  # the ending step's events go with the end
            block.n = j
            break
        while n_events < len(flight.events):
            et, kind, detail = flight.events[n_events]
            block.event(round(et * 1e9), f"flight.{kind}", detail, at=j - 1)
            n_events += 1
        block.n = j
        if j == block.size:
            block.flush()
            prog.update((flight.k - 1) * flight.dt)


class _Block:
    """Samples gathered for the run's sink (:meth:`MotionSink.block`).

    The motion side runs in compiled code over blocks of :data:`BLOCK_S` of samples, not
    sample by sample: the recording is the same, message for message, and the Python cost
    per step falls to a few array stores. The MCAP file is flushed as often anyway.
    """

    def __init__(self, sink: MotionSink | ForkedSink, width: int, dt: float) -> None:
        self.rec = sink
        self.size = max(1, round(BLOCK_S / dt))
        self.rows = np.empty((self.size, width))
        self.t_ns = np.empty(self.size, dtype=np.int64)
        self.n = 0
        self.taken = 0  # samples taken by add_rows in all
        self.events: list[tuple[int, int, str, str]] = []

    def event(self, t_ns: int, kind: str, detail: str, at: int | None = None) -> None:
        """A run event, written before the messages of sample ``at`` of the block (the
        next one to be added, by default)."""
        self.events.append((self.n if at is None else at, t_ns, kind, detail))

    def add_rows(self, t_ns: np.ndarray, rows: np.ndarray) -> int:
        """Add the first samples of ``t_ns`` (m,), ``rows`` (m, width), as many as the block
        has room for; runs and records the block when it is full. Returns how many."""
        i, m = self.n, min(self.size - self.n, t_ns.shape[0])
        self.rows[i : i + m] = rows[:m]
        self.t_ns[i : i + m] = t_ns[:m]
        self.n = i + m  # after the copies: an interrupted copy adds nothing
        self.taken += m
        if self.n == self.size:
            self.flush()
        return m

    def flush(self) -> None:
        """Run and record the samples gathered so far.

        A stop (Ctrl-C, SIGTERM) takes effect after it: one arriving between taking the
        samples and handing them on would otherwise lose them (the recording would end up
        to half a second before the time the stop reports).
        """
        from washout_sim.infra.process_signals import deferred_signals

        with deferred_signals():
            n, self.n = self.n, 0  # taken first: a failed flush is not run twice
            events, self.events = self.events, []
            if n == 0:
                for _, t_ns, kind, detail in events:
                    self.rec.event(t_ns, kind, detail)
                return
            self.rec.block(self.t_ns[:n], self.rows[:n], events)


#: Samples per motion block, in simulation time (s): the MCAP flush interval.
BLOCK_S = 0.5


@contextlib.contextmanager
def _run_guard(
    rec: MotionSink | ForkedSink,
    prog: _Progress,
    now_ns: Callable[[], int],
    flush: Callable[[], None],
    out: Path,
) -> Iterator[None]:
    """The life cycle of a run's loop, shared by fly and replay.

    Ctrl-C and SIGTERM keep what was run: the samples gathered so far are run and
    recorded (``flush``), a ``run.interrupted`` event at ``now_ns()``, the files finished,
    a line on stderr says up to when and where, the exception re-raised. Further signals
    meanwhile are ignored (:func:`install_signal_handlers`): SIGTERM to the process group
    arrives more than once. If the files cannot be finished, the line names the partial
    file instead. Any other failure drops the partial files, so nothing is left under the
    final names (a full disk keeps the partial file and says so).
    """
    with install_signal_handlers():
        try:
            yield
        except (KeyboardInterrupt, SystemExit) as exc:
            prog.done()
            t_s = now_ns() / 1e9
            try:
                flush()
                rec.event(now_ns(), "run.interrupted", _stop_text(exc))
                path = rec.close()
            except BaseException:
                if partial_path_for(out).exists():
                    print(
                        f"washout-sim: {_stop_text(exc)} at t = {t_s:.3f} s (simulated); the "
                        f"recording could not be finished: what was written is in "
                        f"{partial_path_for(out)} ('washout-sim recover' reads it)",
                        file=sys.stderr,
                    )
                raise
            print(
                f"washout-sim: {_stop_text(exc)} at t = {t_s:.3f} s (simulated): "
                f"the recording up to there is kept in {path}",
                file=sys.stderr,
            )
            raise
        except BaseException:
            prog.done()
            rec.abort()
            raise
    prog.done()


def _close(rec: MotionSink | ForkedSink, *, keep_serving: bool) -> Path:
    """Finish the recordings after the loop (and serve the web viewer until Ctrl-C).

    A signal meanwhile still finishes the files and stops the viewer; Ctrl-C is how serving
    ends, so it ends the command normally.
    """
    with install_signal_handlers():
        try:
            _announce_serving(rec)
            return rec.close(keep_serving=keep_serving)
        except (KeyboardInterrupt, SystemExit) as exc:
            if not isinstance(rec, MotionSink):
                raise
            path = rec.close()  # finishes what is not yet finished; stops the web viewer
            if isinstance(exc, KeyboardInterrupt) and keep_serving:
                return path
            raise


def _stop_text(exc: BaseException) -> str:
    if isinstance(exc, KeyboardInterrupt):
        return "stopped by the user"
    return f"stopped by a signal (exit code {exc.code})"


def _meta(run: dict[str, str], key: str, default: str) -> str:
    """A JSON-encoded string of the ``run`` metadata, or ``default`` (foreign files)."""
    try:
        v = json.loads(run[key])
    except (KeyError, ValueError, TypeError):
        return default
    return v if isinstance(v, str) else default


def _load_cues(path: Path, rate_hz: float | None) -> tuple[CueStream, dict[str, str], list]:
    if not path.exists():
        raise ConfigError("file not found", file=str(path))
    if path.suffix.lower() == ".csv":
        return read_cues_csv(path, rate_hz or 120.0), {}, []
    stream, run, attachments = read_cues_recording(path)
    rate = rate_hz or stream.rate_hz
    # bound the grid (a rate_hz of 1e9 in the metadata) before resampling allocates it
    check_grid(stream.t[-1] - stream.t[0], rate, str(path), key="run.rate_hz")
    if not math.isclose(rate, stream.rate_hz, rel_tol=1e-9) or not np.allclose(
        np.diff(stream.t), 1.0 / rate, rtol=1e-6
    ):
        cols = [stream.f_A, stream.w_A] + ([stream.attitude] if stream.attitude is not None else [])
        tg, x = resample(stream.t, np.hstack(cols), rate)
        stream = CueStream(tg, rate_hz=rate, source=stream.source, **split_columns(x))
    files = [(name, "application/toml", data) for name, data in attachments.items()]
    return stream, run, files


def replay_cues(
    input_path: Path,
    *,
    washout: str = "paper",
    platform: str = "default",
    output: Path | None = None,
    rerun: str = "save",
    rate_hz: float | None = None,
    progress: bool = True,
    preview: bool = False,
) -> RunResult:
    """Run the motion side on recorded aircraft cues (our MCAP or a CSV) and record it.

    Non-finite samples are a fault of the host: the platform parks (``/events`` says when
    and why) and the run goes on to the end. ``preview``: the cueing algorithm knows the
    cues ahead (only an algorithm with ``uses_preview``, the MPC, can use them); the
    recording's ``run`` metadata says so.
    """
    if rate_hz is not None and not (math.isfinite(rate_hz) and 10.0 <= rate_hz <= 1000.0):
        raise ConfigError(f"must be within 10..1000 Hz, got {rate_hz:g}", key="--rate-hz")
    with option("--washout"):
        wp = load_cueing(washout)
    with option("--platform"):
        geom = load_platform(platform)
    stream, run_in, attachments = _load_cues(input_path, rate_hz)
    if not 10.0 <= stream.rate_hz <= 1000.0:
        raise ConfigError(
            f"recorded at {stream.rate_hz:g} Hz, outside 10..1000 Hz: give --rate-hz",
            file=str(input_path),
        )
    name = _meta(run_in, "scenario", input_path.stem)
    out = check_output(output or default_output(name, "-replay"))
    if out.resolve() == input_path.resolve():
        raise ConfigError("output would overwrite the input", file=str(out))
    dt = 1.0 / stream.rate_hz
    from washout_sim.run.loop import MotionLoop, run_metadata

    with located_at(washout):
        loop = MotionLoop(wp, geom, dt)
    if preview:
        if not loop.cueing.uses_preview:
            raise ConfigError(
                f"the {wp.algorithm} algorithm cannot use a known future; "
                'only the MPC (algorithm = "mpc") can',
                key="--preview",
            )
        loop.cueing.set_preview(stream.f_A, stream.w_A)
    meta = run_metadata(
        scenario=name,
        scenario_file=_meta(run_in, "scenario_file", ""),
        aircraft=_meta(run_in, "aircraft", ""),
        rate_hz=stream.rate_hz,
        cueing=wp,
        geometry=geom,
        source=f"replay:{stream.source}",
        preview=preview,
        label=cueing_label(washout),
    )
    make, rrd = recorder(
        out,
        meta=lambda: meta,
        attachments=attachments,
        loop=lambda: loop,
        rerun=rerun,
        name=f"{name} (replay)",
        aircraft_fields=REPLAY_CUE_FIELDS,
        steps=stream.t.size,
    )
    rec = make()
    n = stream.t.size
    att = stream.attitude if stream.attitude is not None else np.full((n, 3), np.nan)
    # Samples with a non-finite specific force or body rate: faults of the host.
    bad = ~(np.isfinite(stream.f_A).all(axis=1) & np.isfinite(stream.w_A).all(axis=1))
    if rec.url:
        print(f"live view: {rec.url}", file=sys.stderr)
    prog = _Progress((n - 1) * dt, progress)
    t0 = time.perf_counter()
    rows = np.hstack([stream.f_A, stream.w_A, att])
    t_all = np.round(np.arange(n) * dt * 1e9).astype(np.int64)  # round(k * dt * 1e9), each k
    # where a stretch of faulty samples starts: an event before that sample
    fault_at = np.flatnonzero(bad & ~np.concatenate(([False], bad[:-1]))).tolist()
    fault_at.reverse()  # popped from the end, the earliest first
    block = _Block(rec, rows.shape[1], dt)
    k = 0
    # a stop is at the first sample not taken (the ones taken are recorded by the flush)
    with _run_guard(rec, prog, lambda: round(block.taken * dt * 1e9), block.flush, out):
        while k < n:
            if fault_at and fault_at[-1] == k:
                fault_at.pop()
                block.event(int(t_all[k]), "replay.input_fault", _fault_text(stream, bad, k, dt))
            end = fault_at[-1] if fault_at else n
            k += block.add_rows(t_all[k:end], rows[k:end])
            if block.n == 0:
                prog.update((k - 1) * dt)
        block.flush()
    with replacing(out, rrd):
        mcap = _close(rec, keep_serving=rerun == "serve")
        wall_s = time.perf_counter() - t0
        ms = rec.metrics  # the recording's numbers, kept as it was written
    msg, notes = "replay completed", ()
    if bad.any():
        n_bad, first = int(bad.sum()), int(np.flatnonzero(bad)[0])
        msg = f"replay completed; {n_bad} faulty samples"
        notes = (
            f"input fault: {n_bad} non-finite samples, the first at t = {first * dt:.3f} s; "
            "the platform parked there (see /events)",
        )
    return RunResult(mcap, rrd, n, "completed", msg, wall_s, rec.url, notes, metrics=ms)


def _fault_text(stream: CueStream, bad: np.ndarray, k: int, dt: float) -> str:
    """Event detail of the stretch of faulty samples starting at ``k``."""
    good_after = np.flatnonzero(~bad[k:])
    count = int(good_after[0]) if good_after.size else bad.size - k
    f = ", ".join(f"{v:g}" for v in stream.f_A[k])
    w = ", ".join(f"{v:g}" for v in stream.w_A[k])
    return (
        f"non-finite aircraft cues from {stream.source} at t = {k * dt:.3f} s "
        f"(f_A = [{f}], w_A = [{w}]; {count} samples): a fault of the host, the platform parks"
    )
