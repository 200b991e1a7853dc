"""What the benchmarks run on: the bundled ``turbulence-cruise`` (737, 60 s, 120 Hz) and
the aircraft cues of one flight of it (MCAP written by ``fly``, read back).

Turbulence makes the cue stream realistic for the motion side: the smooth limiter is
active on about a quarter of the steps and the forward kinematics iterates every step.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washout_sim.cueing.loader import load_cueing
from washout_sim.flight.runner import CUE_FIELDS, CUE_SIZE
from washout_sim.flight.scenario import find_scenario
from washout_sim.platform import load_platform
from washout_sim.run.loop import MotionLoop

__all__ = ["SCENARIO", "WASHOUT", "PLATFORM", "Cues", "scenario_path", "read_cues", "new_loop"]

SCENARIO = "turbulence-cruise"
#: The defaults of ``fly`` and ``replay``.
WASHOUT = "paper"
PLATFORM = "default"


@dataclass(frozen=True)
class Cues:
    """Recorded aircraft cues, as ``fly`` feeds them to the motion loop.

    Attributes
    ----------
    rows : numpy.ndarray, shape ``(n, CUE_SIZE)``
        ``/aircraft/cues`` rows in :data:`CUE_FIELDS` order; ``rows[k, F_A]`` is ``f_A``
        (m/s^2), ``rows[k, W_A]`` is ``w_A`` (rad/s) (``washout_sim.record.contract``).
    dt : float
        Loop step, s.
    mcap : pathlib.Path
        The recording they come from.
    """

    rows: np.ndarray
    dt: float
    mcap: Path

    @property
    def n(self) -> int:
        """Number of steps."""
        return self.rows.shape[0]


def scenario_path(workdir: Path, duration_s: float | None) -> str | Path:
    """The bundled scenario, or a copy of it with another duration (for ``--quick``)."""
    if duration_s is None:
        return SCENARIO
    src = find_scenario(SCENARIO)
    text, n = re.subn(
        r"(?m)^duration_s\s*=.*$", f"duration_s = {duration_s!r}", src.read_text("utf-8")
    )
    if n != 1:
        raise RuntimeError(f"{src}: expected one duration_s line, found {n}")
    out = workdir / src.name
    out.write_text(text, encoding="utf-8")
    return out


def read_cues(mcap: Path) -> Cues:
    """The ``/aircraft/cues`` of a ``fly`` recording as rows (see :class:`Cues`)."""
    from washout_sim.record import read_recording

    rec = read_recording(mcap)
    sig = rec.signals["/aircraft/cues"]
    n = rec.log_time_ns["/aircraft/cues"].size
    rows = np.column_stack([sig[name].reshape(n, size) for name, size in CUE_FIELDS])
    assert rows.shape == (n, CUE_SIZE)
    dt = float(np.median(np.diff(rec.log_time_ns["/aircraft/cues"]))) / 1e9
    return Cues(np.ascontiguousarray(rows), dt, mcap)


def new_loop(dt: float) -> MotionLoop:
    """A fresh motion loop with ``fly``'s default washout and platform."""
    return MotionLoop(load_cueing(WASHOUT), load_platform(PLATFORM), dt)
