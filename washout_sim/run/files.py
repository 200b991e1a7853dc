"""A run's files: its output checked before anything runs, its recorder, the files it
replaces kept until it is done, what it produced; and the option an error is about.

Shared by ``fly`` and ``replay`` (:mod:`washout_sim.run.runs`) and ``live``
(:mod:`washout_sim.realtime.live`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.output_path import check_output_file, partial_path_for, safe_name
from washout_sim.record.contract import MOTION_INPUT
from washout_sim.run.motion_worker import MotionSink

if TYPE_CHECKING:
    from washout_sim.run.loop import MotionLoop

__all__ = [
    "REPLAY_CUE_FIELDS",
    "RunResult",
    "check_output",
    "default_output",
    "option",
    "recorder",
    "replacing",
]


#: ``/aircraft/cues`` fields of a replay (what every input has, plus attitude).
REPLAY_CUE_FIELDS = (*MOTION_INPUT.widths(), ("attitude", 3))


@dataclass(frozen=True)
class RunResult:
    """What a run produced."""

    mcap: Path
    rrd: Path | None
    steps: int
    end_kind: str
    end_message: str
    wall_s: float
    url: str | None = None
    notes: tuple[str, ...] = ()
    metrics: object | None = None  # the recording's MetricSet, computed before it replaced anything
    rig_failure: str | None = None  # with --send: why the rig got nothing (the run exits 1)


def default_output(name: str, tag: str = "") -> Path:
    """``runs/<name><tag>.mcap`` under the current directory, from a sanitised ``name``.

    A scenario's name is user input: ``"../../x"``, ``"/abs/path"`` or 250 characters must
    still give a file inside ``runs/`` whose name the file system takes
    (:func:`washout_sim.infra.output_path.safe_name`).
    """
    return Path("runs") / f"{safe_name(name)}{tag}.mcap"


@contextlib.contextmanager
def option(key: str) -> Iterator[None]:
    """Name the command-line option in an error about its value (not about a file)."""
    try:
        yield
    except ConfigError as exc:
        if exc.file is None and exc.line is None:
            raise ConfigError(exc.reason, key=key) from None
        raise


def check_output(out: Path) -> Path:
    """``out`` checked as a run's ``.mcap`` output (ConfigError now, before anything runs)."""
    return check_output_file(out, suffix=".mcap")


@contextlib.contextmanager
def replacing(*finals: Path | None) -> Iterator[None]:
    """Keep the files a run will replace until the run, its summary included, is done.

    The recorder renames its finished files onto the final names; anything that can fail
    afterwards (computing the summary's metrics) must not cost the user the
    recording that was there before. Each existing final file is hard-linked aside
    (``.<name>.previous``; a copy where links are not possible) and put back, byte for byte,
    if the run fails; a run stopped by Ctrl-C or SIGTERM keeps what it recorded.
    """
    kept: list[tuple[Path, Path]] = []
    for final in finals:
        if final is not None and final.is_file():
            aside = final.with_name(f".{final.name}.previous")
            aside.unlink(missing_ok=True)  # left by a run killed in this very window
            try:
                os.link(final, aside)
            except OSError:
                shutil.copy2(final, aside)
            kept.append((aside, final))
    try:
        yield
    except (KeyboardInterrupt, SystemExit):
        for aside, _ in kept:
            aside.unlink(missing_ok=True)
        raise
    except BaseException:
        for aside, final in kept:
            os.replace(aside, final)
        raise
    for aside, _ in kept:
        aside.unlink(missing_ok=True)


def recorder(
    out: Path,
    *,
    meta: Callable[[], dict[str, str]],
    attachments: list[tuple[str, str, bytes]],
    loop: Callable[[], MotionLoop],
    rerun: str,
    name: str,
    aircraft_fields: tuple[tuple[str, int], ...],
    steps: int | None = None,
) -> tuple[Callable[[], MotionSink], Path | None]:
    """Check the output (ConfigError now, before anything runs) and return a factory of the
    run's :class:`MotionSink` and the ``.rrd`` path. The factory builds the motion loop
    (``loop()``), the run's metadata (``meta()``) and opens the recordings: in the forked
    motion process, that is where they are needed (numba and the recorder are imported
    there, while the flight starts beside it)."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create its directory: {exc.strerror}", file=str(out)) from None
    if partial_path_for(out).exists():
        # A previous run was killed; its leftovers are evidence, not to be clobbered.
        raise ConfigError(
            f"{partial_path_for(out)} exists (a killed run?): recover it with "
            "'washout-sim recover' or delete it",
            file=str(out),
        )
    rrd = out.with_suffix(".rrd") if rerun == "save" else None
    if rrd is not None and rrd.is_dir():
        raise ConfigError("is a directory (the Rerun file beside the output)", file=str(rrd))

    def make() -> MotionSink:
        from washout_sim.platform.stage import OUTPUT
        from washout_sim.record.run_recorder import RunRecorder

        motion = loop()
        try:
            rec = RunRecorder(
                out,
                metadata=meta(),
                attachments=attachments,
                geometry=motion.geometry,
                cueing=motion.cueing,
                platform_layout=OUTPUT,
                tilt_rate_limit_rad_s=motion.cueing_params.tilt_rate_limit_rad_s,
                rerun_mode=rerun,
                rrd_path=rrd,
                aircraft_fields=aircraft_fields,
                recording_name=name,
            )
        except OSError as exc:
            raise ConfigError(f"cannot write: {exc.strerror or exc}", file=str(out)) from None
        return MotionSink(motion, rec, steps)

    return make, rrd
